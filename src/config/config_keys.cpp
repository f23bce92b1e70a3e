// The one registry of config keys: every options struct registers its own fields (util/options.h);
// this file lifts them into the Config's sections.
#include <algorithm>

#include "gesturegru/config/config.h"
#include "gesturegru/util/error.h"

namespace gesturegru::config {

namespace {

using nlohmann::json;

// Every key a module's options struct registers itself (S::register_options), under `section`.
template <class S>
void lift(std::vector<KeySpec>& keys, S Config::*section) {
  const auto options = util::registered_options<S>();
  for (const auto& option : options.specs()) {
    keys.push_back({option.key, option.type, option.help, option.bounds,
                    [section, get = option.get](const Config& c) { return get(c.*section); },
                    [section, set = option.set](Config& c, const json& v) { set(c.*section, v); }});
  }
}

std::vector<KeySpec> register_keys() {
  std::vector<KeySpec> keys;
  lift(keys, &Config::audio);
  lift(keys, &Config::corpus);
  lift(keys, &Config::model);
  lift(keys, &Config::optim);
  lift(keys, &Config::motion);
  lift(keys, &Config::train);
  lift(keys, &Config::predict);
  lift(keys, &Config::numerics);
  lift(keys, &Config::realism);
  lift(keys, &Config::gesture_metrics);
  lift(keys, &Config::onset);
  std::sort(keys.begin(), keys.end(), [](const KeySpec& a, const KeySpec& b) { return a.key < b.key; });
  for (std::size_t i = 1; i < keys.size(); ++i) {
    if (keys[i].key == keys[i - 1].key) throw RuntimeFailure("config key registered twice: " + keys[i].key);
  }
  return keys;
}

}  // namespace

const std::vector<KeySpec>& config_keys() {
  static const std::vector<KeySpec> keys = register_keys();
  return keys;
}

void validate_config(const Config& config) {
  // The modules' own checks name their keys (e.g. "audio.fft_size"); they see the same structs.
  config.audio.validate();
  config.optim.validate();
  config.train.validate();
  config.predict.validate();
  config.gesture_metrics.validate();
  if (config.audio.fps != config.corpus.fps) {
    throw ConfigError("config keys 'audio.fps' (" + std::to_string(config.audio.fps) + ") and 'corpus.fps' (" +
                      std::to_string(config.corpus.fps) +
                      ") must be equal: audio feature frame i and motion frame i describe the same instant");
  }
  for (const auto& module : config.train.freeze) {
    if (module == "middle" && config.model.arrangement != nn::Arrangement::kSpeechDeep) {
      throw ConfigError("config key 'train.freeze': \"middle\" exists only in model.arrangement speech_deep");
    }
  }
}

}  // namespace gesturegru::config
