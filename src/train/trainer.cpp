#include "gesturegru/train/trainer.h"

#include <unistd.h>

#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <limits>
#include <sstream>

#include "gesturegru/corpus/corpus.h"
#include "gesturegru/corpus/normalizer.h"
#include "gesturegru/corpus/windows.h"
#include "gesturegru/nn/float_mode.h"
#include "gesturegru/nn/loss.h"
#include "gesturegru/nn/optimizer.h"
#include "gesturegru/nn/rng.h"
#include "gesturegru/nn/seq2seq.h"
#include "gesturegru/train/checkpoint.h"
#include "gesturegru/metrics/realism.h"
#include "gesturegru/metrics/window_metrics.h"
#include "gesturegru/train/trained_model.h"
#include "gesturegru/util/atomic_file.h"
#include "gesturegru/util/error.h"

namespace gesturegru::train {

using nlohmann::json;
namespace fs = std::filesystem;

namespace {

using Mat = nn::Matrix<float>;
using Clock = std::chrono::steady_clock;

std::atomic<bool> g_interrupt{false};

extern "C" void on_interrupt_signal(int signal_number) {
  g_interrupt.store(true);
  // A second signal terminates as usual (e.g. when saving hangs on a dead disk).
  std::signal(signal_number, SIG_DFL);
}

// Independent streams from one seed (splitmix64 finaliser): initialisation, batches, validation.
std::uint64_t stream_seed(int seed, std::uint64_t stream) {
  std::uint64_t z = static_cast<std::uint64_t>(static_cast<std::int64_t>(seed)) * 0x9E3779B97F4A7C15ULL +
                    (stream + 1) * 0xD1B54A32D192ED03ULL;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  return z ^ (z >> 31);
}
constexpr std::uint64_t kInitStream = 0, kTrainStream = 1, kValidationStream = 2;

std::string format_duration(double seconds) {
  if (!std::isfinite(seconds) || seconds < 0) return "?";
  const long long s = static_cast<long long>(seconds + 0.5);
  char text[32];
  if (s >= 3600) std::snprintf(text, sizeof text, "%lldh%02lldm", s / 3600, (s / 60) % 60);
  else if (s >= 60) std::snprintf(text, sizeof text, "%lldm%02llds", s / 60, s % 60);
  else std::snprintf(text, sizeof text, "%llds", s);
  return text;
}

// Sums over one evaluation period (saved in checkpoints so a resumed period matches).
struct Period {
  double sum_mse = 0, sum_angle = 0, sum_grad_norm = 0;
  long long steps = 0;
  json to_json() const {
    return {{"sum_mse", sum_mse}, {"sum_angle", sum_angle}, {"sum_grad_norm", sum_grad_norm}, {"steps", steps}};
  }
  static Period from_json(const json& j) {
    Period p;
    p.sum_mse = j.at("sum_mse").get<double>();
    p.sum_angle = j.at("sum_angle").get<double>();
    p.sum_grad_norm = j.at("sum_grad_norm").get<double>();
    p.steps = j.at("steps").get<long long>();
    return p;
  }
};

class Session {
 public:
  Session(const Config& config, Task task, const std::string& resume_dir, const TrainHooks& hooks)
      : config_(config), task_(task), resume_dir_(resume_dir), hooks_(hooks),
        log_(hooks.log ? *hooks.log : std::cerr),
        interrupt_(hooks.interrupt ? hooks.interrupt : &g_interrupt) {}

  TrainResult run() {
    check_task();
    prepare_run_folder();
    nn::set_num_threads(config_.train.threads);
    // FTZ + DAZ on this thread and the OpenMP workers for the whole run (nn/float_mode.h).
    const nn::ScopedFloatMode float_mode(config_.numerics.flush_denormals);
    load_data();
    build_model();
    if (!resume_dir_.empty()) restore();
    return loop();
  }

 private:
  // ---- setup ---------------------------------------------------------------------------------

