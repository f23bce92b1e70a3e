// The one registry of config keys: every field of every module's options struct, with its range
// and a one-line help. Defaults are the structs' own member initialisers.
#include <algorithm>
#include <climits>
#include <type_traits>

#include "gesturegru/train/config.h"
#include "gesturegru/util/error.h"

namespace gesturegru::train {

namespace {

using nlohmann::json;

struct Constraint {
  double min = -std::numeric_limits<double>::infinity();
  double max = std::numeric_limits<double>::infinity();
  std::vector<std::string> choices;
};
Constraint at_least(double min) { return {min, std::numeric_limits<double>::infinity(), {}}; }
Constraint between(double min, double max) { return {min, max, {}}; }
Constraint one_of(std::vector<std::string> choices) {
  return {-std::numeric_limits<double>::infinity(), std::numeric_limits<double>::infinity(), std::move(choices)};
}

template <class F>
constexpr KeyType type_of() {
  if constexpr (std::is_same_v<F, bool>) return KeyType::kBool;
  else if constexpr (std::is_integral_v<F>) return KeyType::kInt;
  else if constexpr (std::is_floating_point_v<F>) return KeyType::kNumber;
  else if constexpr (std::is_same_v<F, std::string>) return KeyType::kString;
  else {
    static_assert(std::is_same_v<F, std::vector<std::string>>, "unsupported config field type");
    return KeyType::kStringList;
  }
}

class Registry {
 public:
  // A plain field: section.member.
  template <class S, class F>
  void field(const std::string& key, S Config::*section, F S::*member, const std::string& help,
             Constraint constraint = {}) {
    KeySpec spec;
    spec.key = key;
    spec.type = type_of<F>();
    spec.help = help;
    spec.min = constraint.min;
    spec.max = constraint.max;
    if constexpr (std::is_integral_v<F> && !std::is_same_v<F, bool>) {
      spec.min = std::max(spec.min, static_cast<double>(std::numeric_limits<F>::min()));
      spec.max = std::min(spec.max, static_cast<double>(std::numeric_limits<F>::max()));
    }
    spec.choices = std::move(constraint.choices);
    spec.get = [section, member](const Config& c) { return json((c.*section).*member); };
    spec.set = [section, member](Config& c, const json& v) { (c.*section).*member = v.get<F>(); };
    keys_.push_back(std::move(spec));
  }

  std::vector<KeySpec> take() {
    std::sort(keys_.begin(), keys_.end(), [](const KeySpec& a, const KeySpec& b) { return a.key < b.key; });
    for (std::size_t i = 1; i < keys_.size(); ++i) {
      if (keys_[i].key == keys_[i - 1].key) throw RuntimeFailure("config key registered twice: " + keys_[i].key);
    }
    return std::move(keys_);
  }

 private:
  std::vector<KeySpec> keys_;
};

std::vector<KeySpec> register_keys() {
  Registry r;
  using M = motion::RepresentationOptions;
  r.field("motion.root_position", &Config::motion, &M::root_position,
          "root translation as the model sees it", one_of({"absolute", "velocity", "none"}));
  r.field("motion.joints", &Config::motion, &M::joints, "BVH joints the model sees (empty: all rotating joints)");
  r.field("motion.markers", &Config::motion, &M::markers, "C3D markers the model sees (empty: all)");
  r.field("motion.root_marker", &Config::motion, &M::root_marker,
          "C3D marker positions are relative to (empty: centroid)");

  using T = TrainOptions;
  r.field("train.out", &Config::train, &T::out, "run folder (config, log, checkpoints)");
  r.field("train.iterations", &Config::train, &T::iterations, "training steps", at_least(0));
  r.field("train.batch_size", &Config::train, &T::batch_size, "windows per step", at_least(1));
  r.field("train.lr_decay", &Config::train, &T::lr_decay, "learning-rate factor applied every lr_decay_every steps",
          between(0, 1));
  r.field("train.lr_decay_every", &Config::train, &T::lr_decay_every, "steps between learning-rate decays",
          at_least(1));
  r.field("train.clip_norm", &Config::train, &T::clip_norm, "global gradient-norm clip (0: off)", at_least(0));
  r.field("train.eval_every", &Config::train, &T::eval_every, "steps between evaluations / log records",
          at_least(1));
  r.field("train.eval_windows", &Config::train, &T::eval_windows, "validation windows per evaluation", at_least(1));
  r.field("train.checkpoint_every", &Config::train, &T::checkpoint_every,
          "steps between kept checkpoint-<iteration> files (0: none)", at_least(0));
  r.field("train.seed", &Config::train, &T::seed, "seed of initialisation, batches and validation windows");
  r.field("train.threads", &Config::train, &T::threads, "worker threads (0: all cores)", between(0, 1024));
  r.field("train.freeze", &Config::train, &T::freeze, "parameter groups kept fixed",
          one_of({"encoder", "middle", "decoder"}));
  r.field("train.init_decoder", &Config::train, &T::init_decoder,
          "run folder or checkpoint whose motion decoder initialises this model");
  r.field("train.quiet", &Config::train, &T::quiet, "no progress line on stderr");
  r.field("train.progress_seconds", &Config::train, &T::progress_seconds,
          "seconds between progress lines when stderr is not a terminal", at_least(0));

  using P = PredictOptions;
  r.field("predict.hop", &Config::predict, &P::hop, "motion frames between successive prediction windows",
          at_least(1));
  r.field("predict.format", &Config::predict, &P::format, "output motion file format", one_of({"bvh", "c3d"}));
  return r.take();
}

}  // namespace

const std::vector<KeySpec>& config_keys() {
  static const std::vector<KeySpec> keys = register_keys();
  return keys;
}

void validate_config(const Config& config) {
  (void)config;
}

}  // namespace gesturegru::train
