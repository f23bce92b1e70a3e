// The one registry of config keys: every options struct registers its own fields (util/options.h);
// this file lifts them into the Config's sections.
#include <algorithm>

#include "gesturegru/train/config.h"
#include "gesturegru/util/error.h"

namespace gesturegru::train {

namespace {

using nlohmann::json;

class Registry {
 public:
  // Every key a module's options struct registers itself (S::register_options), under `section`.
  template <class S>
  void section(S Config::*section) {
    lift(section, util::registered_options<S>());
  }

  std::vector<KeySpec> take() {
    std::sort(keys_.begin(), keys_.end(), [](const KeySpec& a, const KeySpec& b) { return a.key < b.key; });
    for (std::size_t i = 1; i < keys_.size(); ++i) {
      if (keys_[i].key == keys_[i - 1].key) throw RuntimeFailure("config key registered twice: " + keys_[i].key);
    }
    return std::move(keys_);
  }

 private:
  template <class S>
  void lift(S Config::*section, const util::OptionRegistry<S>& options) {
    for (const auto& option : options.specs()) {
      KeySpec spec;
      spec.key = option.key;
      spec.type = option.type;
      spec.help = option.help;
      spec.bounds = option.bounds;
      spec.get = [section, get = option.get](const Config& c) { return get(c.*section); };
      spec.set = [section, set = option.set](Config& c, const json& v) { set(c.*section, v); };
      keys_.push_back(std::move(spec));
    }
  }

  std::vector<KeySpec> keys_;
};

std::vector<KeySpec> register_keys() {
  Registry r;
  r.section(&Config::audio);
  r.section(&Config::corpus);
  r.section(&Config::model);
  r.section(&Config::optim);
  r.section(&Config::motion);
  r.section(&Config::train);
  r.section(&Config::predict);
  r.section(&Config::numerics);
  r.section(&Config::evaluate);
  r.section(&Config::gesture_metrics);
  r.section(&Config::onset);
  return r.take();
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

}  // namespace gesturegru::train