  void check_task() {
    const auto arrangement = config_.model.arrangement;
    if (task_ == Task::kMotion && arrangement != nn::Arrangement::kMotionPretrain) {
      throw ConfigError("config key 'model.arrangement': motion pretraining needs \"motion_pretrain\", got \"" +
                        nn::to_string(arrangement) + "\"");
    }
    if (task_ == Task::kSpeech && arrangement == nn::Arrangement::kMotionPretrain) {
      throw ConfigError("config key 'model.arrangement': speech training needs \"speech_shallow\" or "
                        "\"speech_deep\", got \"motion_pretrain\"");
    }
    if (task_ == Task::kSpeech && !config_.corpus.audio) {
      throw ConfigError("config key 'corpus.audio': speech training needs the audio (set it to true)");
    }
    if (config_.train.out.empty()) throw ConfigError("config key 'train.out' (--out): the run folder is required");
    if (config_.corpus.folder.empty() && config_.corpus.manifest.empty()) {
      throw ConfigError("config key 'corpus.folder' (or corpus.manifest): no corpus given");
    }
    if (config_.train.chain_windows > 1 && task_ != Task::kSpeech) {
      throw ConfigError("config key 'train.chain_windows': only speech training chains windows (motion "
                        "pretraining reads its seed frames from the take)");
    }
    if (!config_.train.init_decoder.empty() && task_ != Task::kSpeech) {
      throw ConfigError("config key 'train.init_decoder': only speech training copies a pretrained decoder");
    }
  }

  // Creates train.out and writes config.json there, so that an unwritable folder fails before the
  // corpus is loaded. A folder that already holds a run is only continued with --resume.
  void prepare_run_folder() {
    const std::string& out = config_.train.out;
    std::error_code ec;
    fs::create_directories(out, ec);
    if (ec || !fs::is_directory(out)) {
      throw ConfigError("config key 'train.out' (--out): cannot create the run folder '" + out +
                        "': " + (ec ? ec.message() : "not a folder"));
    }
    if (resume_dir_.empty() && fs::exists(fs::path(out) / kLatestCheckpoint)) {
      throw ConfigError("config key 'train.out' (--out): '" + out +
                        "' already holds a run (checkpoint-latest.ckpt); continue it with --resume or choose "
                        "another folder");
    }
    try {
      // A resumed run keeps its config.json until the checkpoint proved compatible (restore()).
      if (resume_dir_.empty()) {
        write_config();
      } else {
        write_file_atomically(path(".write-test"), "");
        fs::remove(path(".write-test"), ec);
      }
    } catch (const RuntimeFailure& e) {
      throw ConfigError("config key 'train.out' (--out): the run folder '" + out + "' is not writable: " + e.what());
    }
  }

  void write_config() { write_file_atomically(path("config.json"), config_to_json(config_).dump(2) + "\n"); }

  std::string path(const std::string& name) const { return (fs::path(config_.train.out) / name).string(); }

