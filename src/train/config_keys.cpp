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

  // An enum stored by name: `names` lists the accepted strings, to_name/from_name convert.
  template <class S, class E, class ToName, class FromName>
  void named_field(const std::string& key, S Config::*section, E S::*member, const std::string& help,
                   std::vector<std::string> names, ToName to_name, FromName from_name) {
    KeySpec spec;
    spec.key = key;
    spec.type = KeyType::kString;
    spec.help = help;
    spec.choices = std::move(names);
    spec.get = [section, member, to_name](const Config& c) { return json(to_name((c.*section).*member)); };
    spec.set = [section, member, from_name](Config& c, const json& v) {
      (c.*section).*member = from_name(v.get<std::string>());
    };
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
  using A = audio::LogMelOptions;
  r.field("audio.num_bands", &Config::audio, &A::num_bands, "log-mel bands per frame (paper: 27)", between(1, 1024));
  r.field("audio.fps", &Config::audio, &A::fps, "feature frames per second (= the model's motion fps)",
          between(1, 1000));
  r.field("audio.frame_ms", &Config::audio, &A::frame_ms, "analysis window length in ms", between(1, 1000));
  r.field("audio.window", &Config::audio, &A::window, "analysis window shape", one_of({"hamming", "hann"}));
  r.field("audio.fft_size", &Config::audio, &A::fft_size, "FFT length (0: next power of two >= window)",
          between(0, 1 << 20));
  r.field("audio.power", &Config::audio, &A::power, "exponent on |FFT| (1: magnitude, 2: power)", between(0.1, 4));
  r.field("audio.low_hz", &Config::audio, &A::low_hz, "lowest mel filter edge in Hz", at_least(0));
  r.field("audio.high_hz", &Config::audio, &A::high_hz, "highest mel filter edge in Hz (clipped to Nyquist)",
          at_least(1));
  r.field("audio.log_floor", &Config::audio, &A::log_floor, "features are ln(max(mel, log_floor))",
          between(1e-30, 1));
  r.field("audio.pre_emphasis", &Config::audio, &A::pre_emphasis, "k in y[n] = x[n] - k x[n-1] (0: none)",
          between(0, 1));
  r.field("audio.padding", &Config::audio, &A::padding, "signal outside the file for edge windows",
          one_of({"zero", "reflect"}));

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

  using O = nn::OptimizerOptions;
  r.named_field(
      "optim.kind", &Config::optim, &O::kind, "optimiser (Martinez: plain SGD)", {"sgd", "momentum", "adam"},
      [](nn::OptimizerKind k) { return nn::to_string(k); },
      [](const std::string& s) { return nn::parse_optimizer_kind(s); });
  r.field("optim.learning_rate", &Config::optim, &O::learning_rate, "initial learning rate (Martinez: 0.005)",
          at_least(0));
  r.field("optim.lr_decay", &Config::optim, &O::lr_decay, "learning-rate factor every lr_decay_every steps",
          between(0, 1));
  r.field("optim.lr_decay_every", &Config::optim, &O::lr_decay_every,
          "steps between learning-rate decays (0: no decay)", at_least(0));
  r.field("optim.clip_global_norm", &Config::optim, &O::clip_global_norm,
          "global gradient-norm clipping threshold (0: off)", at_least(0));
  r.field("optim.momentum", &Config::optim, &O::momentum, "momentum factor (optim.kind momentum)", between(0, 1));
  r.field("optim.beta1", &Config::optim, &O::beta1, "Adam first-moment decay", between(0, 1));
  r.field("optim.beta2", &Config::optim, &O::beta2, "Adam second-moment decay", between(0, 1));
  r.field("optim.epsilon", &Config::optim, &O::epsilon, "Adam denominator epsilon", between(0, 1));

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
