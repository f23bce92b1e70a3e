#include "gesturegru/train/trainer.h"

#include <unistd.h>

#include <chrono>
#include <cmath>
#include <csignal>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>

#include "gesturegru/metrics/window_metrics.h"
#include "gesturegru/nn/float_mode.h"
#include "gesturegru/nn/loss.h"
#include "gesturegru/nn/optimizer.h"
#include "gesturegru/util/rng.h"
#include "gesturegru/nn/seq2seq.h"
#include "gesturegru/train/checkpoint.h"
#include "gesturegru/train/run_state.h"
#include "gesturegru/train/trained_model.h"
#include "gesturegru/train/training_data.h"
#include "gesturegru/train/training_report.h"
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

class Session {
 public:
  Session(const Config& config, Task task, const std::string& resume_dir, const TrainHooks& hooks)
      : config_(config), task_(task), resume_dir_(resume_dir), hooks_(hooks),
        log_(hooks.log ? *hooks.log : std::cerr),
        interrupt_(hooks.interrupt ? hooks.interrupt : &g_interrupt),
        report_(log_, config.train.quiet, hooks.terminal, config.train.progress_seconds, config.train.iterations) {}

  TrainResult run() {
    check_task();
    prepare_run_folder();
    nn::set_num_threads(config_.train.threads);
    // FTZ + DAZ on this thread and the OpenMP workers for the whole run (nn/float_mode.h).
    const nn::ScopedFloatMode float_mode(config_.numerics.flush_denormals);
    data_ = prepare_training_data(config_, task_, resume_dir_, path("normalisation.json"), log_);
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

  void build_model() {
    model_config_ = config_.model;
    model_config_.motion_dim = data_.motion_norm.model_dim();
    model_config_.input_dim = task_ == Task::kMotion ? data_.motion_norm.model_dim() : data_.audio_norm.model_dim();
    model_config_.validate();
    model_ = std::make_unique<nn::Seq2Seq<float>>(model_config_);
    nn::Rng init_rng(stream_seed(config_.train.seed, kInitStream));
    model_->initialize(init_rng);
    const TrainedModel* source = data_.source_model.get();
    if (resume_dir_.empty() && source) {
      // --init-decoder: the pretrained decoder's GRU and output projection.
      std::vector<nn::NamedTensor<float>> decoder;
      for (const auto& t : model_->parameters()) {
        if (t.module == "decoder") decoder.push_back(t);
      }
      restore_tensors(source->checkpoint, "param/", decoder, source->path);
      report_.info("decoder initialised from " + source->path + " (iteration " + std::to_string(source->iteration) +
                   ")");
    }
    optimizer_ = std::make_unique<nn::Optimizer<float>>(config_.optim, model_->parameters(), model_->gradients());
    optimizer_->set_frozen_modules(config_.train.freeze);
    state_.train_rng = nn::Rng(stream_seed(config_.train.seed, kTrainStream));
    state_.validation_rng = nn::Rng(stream_seed(config_.train.seed, kValidationStream));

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
    const TrainedModel& latest = *data_.source_model;
    restore_training(latest, task_, config_, model_config_, *model_, *optimizer_, state_);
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
    report_.info("resuming " + config_.train.out + " at iteration " + std::to_string(start_iteration_));
    data_.source_model.reset();
  }

  // ---- training loop ---------------------------------------------------------------------------

  TrainResult loop() {
    start_time_ = Clock::now();
    period_start_ = start_time_;
    log_stream_.open(path("train-log.jsonl"), std::ios::app);
    if (!log_stream_) throw RuntimeFailure("cannot append to '" + path("train-log.jsonl") + "'");
    const long long iterations = config_.train.iterations;
    long long completed = start_iteration_;
    for (long long it = start_iteration_ + 1; it <= iterations; ++it) {
      if (interrupt_->load()) {
        save(kLatestCheckpoint, completed);
        report_.end_progress();
        throw Interrupted("interrupted after iteration " + std::to_string(completed) + "; state saved to " +
                          path(kLatestCheckpoint) + " (continue with --resume " + config_.train.out + ")");
      }
      auto windows = data_.train_sampler->draw(state_.train_rng, config_.train.batch_size);
      const int K = config_.train.chain_windows, To = model_config_.decoder_steps;
      double mse = 0, angle = 0;
      model_->zero_grad();
      for (int k = 0; k < K; ++k) {
        metrics::fill_batch(windows, data_.train, data_.shape, task_ == Task::kSpeech, enc_in_, known_, target_);
        if (k > 0) known_ = chain_seed_;  // the model's own last frame of the window before (detached)
        if (config_.train.seed_noise > 0) {
          for (Eigen::Index i = 0; i < known_.size(); ++i) {
            known_.data()[i] += static_cast<float>(config_.train.seed_noise * state_.train_rng.normal());
          }
        }
        const Mat& prediction = model_->forward(enc_in_, known_);
        const double window_mse = nn::mse_loss(prediction, target_, &d_pred_);
        if (!std::isfinite(window_mse)) diverged(it, "training loss", window_mse);
        mse += window_mse / K;
        angle += data_.angle_loss(prediction, target_) / K;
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
      state_.period.sum_mse += mse;
      state_.period.sum_angle += angle;
      state_.period.sum_grad_norm += stats.grad_norm;
      state_.period.steps += 1;
      completed = it;
      if (it % config_.train.eval_every == 0) evaluate_and_record(it);
      if (config_.train.checkpoint_every > 0 && it % config_.train.checkpoint_every == 0) {
        save(periodic_checkpoint_name(it), it);
      }
      report_.progress(it, mse, start_iteration_, start_time_);
      if (hooks_.after_step) hooks_.after_step(it);
    }
    report_.end_progress();
    save(kLatestCheckpoint, completed);
    // A run shorter than one evaluation period still leaves a model to predict with.
    if (!fs::exists(path(kBestCheckpoint))) save(kBestCheckpoint, completed);
    TrainResult result;
    result.run_dir = config_.train.out;
    result.iterations = completed;
    result.best_validation_mse = state_.best_mse;
    result.best_iteration = state_.best_iteration;
    result.records = records_;
    return result;
  }

  void evaluate_and_record(long long it) {
    const auto windows = data_.validation_sampler->draw(state_.validation_rng, config_.train.eval_windows);
    metrics::fill_batch(windows, data_.validation, data_.shape, task_ == Task::kSpeech, val_enc_in_, val_known_,
                        val_target_);
    const Mat& prediction = model_->forward(val_enc_in_, val_known_);
    const metrics::WindowLosses losses = metrics::window_losses(prediction, val_known_, val_target_,
                                                                model_config_.decoder_steps, data_.angle_loss, baseline_);
    const double val_mse = losses.model.mse;
    const auto now = Clock::now();
    const double period_seconds = std::chrono::duration<double>(now - period_start_).count();
    period_start_ = now;
    Period& period = state_.period;
    const double steps = static_cast<double>(std::max<long long>(period.steps, 1));
    const bool best = !std::isfinite(val_mse) ? false : (state_.best_iteration == 0 || val_mse < state_.best_mse);
    json record = {
        {"iteration", it},
        {"learning_rate", last_lr_},
        {"train_mse", period.sum_mse / steps},
        {"train_angle_loss", period.sum_angle / steps},
        {"train_grad_norm", period.sum_grad_norm / steps},
        {"period_steps", period.steps},
        {"validation_mse", val_mse},
        {"validation_angle_loss", losses.model.angle},
        {"zero_velocity_mse", losses.zero_velocity.mse},
        {"zero_velocity_angle_loss", losses.zero_velocity.angle},
        {"mean_pose_mse", losses.mean_pose.mse},
        {"mean_pose_angle_loss", losses.mean_pose.angle},
        {"best", best},
        {"seconds", elapsed_seconds()},
        {"sequences_per_second",
         period_seconds > 0 ? static_cast<double>(period.steps) * config_.train.batch_size / period_seconds : 0.0},
    };
    if (!std::isfinite(val_mse)) diverged(it, "validation loss", val_mse);
    period = Period{};
    if (best) {
      state_.best_mse = val_mse;
      state_.best_iteration = it;
    }
    records_.push_back(record);
    log_stream_ << record.dump() << "\n";
    log_stream_.flush();
    if (!log_stream_) throw RuntimeFailure("writing '" + path("train-log.jsonl") + "' failed (disk full?)");
    if (best) save(kBestCheckpoint, it);
    save(kLatestCheckpoint, it);
    report_.record(record);
  }

  [[noreturn]] void diverged(long long it, const char* what, double value) {
    report_.end_progress();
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
    const Checkpoint c = training_checkpoint(config_, task_, data_, model_config_, *model_, *optimizer_, state_,
                                             iteration, elapsed_seconds());
    write_checkpoint(path(name), c);
    if (name == kLatestCheckpoint) last_saved_iteration_ = iteration;
  }

  void rewrite_log() {
    std::string text;
    for (const auto& r : records_) text += r.dump() + "\n";
    write_file_atomically(path("train-log.jsonl"), text);
  }

  double elapsed_seconds() const {
    return state_.previous_seconds + std::chrono::duration<double>(Clock::now() - start_time_).count();
  }

  // ---- state -----------------------------------------------------------------------------------

  Config config_;
  Task task_;
  std::string resume_dir_;
  TrainHooks hooks_;
  std::ostream& log_;
  const std::atomic<bool>* interrupt_;

  TrainingReport report_;
  TrainingData data_;

  nn::Seq2SeqConfig model_config_;
  std::unique_ptr<nn::Seq2Seq<float>> model_;
  std::unique_ptr<nn::Optimizer<float>> optimizer_;
  RunState state_;

  // Batch buffers, allocated once.
  Mat enc_in_, known_, target_, d_pred_;                   // B*Te x Din, B x D, B*To x D, B*To x D
  Mat chain_seed_;                                         // B x D: next chained window's known pose
  Mat val_enc_in_, val_known_, val_target_, baseline_;     // same with V validation windows

  long long start_iteration_ = 0;
  long long last_saved_iteration_ = 0;
  double last_lr_ = 0;
  std::vector<json> records_;
  std::ofstream log_stream_;
  Clock::time_point start_time_, period_start_;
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