  void load_data() {
    // The motion side comes from a checkpoint when resuming (the run's own) or when the decoder
    // is pretrained (so that columns and statistics match the decoder's weights).
    std::string motion_source;
    if (!resume_dir_.empty()) {
      motion_source = resolve_checkpoint(resume_dir_, kLatestCheckpoint);
    } else if (!config_.train.init_decoder.empty()) {
      motion_source = resolve_checkpoint(config_.train.init_decoder, kBestCheckpoint);
    }
    if (!motion_source.empty()) {
      source_model_ = std::make_unique<TrainedModel>(load_trained_model(motion_source, kBestCheckpoint));
      if (resume_dir_.empty()) check_pretrained_compatible(*source_model_);
      corpus_ = std::make_unique<corpus::Corpus>(
          corpus::Corpus::load(config_.corpus, config_.audio, source_model_->representation, log_));
    } else {
      corpus_ = std::make_unique<corpus::Corpus>(
          corpus::Corpus::load(config_.corpus, config_.audio, config_.motion, log_));
    }

    const auto training = corpus_->training_takes();
    const auto validation = corpus_->validation_takes();
    if (training.empty()) throw DataError("corpus '" + config_.corpus.folder + "': no training takes");
    if (validation.empty()) {
      throw ConfigError("config key 'corpus.num_validation_takes' / 'corpus.validation_takes': the corpus '" +
                        config_.corpus.folder + "' has no validation take to evaluate on");
    }
    if (source_model_) {
      motion_norm_ = source_model_->motion_normalizer;
      if (!resume_dir_.empty()) audio_norm_ = source_model_->audio_normalizer;
    } else {
      std::vector<const corpus::Normalizer::Matrix*> parts;
      for (const auto* take : training) parts.push_back(&take->motion);
      motion_norm_ = corpus::Normalizer::fit(parts);
    }
    if (task_ == Task::kSpeech && audio_norm_.full_dim() == 0) {
      std::vector<const corpus::Normalizer::Matrix*> parts;
      for (const auto* take : training) parts.push_back(&take->audio);
      audio_norm_ = corpus::Normalizer::fit(parts);
    }
    json normalisation = {{"motion", motion_norm_.to_json()},
                          {"audio", task_ == Task::kSpeech ? audio_norm_.to_json() : json(nullptr)}};
    normalisation_json_ = normalisation;
    std::vector<const motion::FrameMatrix*> training_motion;
    for (const auto* take : training) training_motion.push_back(&take->motion);
    pose_range_ = metrics::fit_pose_range(training_motion, corpus_->representation(), config_.corpus.fps);
    write_file_atomically(path("normalisation.json"), normalisation.dump(2) + "\n");

    shape_ = task_ == Task::kMotion
                 ? corpus::motion_window(config_.model.encoder_steps, config_.model.decoder_steps)
                 : corpus::speech_window(config_.model.encoder_steps, config_.model.decoder_steps);
    shape_.validate("model");
    auto prepare = [&](const std::vector<const corpus::Take*>& takes, std::vector<metrics::NormalisedTake>& out,
                       std::vector<int>& lengths, std::vector<std::string>& names) {
      for (const auto* take : takes) {
        metrics::NormalisedTake data;
        data.name = take->name;
        data.motion = motion_norm_.normalize(take->motion);
        if (task_ == Task::kSpeech) data.audio = audio_norm_.normalize(take->audio);
        lengths.push_back(take->num_frames());
        names.push_back(take->name);
        out.push_back(std::move(data));
      }
    };
    std::vector<int> train_lengths, val_lengths;
    std::vector<std::string> train_names, val_names;
    prepare(training, train_data_, train_lengths, train_names);
    prepare(validation, val_data_, val_lengths, val_names);
    // A chain of K windows, each To frames after the one before, needs Te + (K-1) To frames.
    corpus::WindowShape chain_shape = shape_;
    chain_shape.context_frames += (config_.train.chain_windows - 1) * shape_.predicted_frames;
    train_sampler_ =
        std::make_unique<corpus::WindowSampler>(train_lengths, train_names, chain_shape, log_, "training takes");
    val_sampler_ = std::make_unique<corpus::WindowSampler>(val_lengths, val_names, shape_, log_, "validation takes");
    angle_loss_ = metrics::AngleLoss(corpus_->representation(), motion_norm_);
  }

  // The pretrained decoder only makes sense on the same motion vectors: same representation
  // options and frame rate (the representation and statistics themselves are taken over).
  void check_pretrained_compatible(const TrainedModel& pretrained) {
    const std::string& from = pretrained.path;
    const json mine = config_to_json(config_), theirs = config_to_json(pretrained.config);
    for (const char* section : {"motion"}) {
      for (auto it = mine[section].begin(); it != mine[section].end(); ++it) {
        if (theirs[section][it.key()] != it.value()) {
          throw ConfigError(std::string("config key '") + section + "." + it.key() + "' is " + it.value().dump() +
                            " but the pretrained decoder '" + from + "' was trained with " +
                            theirs[section][it.key()].dump() + " (the motion vectors would differ)");
        }
      }
    }
    if (pretrained.config.corpus.fps != config_.corpus.fps) {
      throw ConfigError("config key 'corpus.fps' is " + std::to_string(config_.corpus.fps) +
                        " but the pretrained decoder '" + from + "' was trained at " +
                        std::to_string(pretrained.config.corpus.fps) + " fps");
    }
    if (pretrained.model_config.hidden != config_.model.hidden) {
      throw DataError("checkpoint '" + from + "': its decoder has " + std::to_string(pretrained.model_config.hidden) +
                      " GRU units, config key 'model.hidden' asks for " + std::to_string(config_.model.hidden));
    }
  }

