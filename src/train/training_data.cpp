#include "gesturegru/train/training_data.h"

#include <cmath>

#include "gesturegru/model/checkpoint.h"
#include "gesturegru/util/rng.h"
#include "gesturegru/util/atomic_file.h"
#include "gesturegru/util/error.h"

namespace gesturegru::train {

using nlohmann::json;

namespace {

// The pretrained decoder only makes sense on the same motion vectors: same representation
// options and frame rate (the representation and statistics themselves are taken over).
void check_pretrained_compatible(const config::Config& config, const model::TrainedModel& pretrained) {
  const std::string& from = pretrained.path;
  const json mine = config::config_to_json(config)["motion"], theirs = config::config_to_json(pretrained.config)["motion"];
  for (auto it = mine.begin(); it != mine.end(); ++it) {
    if (theirs[it.key()] != it.value()) {
      throw ConfigError("config key 'motion." + it.key() + "' is " + it.value().dump() + " but the pretrained " +
                        "decoder '" + from + "' was trained with " + theirs[it.key()].dump() +
                        " (the motion vectors would differ)");
    }
  }
  if (pretrained.config.corpus.fps != config.corpus.fps) {
    throw ConfigError("config key 'corpus.fps' is " + std::to_string(config.corpus.fps) +
                      " but the pretrained decoder '" + from + "' was trained at " +
                      std::to_string(pretrained.config.corpus.fps) + " fps");
  }
  if (pretrained.model_config.hidden != config.model.hidden) {
    throw DataError("checkpoint '" + from + "': its decoder has " + std::to_string(pretrained.model_config.hidden) +
                    " GRU units, config key 'model.hidden' asks for " + std::to_string(config.model.hidden));
  }
}

corpus::Normalizer fit_normalizer(const std::vector<const corpus::Take*>& takes, bool audio) {
  std::vector<const corpus::Normalizer::Matrix*> parts;
  for (const auto* take : takes) parts.push_back(audio ? &take->audio : &take->motion);
  return corpus::Normalizer::fit(parts);
}

}  // namespace

TrainingData prepare_training_data(const config::Config& config, Task task, const std::string& resume_dir,
                                   const std::string& normalisation_file, std::ostream& log) {
  TrainingData d;
  const std::string& motion_source = resume_dir.empty() ? config.train.init_decoder : resume_dir;
  if (!motion_source.empty()) {
    d.source_model = std::make_unique<model::TrainedModel>(
        model::load_trained_model(motion_source, resume_dir.empty() ? model::kBestCheckpoint : model::kLatestCheckpoint));
    if (resume_dir.empty()) check_pretrained_compatible(config, *d.source_model);
    d.corpus = std::make_unique<corpus::Corpus>(
        corpus::Corpus::load(config.corpus, config.audio, d.source_model->representation, log));
  } else {
    d.corpus = std::make_unique<corpus::Corpus>(corpus::Corpus::load(config.corpus, config.audio, config.motion, log));
  }

  const auto training = d.corpus->training_takes();
  const auto validation = d.corpus->validation_takes();
  if (training.empty()) throw DataError("corpus '" + config.corpus.folder + "': no training takes");
  if (validation.empty()) {
    throw ConfigError("config key 'corpus.num_validation_takes' / 'corpus.validation_takes': the corpus '" +
                      config.corpus.folder + "' has no validation take to evaluate on");
  }
  const bool speech = task == Task::kSpeech;
  if (d.source_model) {
    d.motion_norm = d.source_model->motion_normalizer;
    if (!resume_dir.empty()) d.audio_norm = d.source_model->audio_normalizer;
  } else {
    d.motion_norm = fit_normalizer(training, false);
  }
  if (speech && d.audio_norm.full_dim() == 0) d.audio_norm = fit_normalizer(training, true);
  d.normalisation = {{"motion", d.motion_norm.to_json()}, {"audio", speech ? d.audio_norm.to_json() : json(nullptr)}};
  std::vector<const motion::FrameMatrix*> training_motion;
  for (const auto* take : training) training_motion.push_back(&take->motion);
  d.pose_range = metrics::fit_pose_range(training_motion, d.corpus->representation(), config.corpus.fps);
  if (!normalisation_file.empty()) write_file_atomically(normalisation_file, d.normalisation.dump(2) + "\n");

  d.shape = speech ? corpus::speech_window(config.model.encoder_steps, config.model.decoder_steps)
                   : corpus::motion_window(config.model.encoder_steps, config.model.decoder_steps);
  d.shape.validate("model");
  auto prepare = [&](const std::vector<const corpus::Take*>& takes, std::vector<metrics::NormalisedTake>& out,
                     std::vector<int>& lengths, std::vector<std::string>& names) {
    for (const auto* take : takes) {
      out.push_back({take->name, d.motion_norm.normalize(take->motion),
                     speech ? d.audio_norm.normalize(take->audio) : metrics::Mat()});
      lengths.push_back(take->num_frames());
      names.push_back(take->name);
    }
  };
  std::vector<int> train_lengths, val_lengths;
  std::vector<std::string> train_names, val_names;
  prepare(training, d.train, train_lengths, train_names);
  prepare(validation, d.validation, val_lengths, val_names);
  // A chain of K windows, each To frames after the one before, needs Te + (K-1) To frames.
  corpus::WindowShape chain_shape = d.shape;
  chain_shape.context_frames += (config.train.chain_windows - 1) * d.shape.predicted_frames;
  d.train_sampler =
      std::make_unique<corpus::WindowSampler>(train_lengths, train_names, chain_shape, log, "training takes");
  d.validation_sampler =
      std::make_unique<corpus::WindowSampler>(val_lengths, val_names, d.shape, log, "validation takes");
  d.angle_loss = metrics::AngleLoss(d.corpus->representation(), d.motion_norm);
  if (speech && config.train.rest_windows > 0) {
    d.rest_audio = rest_audio_pool(config.audio, d.audio_norm, d.shape.context_frames + 100);
  }
  return d;
}

std::vector<metrics::Mat> rest_audio_pool(const audio::LogMelOptions& options, const corpus::Normalizer& audio_norm,
                                          int frames) {
  constexpr int kRate = 16000;
  const audio::LogMelExtractor extractor(options, kRate);
  const auto samples = static_cast<std::size_t>(std::ceil((frames + 2) * kRate / options.fps));
  Rng rng(20181105);  // fixed: the pool is part of the recipe, not of the run's random streams
  std::vector<std::vector<float>> signals;
  signals.emplace_back(samples, 0.0f);  // digital silence
  std::vector<float> dither(samples);   // +-1 LSB of 16-bit PCM
  for (auto& x : dither) x = static_cast<float>(static_cast<int>(rng.uniform_int(3)) - 1) / 32768.0f;
  signals.push_back(dither);
  auto white = [&](double dbfs) {
    // Uniform samples of RMS 10^(dBFS / 20): amplitude sqrt(3) times the RMS.
    const double a = std::sqrt(3.0) * std::pow(10.0, dbfs / 20.0);
    std::vector<float> s(samples);
    for (auto& x : s) x = static_cast<float>(rng.uniform(-a, a));
    return s;
  };
  for (double dbfs : {-70.0, -60.0, -50.0, -40.0, -30.0}) signals.push_back(white(dbfs));
  for (double dbfs : {-60.0, -50.0, -40.0, -30.0}) {
    // Pink noise: white noise through Paul Kellet's economy 1/f filter, scaled to the RMS.
    std::vector<float> s = white(0.0);
    double b0 = 0, b1 = 0, b2 = 0, sum_sq = 0;
    for (auto& x : s) {
      b0 = 0.99765 * b0 + x * 0.0990460;
      b1 = 0.96300 * b1 + x * 0.2965164;
      b2 = 0.57000 * b2 + x * 1.0526913;
      x = static_cast<float>(b0 + b1 + b2 + x * 0.1848);
      sum_sq += static_cast<double>(x) * x;
    }
    const double gain = std::pow(10.0, dbfs / 20.0) / std::sqrt(sum_sq / static_cast<double>(s.size()));
    for (auto& x : s) x = static_cast<float>(x * gain);
    signals.push_back(s);
  }
  Eigen::VectorXf low, high;
  if (audio_norm.has_range()) audio_norm.model_range(0.0, &low, &high);
  std::vector<metrics::Mat> pool;
  for (const auto& s : signals) {
    metrics::Mat f = audio_norm.normalize(extractor.compute(s));
    if (low.size() > 0) {
      for (Eigen::Index r = 0; r < f.rows(); ++r) f.row(r) = f.row(r).cwiseMax(low.transpose()).cwiseMin(high.transpose());
    }
    pool.push_back(std::move(f));
  }
  return pool;
}

}  // namespace gesturegru::train
