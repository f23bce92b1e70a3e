// The one registry of config keys: every field of every module's options struct, with its range
// and a one-line help. Defaults are the structs' own member initialisers.
#include <algorithm>
#include <climits>

#include "gesturegru/train/config.h"
#include "gesturegru/util/error.h"

namespace gesturegru::train {

namespace {

using nlohmann::json;

using util::above;
using util::above_to;
using util::at_least;
using util::between;
using util::from_below;
using util::one_of;
using Constraint = util::OptionBounds;

class Registry {
 public:
  // Every key a module's options struct registers itself (S::register_options), under `section`.
  template <class S>
  void section(S Config::*section) {
    lift(section, util::registered_options<S>());
  }

  // A plain field of a struct that does not register its own keys yet: section.member.
  template <class S, class F>
  void field(const std::string& key, S Config::*section, F S::*member, const std::string& help,
             Constraint constraint = {}) {
    const auto dot = key.find('.');
    util::OptionRegistry<S> options(key.substr(0, dot));
    options.field(key.substr(dot + 1), member, help, std::move(constraint));
    lift(section, options);
  }

  // An enum stored by name: `names` lists the accepted strings, to_name/from_name convert.
  template <class S, class E, class ToName, class FromName>
  void named_field(const std::string& key, S Config::*section, E S::*member, const std::string& help,
                   std::vector<std::string> names, ToName to_name, FromName from_name) {
    const auto dot = key.find('.');
    util::OptionRegistry<S> options(key.substr(0, dot));
    options.named_field(key.substr(dot + 1), member, help, std::move(names), to_name, from_name);
    lift(section, options);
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

  using C = corpus::CorpusOptions;
  r.field("corpus.folder", &Config::corpus, &C::folder, "folder holding the takes (WAV + BVH/C3D per take)");
  r.field("corpus.manifest", &Config::corpus, &C::manifest,
          "JSON manifest of the takes (empty: <folder>/corpus.json if present, else pair by file stem)");
  r.field("corpus.validation_takes", &Config::corpus, &C::validation_takes,
          "held-out take names (empty: manifest split, else the last num_validation_takes)");
  r.field("corpus.num_validation_takes", &Config::corpus, &C::num_validation_takes,
          "takes held out by the default split (paper: 2)", at_least(0));
  r.field("corpus.fps", &Config::corpus, &C::fps, "model frame rate; motion is resampled to it (paper: 50)",
          between(1, 1000));
  r.field("corpus.audio", &Config::corpus, &C::audio, "load audio (false for motion pretraining)");
  r.field("corpus.cache", &Config::corpus, &C::cache, "reuse features cached by earlier runs");
  r.field("corpus.cache_dir", &Config::corpus, &C::cache_dir, "feature cache folder (empty: <folder>/.gesturegru-cache)");
  r.field("corpus.max_length_difference", &Config::corpus, &C::max_length_difference,
          "seconds audio and motion may differ before a warning", at_least(0));

  using S = nn::Seq2SeqConfig;
  r.named_field(
      "model.arrangement", &Config::model, &S::arrangement,
      "network: motion pretraining, speech shallow or speech deep (set by the executable / --arch)",
      {"motion_pretrain", "speech_shallow", "speech_deep"}, [](nn::Arrangement a) { return nn::to_string(a); },
      [](const std::string& s) { return nn::parse_arrangement(s); });
  r.field("model.hidden", &Config::model, &S::hidden, "GRU units of encoder, middle and decoder (paper: 1024)",
          between(1, 16384));
  r.field("model.encoder_steps", &Config::model, &S::encoder_steps,
          "frames the encoder reads (paper: 200 audio or seed motion frames)", between(1, 100000));
  r.field("model.decoder_steps", &Config::model, &S::decoder_steps,
          "motion frames predicted per window (paper: 15 pretraining, 20 speech)", between(1, 100000));

  r.section(&Config::optim);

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
  r.field("train.chain_windows", &Config::train, &T::chain_windows,
          "consecutive windows per training sequence, each after the first seeded by the model's own "
          "prediction as predict chains them (1: the paper, every window from the true pose)",
          between(1, 1000));
  r.field("train.seed_noise", &Config::train, &T::seed_noise,
          "std of Gaussian noise on each training window's known pose, normalised units (0: exact seed)",
          between(0, 10));

  using P = PredictOptions;
  r.field("predict.hop", &Config::predict, &P::hop,
          "motion frames between successive prediction windows (0: the model's decoder_steps)", at_least(0));
  r.field("predict.join", &Config::predict, &P::join,
          "overlapping windows: crossfade (lag = the window) or newest (each window's newest hop frames; "
          "lag = the hop)",
          one_of({"crossfade", "newest"}));
  r.field("predict.join_blend", &Config::predict, &P::join_blend,
          "join newest: frames over which the jump to each new window is faded out (-1: the hop; 0: none; "
          "at most the hop counts)",
          between(-1, 1000));
  r.field("predict.format", &Config::predict, &P::format,
          "output motion format: bvh, c3d, npy files; bvh, jsonl, raw-f32 streams (--stream)",
          one_of({"bvh", "c3d", "npy", "jsonl", "raw-f32"}));
  r.field("predict.fps", &Config::predict, &P::fps, "output frame rate (0: the model's rate)", between(0, 1000));
  r.field("predict.seed_pose", &Config::predict, &P::seed_pose,
          "first window's known pose: mean, or a BVH/C3D file whose last frame is used");
  r.field("predict.batch", &Config::predict, &P::batch, "files predicted together as batch rows (0: 8)",
          between(0, 1024));
  r.field("predict.encode_batch", &Config::predict, &P::encode_batch,
          "windows whose encoders run together as one batch (0: 32)", between(0, 4096));

  using N = nn::NumericsOptions;
  r.field("nn.flush_denormals", &Config::numerics, &N::flush_denormals,
          "flush subnormal floats to zero (FTZ + DAZ) in every thread of training and prediction "
          "(off: Intel cores slow down 12-40x in training)");
  r.field("predict.report", &Config::predict, &P::report,
          "JSON file of the realism numbers of every output (empty: none)");

  using R = metrics::RealismOptions;
  r.field("evaluate.range_margin", &Config::evaluate, &R::range_margin,
          "in range: every joint within its training range widened by this share", between(0, 100));
  r.field("evaluate.segment_seconds", &Config::evaluate, &R::segment_seconds,
          "in-range rate per segment of this length; the worst is reported", between(0.1, 1e6));
  r.field("evaluate.envelope_seconds", &Config::evaluate, &R::envelope_seconds,
          "speed envelope: joint-mean speed smoothed over this window", between(0, 60));
  r.field("evaluate.max_lag_seconds", &Config::evaluate, &R::max_lag_seconds,
          "energy-speed correlation searched over motion lags up to this", between(0, 10));
  r.field("evaluate.histogram_bins", &Config::evaluate, &R::histogram_bins,
          "speed histogram bins (plus one overflow bin)", between(1, 100000));
  r.field("evaluate.histogram_quantile", &Config::evaluate, &R::histogram_quantile,
          "speed histogram bins span [0, this quantile of the true speeds)", between(0.01, 1));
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