  void build_model() {
    model_config_ = config_.model;
    model_config_.motion_dim = motion_norm_.model_dim();
    model_config_.input_dim = task_ == Task::kMotion ? motion_norm_.model_dim() : audio_norm_.model_dim();
    model_config_.validate();
    model_ = std::make_unique<nn::Seq2Seq<float>>(model_config_);
    nn::Rng init_rng(stream_seed(config_.train.seed, kInitStream));
    model_->initialize(init_rng);
    if (resume_dir_.empty() && source_model_) {
      // --init-decoder: the pretrained decoder's GRU and output projection.
      std::vector<nn::NamedTensor<float>> decoder;
      for (const auto& t : model_->parameters()) {
        if (t.module == "decoder") decoder.push_back(t);
      }
      restore_tensors(source_model_->checkpoint, "param/", decoder, source_model_->path);
      log_info("decoder initialised from " + source_model_->path + " (iteration " +
               std::to_string(source_model_->iteration) + ")");
    }
    optimizer_ = std::make_unique<nn::Optimizer<float>>(config_.optim, model_->parameters(), model_->gradients());
    optimizer_->set_frozen_modules(config_.train.freeze);
    train_rng_ = nn::Rng(stream_seed(config_.train.seed, kTrainStream));
    val_rng_ = nn::Rng(stream_seed(config_.train.seed, kValidationStream));

    const int B = config_.train.batch_size, Te = model_config_.encoder_steps, To = model_config_.decoder_steps;
    enc_in_.resize(static_cast<Eigen::Index>(B) * Te, model_config_.input_dim);    // B*Te x Din
    known_.resize(B, model_config_.motion_dim);                                     // B x D
    chain_seed_.resize(B, model_config_.motion_dim);                                // B x D
    target_.resize(static_cast<Eigen::Index>(B) * To, model_config_.motion_dim);   // B*To x D
    d_pred_.resize(target_.rows(), target_.cols());
    const int V = config_.train.eval_windows;
    val_enc_in_.resize(static_cast<Eigen::Index>(V) * Te, model_config_.input_dim);
    val_known_.resize(V, model_config_.motion_dim);
    val_target_.resize(static_cast<Eigen::Index>(V) * To, model_config_.motion_dim);
    baseline_.resize(val_target_.rows(), val_target_.cols());
  }

  // Continues from the run's checkpoint-latest: weights, optimiser state, RNG streams, period sums.
  void restore() {
    const TrainedModel& latest = *source_model_;
    const std::string& from = latest.path;
    const json& h = latest.checkpoint.header;
    // Header fields the model loader does not check; one of an unexpected type (e.g. "task": 3)
    // makes nlohmann::json throw, reported as bad data below.
    try {
      if (h.value("task", "") != to_string(task_)) {
        throw DataError("checkpoint '" + from + "' is from a " + h.value("task", std::string("?")) +
                        " run, not " + to_string(task_));
      }
      if (latest.model_config.arrangement != model_config_.arrangement ||
          latest.model_config.hidden != model_config_.hidden ||
          latest.model_config.input_dim != model_config_.input_dim ||
          latest.model_config.motion_dim != model_config_.motion_dim ||
          latest.model_config.encoder_steps != model_config_.encoder_steps ||
          latest.model_config.decoder_steps != model_config_.decoder_steps) {
        throw DataError("checkpoint '" + from + "': its model " + h.at("model").dump() +
                        " differs from the one the config describes");
      }
      restore_tensors(latest.checkpoint, "param/", model_->parameters(), from);
      const json& optimizer = h.at("optimizer");
      if (optimizer.value("kind", "") != nn::to_string(config_.optim.kind)) {
        throw DataError("checkpoint '" + from + "': optimiser " + optimizer.dump() + ", config key 'optim.kind' is " +
                        nn::to_string(config_.optim.kind));
      }
      restore_tensors(latest.checkpoint, "optim/", optimizer_->state(), from);
      optimizer_->set_step_count(optimizer.at("step_count").get<std::int64_t>());
      train_rng_.set_state(h.at("rng").at("train").get<std::string>());
      val_rng_.set_state(h.at("rng").at("validation").get<std::string>());
      const json& p = h.at("progress");
      period_ = Period::from_json(p.at("period"));
      if (!p.at("best_validation_mse").is_null()) {
        best_mse_ = p.at("best_validation_mse").get<double>();
        best_iteration_ = p.at("best_iteration").get<long long>();
      }
      previous_seconds_ = p.at("elapsed_seconds").get<double>();
    } catch (const json::exception& e) {
      throw DataError("checkpoint '" + from + "': task, optimiser or progress fields: " + e.what());
    }
    start_iteration_ = latest.iteration;
    last_saved_iteration_ = latest.iteration;
    // Records after the checkpoint belong to the lost part of the run and are written again.
    std::ifstream in(path("train-log.jsonl"));
    std::string line;
    while (std::getline(in, line)) {
      if (line.empty()) continue;
      json record = json::parse(line, nullptr, false);
      // Lines that do not parse or have no integer iteration (cut by a kill) are dropped.
      if (record.is_discarded() || !record.is_object() || !record.contains("iteration") ||
          !record["iteration"].is_number_integer()) {
        continue;
      }
      if (record["iteration"].get<long long>() <= start_iteration_) records_.push_back(record);
    }
    rewrite_log();
    write_config();
    log_info("resuming " + config_.train.out + " at iteration " + std::to_string(start_iteration_));
    source_model_.reset();
  }

  // ---- training loop ---------------------------------------------------------------------------

  TrainResult loop() {
    start_time_ = Clock::now();
    period_start_ = start_time_;
    last_progress_ = start_time_ - std::chrono::hours(1);
    log_stream_.open(path("train-log.jsonl"), std::ios::app);
    if (!log_stream_) throw RuntimeFailure("cannot append to '" + path("train-log.jsonl") + "'");
    const long long iterations = config_.train.iterations;
    long long completed = start_iteration_;
    for (long long it = start_iteration_ + 1; it <= iterations; ++it) {
      if (interrupt_->load()) {
        save(kLatestCheckpoint, completed);
        end_progress();
        throw Interrupted("interrupted after iteration " + std::to_string(completed) + "; state saved to " +
                          path(kLatestCheckpoint) + " (continue with --resume " + config_.train.out + ")");
      }
      auto windows = train_sampler_->draw(train_rng_, config_.train.batch_size);
      const int K = config_.train.chain_windows, To = model_config_.decoder_steps;
      double mse = 0, angle = 0;
      model_->zero_grad();
      for (int k = 0; k < K; ++k) {
        metrics::fill_batch(windows, train_data_, shape_, task_ == Task::kSpeech, enc_in_, known_, target_);
        if (k > 0) known_ = chain_seed_;  // the model's own last frame of the window before (detached)
        if (config_.train.seed_noise > 0) {
          for (Eigen::Index i = 0; i < known_.size(); ++i) {
            known_.data()[i] += static_cast<float>(config_.train.seed_noise * train_rng_.normal());
          }
        }
        const Mat& prediction = model_->forward(enc_in_, known_);
        const double window_mse = nn::mse_loss(prediction, target_, &d_pred_);
        if (!std::isfinite(window_mse)) diverged(it, "training loss", window_mse);
        mse += window_mse / K;
        angle += angle_loss_(prediction, target_) / K;
        if (k + 1 < K) {
          for (Eigen::Index b = 0; b < known_.rows(); ++b) chain_seed_.row(b) = prediction.row(b * To + To - 1);
          for (corpus::Window& w : windows) w.start += To;
        }
        if (K > 1) d_pred_ *= 1.0f / static_cast<float>(K);  // the loss is the mean over the chain
        model_->backward(d_pred_);
      }
      const nn::OptimizerStepStats stats = optimizer_->step();
      if (!std::isfinite(stats.grad_norm)) diverged(it, "gradient norm", stats.grad_norm);
      last_lr_ = stats.learning_rate;
      period_.sum_mse += mse;
      period_.sum_angle += angle;
      period_.sum_grad_norm += stats.grad_norm;
      period_.steps += 1;
      completed = it;
      if (it % config_.train.eval_every == 0) evaluate_and_record(it);
      if (config_.train.checkpoint_every > 0 && it % config_.train.checkpoint_every == 0) {
        save(periodic_checkpoint_name(it), it);
      }
      progress(it, mse);
      if (hooks_.after_step) hooks_.after_step(it);
    }
    end_progress();
    save(kLatestCheckpoint, completed);
    // A run shorter than one evaluation period still leaves a model to predict with.
    if (!fs::exists(path(kBestCheckpoint))) save(kBestCheckpoint, completed);
    TrainResult result;
    result.run_dir = config_.train.out;
    result.iterations = completed;
    result.best_validation_mse = best_mse_;
    result.best_iteration = best_iteration_;
    result.records = records_;
    return result;
  }

  void evaluate_and_record(long long it) {
    const auto windows = val_sampler_->draw(val_rng_, config_.train.eval_windows);
    metrics::fill_batch(windows, val_data_, shape_, task_ == Task::kSpeech, val_enc_in_, val_known_, val_target_);
    const Mat& prediction = model_->forward(val_enc_in_, val_known_);
    const metrics::WindowLosses losses = metrics::window_losses(prediction, val_known_, val_target_,
                                                                model_config_.decoder_steps, angle_loss_, baseline_);
    const double val_mse = losses.model.mse;
    const auto now = Clock::now();
    const double period_seconds = std::chrono::duration<double>(now - period_start_).count();
    period_start_ = now;
    const double steps = static_cast<double>(std::max<long long>(period_.steps, 1));
    const bool best = !std::isfinite(val_mse) ? false : (best_iteration_ == 0 || val_mse < best_mse_);
    json record = {
        {"iteration", it},
        {"learning_rate", last_lr_},
        {"train_mse", period_.sum_mse / steps},
        {"train_angle_loss", period_.sum_angle / steps},
        {"train_grad_norm", period_.sum_grad_norm / steps},
        {"period_steps", period_.steps},
        {"validation_mse", val_mse},
        {"validation_angle_loss", losses.model.angle},
        {"zero_velocity_mse", losses.zero_velocity.mse},
        {"zero_velocity_angle_loss", losses.zero_velocity.angle},
        {"mean_pose_mse", losses.mean_pose.mse},
        {"mean_pose_angle_loss", losses.mean_pose.angle},
        {"best", best},
        {"seconds", elapsed_seconds()},
        {"sequences_per_second",
         period_seconds > 0 ? static_cast<double>(period_.steps) * config_.train.batch_size / period_seconds : 0.0},
    };
    if (!std::isfinite(val_mse)) diverged(it, "validation loss", val_mse);
    period_ = Period{};
    if (best) {
      best_mse_ = val_mse;
      best_iteration_ = it;
    }
    records_.push_back(record);
    log_stream_ << record.dump() << "\n";
    log_stream_.flush();
    if (!log_stream_) throw RuntimeFailure("writing '" + path("train-log.jsonl") + "' failed (disk full?)");
    if (best) save(kBestCheckpoint, it);
    save(kLatestCheckpoint, it);
    report(record);
  }

  [[noreturn]] void diverged(long long it, const char* what, double value) {
    end_progress();
    std::string kept = "no checkpoint was written yet";
    if (fs::exists(path(kLatestCheckpoint))) {
      kept = "the last good checkpoint is kept: " + path(kLatestCheckpoint) + " (iteration " +
             std::to_string(last_saved_iteration_) + ")";
    }
    std::ostringstream text;
    text << "training diverged at iteration " << it << ": " << what << " is " << value
         << " (try a lower optim.learning_rate or optim.clip_global_norm); " << kept;
    throw RuntimeFailure(text.str());
  }

  // ---- checkpoints -----------------------------------------------------------------------------

  void save(const std::string& name, long long iteration) {
    Checkpoint c;
    c.header = {
        {"format", kCheckpointFormatName},
        {"task", to_string(task_)},
        {"config", config_to_json(config_)},
        {"model",
         {{"arrangement", nn::to_string(model_config_.arrangement)},
          {"input_dim", model_config_.input_dim},
          {"motion_dim", model_config_.motion_dim},
          {"hidden", model_config_.hidden},
          {"encoder_steps", model_config_.encoder_steps},
          {"decoder_steps", model_config_.decoder_steps},
          {"parameter_count", model_->parameter_count()}}},
        {"representation", corpus_->representation().to_json()},
        {"normalisation", normalisation_json_},
        {"pose_range", pose_range_ ? pose_range_->to_json() : json(nullptr)},
        {"iteration", iteration},
        {"optimizer",
         {{"kind", nn::to_string(config_.optim.kind)},
          {"step_count", optimizer_->step_count()},
          {"learning_rate", optimizer_->learning_rate()},
          {"frozen", optimizer_->frozen_modules()}}},
        {"rng", {{"train", train_rng_.state()}, {"validation", val_rng_.state()}}},
        {"progress",
         {{"period", period_.to_json()},
          {"best_validation_mse", best_iteration_ > 0 ? json(best_mse_) : json(nullptr)},
          {"best_iteration", best_iteration_},
          {"elapsed_seconds", elapsed_seconds()}}},
    };
    append_tensors(c, "param/", model_->parameters());
    append_tensors(c, "optim/", optimizer_->state());
    write_checkpoint(path(name), c);
    if (name == kLatestCheckpoint) last_saved_iteration_ = iteration;
  }

  void rewrite_log() {
    std::string text;
    for (const auto& r : records_) text += r.dump() + "\n";
    write_file_atomically(path("train-log.jsonl"), text);
  }

  // ---- output ----------------------------------------------------------------------------------

  double elapsed_seconds() const {
    return previous_seconds_ + std::chrono::duration<double>(Clock::now() - start_time_).count();
  }

  void log_info(const std::string& line) {
    if (config_.train.quiet) return;
    end_progress();
    log_ << line << "\n";
  }

  void report(const json& r) {
    if (config_.train.quiet) return;
    std::ostringstream line;
    line << std::setprecision(4) << "iter " << r["iteration"].get<long long>() << "  lr "
         << r["learning_rate"].get<double>() << "  train mse " << r["train_mse"].get<double>() << " angle "
         << r["train_angle_loss"].get<double>() << "  val mse " << r["validation_mse"].get<double>() << " angle "
         << r["validation_angle_loss"].get<double>() << "  (zero-velocity " << r["zero_velocity_mse"].get<double>()
         << "/" << r["zero_velocity_angle_loss"].get<double>() << ", mean pose " << r["mean_pose_mse"].get<double>()
         << "/" << r["mean_pose_angle_loss"].get<double>() << ")  " << std::setprecision(3)
         << r["sequences_per_second"].get<double>() << " seq/s" << (r["best"].get<bool>() ? "  *best" : "");
    log_info(line.str());
  }

  void progress(long long it, double loss) {
    if (config_.train.quiet) return;
    const auto now = Clock::now();
    const double since = std::chrono::duration<double>(now - last_progress_).count();
    const bool last = it == config_.train.iterations;
    if (!(hooks_.terminal ? since >= 0.2 || last : since >= config_.train.progress_seconds)) return;
    last_progress_ = now;
    const double run_seconds = std::chrono::duration<double>(now - start_time_).count();
    const double rate = run_seconds > 0 ? static_cast<double>(it - start_iteration_) / run_seconds : 0.0;
    std::ostringstream line;
    line << "iter " << it << "/" << config_.train.iterations << "  loss " << std::setprecision(4) << loss << "  "
         << std::setprecision(3) << rate << " it/s  ETA "
         << format_duration(rate > 0 ? static_cast<double>(config_.train.iterations - it) / rate : -1);
    if (hooks_.terminal) {
      log_ << "\r" << line.str() << "\033[K" << std::flush;
      progress_shown_ = true;
    } else {
      log_ << line.str() << "\n";
    }
  }

  void end_progress() {
    if (progress_shown_) {
      log_ << "\n";
      progress_shown_ = false;
    }
  }

  // ---- state -----------------------------------------------------------------------------------

  Config config_;
  Task task_;
  std::string resume_dir_;
  TrainHooks hooks_;
  std::ostream& log_;
  const std::atomic<bool>* interrupt_;

  std::unique_ptr<TrainedModel> source_model_;  // resume checkpoint or pretrained decoder
  std::unique_ptr<corpus::Corpus> corpus_;
  corpus::Normalizer motion_norm_, audio_norm_;
  json normalisation_json_;
  std::optional<metrics::PoseRange> pose_range_;  // of the training takes, for realism (checkpoint header)
  corpus::WindowShape shape_;
  std::vector<metrics::NormalisedTake> train_data_, val_data_;
  std::unique_ptr<corpus::WindowSampler> train_sampler_, val_sampler_;
  metrics::AngleLoss angle_loss_;  // in the representation's units (radians for exponential maps)

  nn::Seq2SeqConfig model_config_;
  std::unique_ptr<nn::Seq2Seq<float>> model_;
  std::unique_ptr<nn::Optimizer<float>> optimizer_;
  nn::Rng train_rng_, val_rng_;

  // Batch buffers, allocated once.
  Mat enc_in_, known_, target_, d_pred_;                   // B*Te x Din, B x D, B*To x D, B*To x D
  Mat chain_seed_;                                         // B x D: next chained window's known pose
  Mat val_enc_in_, val_known_, val_target_, baseline_;     // same with V validation windows

  long long start_iteration_ = 0;
  long long last_saved_iteration_ = 0;
  Period period_;
  double best_mse_ = std::numeric_limits<double>::infinity();
  long long best_iteration_ = 0;
  double last_lr_ = 0;
  double previous_seconds_ = 0;
  std::vector<json> records_;
  std::ofstream log_stream_;
  Clock::time_point start_time_, period_start_, last_progress_;
  bool progress_shown_ = false;
};

}  // namespace

const char* to_string(Task task) { return task == Task::kMotion ? "motion" : "speech"; }

json task_defaults(Task task) {
  if (task == Task::kMotion) {
    return {{"model", {{"arrangement", "motion_pretrain"}, {"encoder_steps", 200}, {"decoder_steps", 15}}},
            {"corpus", {{"audio", false}}}};
  }
  return {{"model", {{"arrangement", "speech_shallow"}, {"encoder_steps", 200}, {"decoder_steps", 20}}},
          {"corpus", {{"audio", true}}}};
}

TrainResult run_training(const Config& config, Task task, const std::string& resume_dir, const TrainHooks& hooks) {
  Session session(config, task, resume_dir, hooks);
  return session.run();
}

void install_interrupt_handlers() {
  std::signal(SIGINT, on_interrupt_signal);
  std::signal(SIGTERM, on_interrupt_signal);
}

const std::atomic<bool>& interrupt_flag() { return g_interrupt; }

}  // namespace gesturegru::train
