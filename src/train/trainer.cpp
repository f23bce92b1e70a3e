#include "gesturegru/train/trainer.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <ostream>
#include <sstream>

#include "gesturegru/util/hash.h"
#include "gesturegru/metrics/window_metrics.h"
#include "gesturegru/nn/critic.h"
#include "gesturegru/nn/float_mode.h"
#include "gesturegru/nn/kernel_level.h"
#include "gesturegru/nn/loss.h"
#include "gesturegru/nn/optimizer.h"
#include "gesturegru/util/rng.h"
#include "gesturegru/nn/seq2seq.h"
#include "gesturegru/model/checkpoint.h"
#include "gesturegru/predict/predictor.h"
#include "gesturegru/train/run_state.h"
#include "gesturegru/model/trained_model.h"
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

// Independent streams from one seed (splitmix64 finaliser): initialisation, batches, validation.
std::uint64_t stream_seed(int seed, std::uint64_t stream) {
  std::uint64_t z = static_cast<std::uint64_t>(static_cast<std::int64_t>(seed)) * 0x9E3779B97F4A7C15ULL +
                    (stream + 1) * 0xD1B54A32D192ED03ULL;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  return z ^ (z >> 31);
}
constexpr std::uint64_t kInitStream = 0, kTrainStream = 1, kValidationStream = 2, kFixedValidationStream = 3,
                        kCriticInitStream = 4;

// Keys ranks may set differently (their own machine's threads, their own progress line).
bool rank_local_key(const std::string& key) {
  return key == "train.threads" || key == "train.quiet" || key == "train.progress_seconds";
}

// The first key where `mine` differs from `theirs` (flattened "section.key"), "" when none.
std::string first_difference(const json& mine, const json& theirs, const std::string& prefix = "") {
  if (!mine.is_object() || !theirs.is_object()) {
    return mine == theirs ? "" : "key '" + prefix + "' is " + mine.dump() + " here, " + theirs.dump() + " on rank 0";
  }
  auto key_of = [&](const std::string& name) { return prefix.empty() ? name : prefix + "." + name; };
  for (auto it = mine.begin(); it != mine.end(); ++it) {
    const std::string key = key_of(it.key());
    if (rank_local_key(key)) continue;
    if (!theirs.contains(it.key())) return "key '" + key + "' is " + it.value().dump() + " here, absent on rank 0";
    const std::string d = first_difference(it.value(), theirs[it.key()], key);
    if (!d.empty()) return d;
  }
  for (auto it = theirs.begin(); it != theirs.end(); ++it) {
    if (!mine.contains(it.key())) {
      return "key '" + key_of(it.key()) + "' is absent here, " + it.value().dump() + " on rank 0";
    }
  }
  return "";
}

class Session {
 public:
  Session(const config::Config& config, Task task, const std::string& resume_dir, const TrainHooks& hooks)
      : config_(config), task_(task), resume_dir_(resume_dir), hooks_(hooks),
        comm_(hooks.communicator ? *hooks.communicator : single_process_),
        // Ranks other than 0 write nothing: their corpus is rank 0's (checked), their losses too.
        log_(comm_.rank() != 0 || !hooks.log ? null_log_ : *hooks.log),
        interrupt_(hooks.interrupt ? hooks.interrupt : &not_interrupted_),
        report_(log_, config.train.quiet || comm_.rank() != 0, hooks.terminal, config.train.progress_seconds,
                config.train.iterations) {}

  TrainResult run() {
    parallel::run_together(comm_, [&] { check_task(); });
    if (distributed()) parallel::run_together(comm_, [&] { check_same_config(); });
    parallel::run_together(comm_, [&] { if (root()) prepare_run_folder(); });
    // FTZ + DAZ on this thread and the OpenMP workers for the whole run (nn/float_mode.h).
    const nn::ScopedFloatMode float_mode(config_.numerics.flush_denormals, config_.train.threads);
    parallel::run_together(comm_, [&] {
      data_ = prepare_training_data(config_, task_, resume_dir_, root() ? path("normalisation.json") : "", log_);
    });
    if (distributed()) parallel::run_together(comm_, [&] { check_same_corpus(); });
    parallel::run_together(comm_, [&] {
      build_model();
      if (!resume_dir_.empty()) restore();
    });
    return loop();
  }

 private:
  // ---- ranks ---------------------------------------------------------------------------------

  bool distributed() const { return comm_.size() > 1; }
  bool root() const { return comm_.rank() == 0; }

  // Every rank must train the same run: rank 0's resolved config, key for key.
  void check_same_config() {
    std::string theirs = config::config_to_json(config_).dump();
    comm_.broadcast(theirs);
    const std::string difference = first_difference(config::config_to_json(config_), json::parse(theirs));
    if (!difference.empty()) {
      throw ConfigError("the config differs from rank 0's (every rank must train the same run): " + difference);
    }
  }

  // ... on the same corpus: the same takes in the same split, with the same frames (hashes of the
  // loaded motion and audio, so a different file of the same name is found).
  void check_same_corpus() {
    std::string lines;
    auto describe = [&](const std::vector<const corpus::Take*>& takes, const char* split) {
      for (const auto* take : takes) {
        std::uint64_t h = fnv1a64(take->motion.data(), sizeof(float) * static_cast<std::size_t>(take->motion.size()));
        if (take->audio.size() > 0) {
          h = fnv1a64(take->audio.data(), sizeof(float) * static_cast<std::size_t>(take->audio.size()), h);
        }
        lines += std::string(split) + " take '" + take->name + "': " + std::to_string(take->num_frames()) +
                 " frames, content hash " + hex64(h) + "\n";
      }
    };
    describe(data_.corpus->training_takes(), "training");
    describe(data_.corpus->validation_takes(), "validation");
    std::string theirs = lines;
    comm_.broadcast(theirs);
    if (theirs == lines) return;
    // The first line that differs (the texts do, so one does).
    std::istringstream a(lines), b(theirs);
    std::string mine_line, their_line;
    bool more_a = true, more_b = true;
    while (more_a && more_b && mine_line == their_line) {
      more_a = static_cast<bool>(std::getline(a, mine_line));
      more_b = static_cast<bool>(std::getline(b, their_line));
    }
    throw DataError("the corpus '" + config_.corpus.folder + "' differs from rank 0's (every rank must read the "
                    "same files): here " + (more_a ? mine_line : "no further take") + "; on rank 0 " +
                    (more_b ? their_line : "no further take"));
  }

  // Rank-equal parameters (the same summed gradients, the same step): a hash per rank, compared
  // at every evaluation. A difference (a rank that computes differently) stops the run.
  void check_same_parameters(long long it) {
    std::uint64_t h = kFnvOffset;
    for (const auto& t : model_->parameters()) {
      h = fnv1a64(t.data, sizeof(float) * static_cast<std::size_t>(t.size()), h);
    }
    const std::vector<std::string> all = comm_.allgather(hex64(h));
    for (int r = 1; r < comm_.size(); ++r) {
      if (all[static_cast<std::size_t>(r)] != all[0]) {
        throw parallel::AllRanksError<RuntimeFailure>("at iteration " + std::to_string(it) + " the parameters of rank " +
                                            std::to_string(r) + " (hash " + all[static_cast<std::size_t>(r)] +
                                            ") differ from rank 0's (" + all[0] +
                                            "): the ranks no longer train the same model");
      }
    }
  }

  // Sums the gradients of this rank's share of the batch over the ranks, with the losses and the
  // stop flag (a signal to any rank stops every rank after this step).
  void allreduce_step(double& mse, double& angle) {
    double scalars[3] = {mse, angle, interrupt_->load() ? 1.0 : 0.0};
    gradient_sum_->finish(comm_, scalars, 3);
    mse = scalars[0];
    angle = scalars[1];
    stop_requested_ = scalars[2] > 0;
  }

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
    if (resume_dir_.empty() && fs::exists(fs::path(out) / model::kLatestCheckpoint)) {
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

  void write_config() { write_file_atomically(path("config.json"), config::config_to_json(config_).dump(2) + "\n"); }

  std::string path(const std::string& name) const { return (fs::path(config_.train.out) / name).string(); }

  void build_model() {
    report_.info(nn::kernel_level_summary());  // a slow run explained in one line
    model_config_ = config_.model;
    model_config_.motion_dim = data_.motion_norm.model_dim();
    model_config_.input_dim = task_ == Task::kMotion ? data_.motion_norm.model_dim() : data_.audio_norm.model_dim();
    model_config_.validate();
    model_ = std::make_unique<nn::Seq2Seq<float>>(model_config_);
    model_->set_threads(config_.train.threads);  // 0: nn::num_threads(), the process default
    nn::Rng init_rng(stream_seed(config_.train.seed, kInitStream));
    model_->initialize(init_rng);
    const model::TrainedModel* source = data_.source_model.get();
    if (resume_dir_.empty() && source) {
      // --init-decoder: the pretrained decoder's GRU and output projection.
      std::vector<nn::NamedTensor<float>> decoder;
      for (const auto& t : model_->parameters()) {
        if (t.module == "decoder") decoder.push_back(t);
      }
      model::restore_tensors(source->checkpoint, "param/", decoder, source->path);
      report_.info("decoder initialised from " + source->path + " (iteration " + std::to_string(source->iteration) +
                   ")");
    }
    optimizer_ = std::make_unique<nn::Optimizer<float>>(config_.optim, model_->parameters(), model_->gradients());
    optimizer_->set_frozen_modules(config_.train.freeze);
    state_.train_rng = nn::Rng(stream_seed(config_.train.seed, kTrainStream));
    state_.validation_rng = nn::Rng(stream_seed(config_.train.seed, kValidationStream));

    const int N = comm_.size();
    global_batch_ = config_.train.rank_batch_size > 0 ? config_.train.rank_batch_size * N : config_.train.batch_size;
    if (global_batch_ < N) {
      throw ConfigError("config key 'train.batch_size' (--batch-size): " + std::to_string(global_batch_) +
                        " windows cannot be shared by " + std::to_string(N) +
                        " ranks (each needs at least one; or set train.rank_batch_size)");
    }
    const parallel::Share share = parallel::share_of(static_cast<std::size_t>(global_batch_), comm_.rank(), N);
    local_begin_ = static_cast<int>(share.begin);
    const int B = static_cast<int>(share.end - share.begin);  // this rank's windows
    if (distributed() && config_.train.best_by == "whole_takes") {
      throw ConfigError("config key 'train.best_by': whole_takes is not supported under mpirun (every rank would "
                        "predict the validation takes); use validation_mse");
    }
    if (distributed()) {
      std::vector<nn::NamedTensor<float>> stepped;  // frozen modules' gradients are not used
      for (const auto& g : model_->gradients()) {
        if (std::find(config_.train.freeze.begin(), config_.train.freeze.end(), g.module) == config_.train.freeze.end()) {
          stepped.push_back(g);
        }
      }
      gradient_sum_ = std::make_unique<parallel::GradientSum>(stepped, config_.train.allreduce_bucket_mb);
      if (config_.train.allreduce_overlap) {
        start_module_sum_ = [this](const std::string& module) { gradient_sum_->start_module(comm_, module); };
      }
      report_.info("data-parallel: " + std::to_string(N) + " ranks, " + std::to_string(B) + " of " +
                   std::to_string(global_batch_) + " windows per step on rank 0; " +
                   std::to_string(gradient_sum_->bytes()) + " bytes of gradients summed per step in " +
                   std::to_string(gradient_sum_->buckets()) + " buckets");
    }
    if (config_.train.seed_noise > 0) noise_.resize(global_batch_, model_config_.motion_dim);  // G x D
    if (!data_.rest_audio.empty()) rest_.resize(static_cast<std::size_t>(global_batch_));          // G
    if (config_.train.fixed_validation) {
      nn::Rng rng(stream_seed(config_.train.seed, kFixedValidationStream));
      fixed_validation_ = data_.validation_sampler->draw(rng, config_.train.eval_windows);
    }
    const int Te = model_config_.encoder_steps, To = model_config_.decoder_steps;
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
    if (config_.train.adversarial_loss > 0) build_critic();
  }

  // train.adversarial_loss: the critic, its Adam and its workspaces.
  void build_critic() {
    if (distributed()) {
      throw ConfigError("config key 'train.adversarial_loss': the critic is not supported under mpirun (each rank "
                        "would train its own); set it to 0 or run one process");
    }
    const int Dc = task_ == Task::kSpeech ? model_config_.input_dim : 0;  // speech of the predicted frames
    critic_ = std::make_unique<nn::MotionCritic<float>>(model_config_.motion_dim, Dc, config_.train.critic_hidden,
                                                        nn::parse_critic_input(config_.train.critic_input));
    critic_->set_threads(config_.train.threads);
    nn::Rng rng(stream_seed(config_.train.seed, kCriticInitStream));
    critic_->initialize(rng);
    nn::OptimizerOptions adam;
    adam.kind = nn::OptimizerKind::kAdam;
    adam.learning_rate = config_.train.critic_learning_rate;
    adam.beta1 = 0.5;  // the usual choice for adversarial training (Radford et al. 2016)
    adam.lr_decay_every = 0;
    critic_optimizer_ = std::make_unique<nn::Optimizer<float>>(adam, critic_->parameters(), critic_->gradients());
    const int B = static_cast<int>(known_.rows()), To = model_config_.decoder_steps;
    critic_condition_.resize(static_cast<Eigen::Index>(B) * To, Dc);  // B*To x Dc
  }

  // The adversarial term of one window batch: the critic's least-squares gradient towards the
  // recorded label (1) into d_pred_ (weighted), then one critic step on the recorded (1) and the
  // predicted (0) windows of the same speech and known pose.
  void adversarial_step(const Mat& prediction, double share) {
    const int Te = model_config_.encoder_steps, To = model_config_.decoder_steps;
    if (critic_condition_.cols() > 0) {
      for (Eigen::Index b = 0; b < known_.rows(); ++b) {
        critic_condition_.middleRows(b * To, To) = enc_in_.middleRows(b * Te + Te - To, To);
      }
    }
    critic_->forward(&critic_scores_, prediction, known_, critic_condition_, To);
    state_.period.sum_critic_predicted += share * critic_scores_.mean() / config_.train.chain_windows;
    nn::least_squares_score_loss(critic_scores_, 1.0f, &critic_d_scores_);
    critic_->backward(&d_pred_, critic_d_scores_, static_cast<float>(config_.train.adversarial_loss));
    critic_->zero_grad();  // the model's gradient above also reached the critic's parameters
    nn::least_squares_score_loss(critic_scores_, 0.0f, &critic_d_scores_);
    critic_d_scores_ *= 0.5f;  // the critic's loss is the mean of its two halves
    critic_->backward(nullptr, critic_d_scores_, 0.0f);
    critic_->forward(&critic_scores_, target_, known_, critic_condition_, To);
    state_.period.sum_critic_recorded += share * critic_scores_.mean() / config_.train.chain_windows;
    nn::least_squares_score_loss(critic_scores_, 1.0f, &critic_d_scores_);
    critic_d_scores_ *= 0.5f;
    critic_->backward(nullptr, critic_d_scores_, 0.0f);
    critic_optimizer_->step();
  }

  // Continues from the run's checkpoint-latest: weights, optimiser state, RNG streams, period sums.
  void restore() {
    const model::TrainedModel& latest = *data_.source_model;
    restore_training(latest, task_, config_, model_config_, *model_, *optimizer_, state_);
    if (critic_) {
      const json& h = latest.checkpoint.header;
      if (!h.contains("critic")) {
        throw DataError("checkpoint '" + latest.path + "' has no critic (its run had train.adversarial_loss 0), but "
                        "config key 'train.adversarial_loss' is " + std::to_string(config_.train.adversarial_loss));
      }
      model::restore_tensors(latest.checkpoint, "critic/param/", critic_->parameters(), latest.path);
      model::restore_tensors(latest.checkpoint, "critic/optim/", critic_optimizer_->state(), latest.path);
      critic_optimizer_->set_step_count(h.at("critic").at("step_count").get<std::int64_t>());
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
    if (root()) {
      std::string text;
      for (const auto& r : records_) text += r.dump() + "\n";
      write_file_atomically(path("train-log.jsonl"), text);
      write_config();
    }
    report_.info("resuming " + config_.train.out + " at iteration " + std::to_string(start_iteration_));
    data_.source_model.reset();
  }

  // ---- training loop ---------------------------------------------------------------------------

  // Once a stop was asked for (one process reads its flag; ranks the one they summed at the last
  // step: a signal to any), saves checkpoint-latest and throws Interrupted on every rank.
  void stop_if_asked(long long completed) {
    if (!(distributed() ? stop_requested_ : interrupt_->load())) return;
    save(model::kLatestCheckpoint, completed);
    comm_.barrier();  // no rank ends before rank 0 has saved
    report_.end_progress();
    const std::string message = "interrupted after iteration " + std::to_string(completed) + "; state saved to " +
                                path(model::kLatestCheckpoint) + " (continue with --resume " + config_.train.out + ")";
    if (distributed()) throw parallel::AllRanksError<Interrupted>(message);
    throw Interrupted(message);
  }

  // The step's global batch of windows, and of it this rank's share (all of it for one process).
  auto draw_windows() {
    auto windows = data_.train_sampler->draw(state_.train_rng, global_batch_);
    if (distributed()) {
      windows.erase(windows.begin() + local_begin_ + known_.rows(), windows.end());
      windows.erase(windows.begin(), windows.begin() + local_begin_);
    }
    return windows;
  }

  TrainResult loop() {
    start_time_ = Clock::now();
    period_start_ = start_time_;
    if (root()) {
      log_stream_.open(path("train-log.jsonl"), std::ios::app);
      if (!log_stream_) throw RuntimeFailure("cannot append to '" + path("train-log.jsonl") + "'");
    }
    const long long iterations = config_.train.iterations;
    long long completed = start_iteration_;
    // A peer that hangs between two steps ends the job after this long (setup waits without one).
    comm_.set_timeout(config_.train.rank_timeout_seconds);
    comm_.set_background_progress(static_cast<bool>(start_module_sum_));
    for (long long it = start_iteration_ + 1; it <= iterations; ++it) {
      stop_if_asked(completed);
      auto windows = draw_windows();
      const int K = config_.train.chain_windows, To = model_config_.decoder_steps;
      // The share's part of the batch-mean losses and their gradients.
      const double share = static_cast<double>(known_.rows()) / global_batch_;
      double mse = 0, angle = 0;
      model_->zero_grad();
      if (!rest_.empty()) draw_rest_windows();
      for (int k = 0; k < K; ++k) {
        metrics::fill_batch(windows, data_.train, data_.shape, task_ == Task::kSpeech, enc_in_, known_, target_);
        if (k > 0) known_ = chain_seed_;  // the model's own last frame of the window before (detached)
        if (!rest_.empty()) replace_rest_windows();
        if (config_.train.seed_noise > 0) {
          // The whole batch's noise on every rank, so that the random stream is rank-independent.
          for (Eigen::Index i = 0; i < noise_.size(); ++i) {
            noise_.data()[i] = static_cast<float>(config_.train.seed_noise * state_.train_rng.normal());
          }
          known_ += noise_.middleRows(local_begin_, known_.rows());
        }
        const Mat& prediction = model_->forward(enc_in_, known_);
        const double window_mse = nn::mse_loss(prediction, target_, &d_pred_);
        if (config_.train.velocity_loss > 0) {
          nn::velocity_loss(prediction, target_, To, static_cast<float>(config_.train.velocity_loss), &d_pred_);
        }
        if (config_.train.statistics_loss > 0) {
          nn::motion_statistics_loss(prediction, target_, To, static_cast<float>(config_.train.statistics_loss),
                                     &d_pred_, motion_statistics_);
        }
        if (critic_) adversarial_step(prediction, share);
        mse += share * window_mse / K;
        angle += share * data_.angle_loss(prediction, target_) / K;
        if (k + 1 < K) {
          for (Eigen::Index b = 0; b < known_.rows(); ++b) chain_seed_.row(b) = prediction.row(b * To + To - 1);
          for (corpus::Window& w : windows) w.start += To;
        }
        if (K > 1) d_pred_ *= 1.0f / static_cast<float>(K);  // the loss is the mean over the chain
        if (distributed()) d_pred_ *= static_cast<float>(share);
        // The last window's backward completes the gradients: a finished module's sum starts there.
        model_->backward(d_pred_, k + 1 == K ? start_module_sum_ : no_module_sum_);
      }
      if (distributed()) allreduce_step(mse, angle);
      // The batch's loss (summed over the ranks: every rank stops at the same step).
      if (!std::isfinite(mse)) diverged(it, "training loss", mse);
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
        save(model::periodic_checkpoint_name(it), it);
      }
      report_.progress(it, mse, start_iteration_, start_time_);
      if (hooks_.after_step) hooks_.after_step(it);
    }
    report_.end_progress();
    save(model::kLatestCheckpoint, completed);
    // A run shorter than one evaluation period still leaves a model to predict with.
    if (root() && !fs::exists(path(model::kBestCheckpoint))) save(model::kBestCheckpoint, completed);
    comm_.set_background_progress(false);
    comm_.barrier();  // the run folder is complete when any rank returns
    return TrainResult{config_.train.out, completed, state_.best_mse, state_.best_iteration, records_};
  }

  // train.best_by "whole_takes": the model of this iteration (written as checkpoint-latest, read
  // back as predict reads a checkpoint) predicts every validation take whole; returns the pooled
  // realism numbers and sets *score = speed_hellinger + 10 (1 - in_range_rate).
  nlohmann::json whole_take_score(long long it, double* score) {
    save(model::kLatestCheckpoint, it);
    predict::Predictor predictor(model::load_trained_model(path(model::kLatestCheckpoint)), config_.predict, config_.realism,
                        config_.numerics, config_.train.threads);
    const auto takes = data_.corpus->validation_takes();
    const auto& rep = data_.corpus->representation();
    const double fps = config_.corpus.fps;
    const metrics::PoseRange* range = data_.pose_range ? &*data_.pose_range : nullptr;
    std::vector<metrics::MotionTrace> predicted, truth;
    for (const corpus::Take* take : takes) {
      predicted.push_back(metrics::trace_motion(predictor.predict(take->audio, take->name), rep, fps, range,
                                                config_.realism));
      truth.push_back(metrics::trace_motion(take->motion, rep, fps, range, config_.realism));
    }
    std::vector<const metrics::MotionTrace*> p, t;
    for (std::size_t i = 0; i < predicted.size(); ++i) {
      p.push_back(&predicted[i]);
      t.push_back(&truth[i]);
    }
    const metrics::RealismNumbers n = metrics::pool_realism(p, config_.realism, {}, t);
    *score = n.speed_hellinger + 10.0 * (1.0 - n.in_range_rate);
    if (!std::isfinite(*score)) *score = std::numeric_limits<double>::infinity();  // no pose range or no motion
    return {{"in_range_rate", n.in_range_rate}, {"speed_ratio", n.speed_ratio}, {"speed_hellinger", n.speed_hellinger},
            {"score", *score}};
  }

  // train.rest_windows: which of the global batch's windows rest this step, and on which stretch
  // of the pool (drawn for the whole batch on every rank: the random stream is rank-independent).
  void draw_rest_windows() {
    const auto pool = static_cast<std::uint64_t>(data_.rest_audio.size());
    for (RestWindow& r : rest_) {
      r.source = state_.train_rng.uniform01() < config_.train.rest_windows ? static_cast<int>(state_.train_rng.uniform_int(pool)) : -1;
      if (r.source >= 0) {
        const auto stretch = data_.rest_audio[static_cast<std::size_t>(r.source)].rows() - model_config_.encoder_steps;
        r.offset = static_cast<int>(state_.train_rng.uniform_int(static_cast<std::uint64_t>(stretch) + 1));
      }
    }
  }

  // This rank's rest windows: the audio from the pool, the target the known pose held still.
  void replace_rest_windows() {
    const int Te = model_config_.encoder_steps, To = model_config_.decoder_steps;
    for (Eigen::Index b = 0; b < known_.rows(); ++b) {
      const RestWindow& r = rest_[static_cast<std::size_t>(local_begin_ + b)];
      if (r.source < 0) continue;
      enc_in_.middleRows(b * Te, Te) = data_.rest_audio[static_cast<std::size_t>(r.source)].middleRows(r.offset, Te);
      target_.middleRows(b * To, To).rowwise() = known_.row(b);
    }
  }

  void evaluate_and_record(long long it) {
    const auto windows = config_.train.fixed_validation
                             ? fixed_validation_
                             : data_.validation_sampler->draw(state_.validation_rng, config_.train.eval_windows);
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
    // The criterion of checkpoint-best (train.best_by): the windows' MSE or the whole takes' score.
    double criterion = val_mse;
    nlohmann::json whole;
    if (config_.train.best_by == "whole_takes" && std::isfinite(val_mse)) whole = whole_take_score(it, &criterion);
    const bool best = !std::isfinite(criterion) ? false : (state_.best_iteration == 0 || criterion < state_.best_mse);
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
        {"best_criterion", criterion},
        {"seconds", elapsed_seconds()},
        {"sequences_per_second",
         period_seconds > 0 ? static_cast<double>(period.steps) * global_batch_ / period_seconds : 0.0},
    };
    // Every rank evaluates the same model on the same windows: all stop here together.
    if (!std::isfinite(val_mse)) diverged(it, "validation loss", val_mse);
    if (distributed()) check_same_parameters(it);
    if (critic_) {
      record["critic_recorded_score"] = period.sum_critic_recorded / steps;
      record["critic_predicted_score"] = period.sum_critic_predicted / steps;
    }
    period = Period{};
    if (!whole.is_null()) record["validation_whole_takes"] = whole;
    if (best) {
      state_.best_mse = criterion;
      state_.best_iteration = it;
    }
    records_.push_back(record);
    if (!root()) return;
    log_stream_ << record.dump() << "\n";
    log_stream_.flush();
    if (!log_stream_) throw RuntimeFailure("writing '" + path("train-log.jsonl") + "' failed (disk full?)");
    if (best) save(model::kBestCheckpoint, it);
    save(model::kLatestCheckpoint, it);
    report_.record(record);
    if (hooks_.on_record) hooks_.on_record(record);
  }

  [[noreturn]] void diverged(long long it, const char* what, double value) {
    report_.end_progress();
    std::string kept = "no checkpoint was written yet";
    if (fs::exists(path(model::kLatestCheckpoint))) {
      kept = "the last good checkpoint is kept: " + path(model::kLatestCheckpoint) + " (iteration " +
             std::to_string(last_saved_iteration_) + ")";
    }
    std::ostringstream text;
    text << "training diverged at iteration " << it << ": " << what << " is " << value
         << " (try a lower optim.learning_rate or optim.clip_global_norm); " << kept;
    if (distributed()) throw parallel::AllRanksError<RuntimeFailure>(text.str());
    throw RuntimeFailure(text.str());
  }

  // ---- checkpoints -----------------------------------------------------------------------------

  void save(const std::string& name, long long iteration) {
    if (!root()) return;
    model::Checkpoint c = training_checkpoint(config_, task_, data_, model_config_, *model_, *optimizer_, state_,
                                              iteration, elapsed_seconds());
    if (critic_) {
      c.header["critic"] = {{"step_count", critic_optimizer_->step_count()}};
      model::append_tensors(c, "critic/param/", critic_->parameters());
      model::append_tensors(c, "critic/optim/", critic_optimizer_->state());
    }
    model::write_checkpoint(path(name), c);
    if (name == model::kLatestCheckpoint) last_saved_iteration_ = iteration;
  }

  double elapsed_seconds() const {
    return state_.previous_seconds + std::chrono::duration<double>(Clock::now() - start_time_).count();
  }

  // ---- state -----------------------------------------------------------------------------------

  config::Config config_;
  Task task_;
  std::string resume_dir_;
  TrainHooks hooks_;
  parallel::SingleProcess single_process_;
  parallel::Communicator& comm_;
  std::ostream null_log_{nullptr};
  std::ostream& log_;
  const util::StopFlag not_interrupted_{false};  // hooks.interrupt nullptr
  const util::StopFlag* interrupt_;

  TrainingReport report_;
  TrainingData data_;

  nn::Seq2SeqConfig model_config_;
  std::unique_ptr<nn::Seq2Seq<float>> model_;
  std::unique_ptr<nn::Optimizer<float>> optimizer_;
  RunState state_;

  // Batch buffers, allocated once.
  Mat enc_in_, known_, target_, d_pred_;                   // B*Te x Din, B x D, B*To x D, B*To x D
  struct RestWindow {
    int source = -1;  // index into data_.rest_audio, -1: the window as recorded
    int offset = 0;   // first audio frame of the stretch
  };
  std::vector<RestWindow> rest_;                           // G (train.rest_windows)
  std::unique_ptr<nn::MotionCritic<float>> critic_;  // train.adversarial_loss > 0
  std::unique_ptr<nn::Optimizer<float>> critic_optimizer_;
  Mat critic_condition_, critic_scores_, critic_d_scores_;  // B*To x Dc, B x 1, B x 1
  Eigen::Matrix<double, 4, Eigen::Dynamic> motion_statistics_;  // 4 x Dm (train.statistics_loss workspace)
  std::vector<corpus::Window> fixed_validation_;           // V (train.fixed_validation)
  Mat chain_seed_;                                         // B x D: next chained window's known pose
  Mat val_enc_in_, val_known_, val_target_, baseline_;     // same with V validation windows

  // The job's batch: global_batch_ windows per step, this rank's from local_begin_ (B rows of the
  // buffers above); the exchange of the gradients (not frozen modules').
  int global_batch_ = 0, local_begin_ = 0;
  std::unique_ptr<parallel::GradientSum> gradient_sum_;
  std::function<void(const std::string&)> start_module_sum_;  // train.allreduce_overlap (else empty)
  const std::function<void(const std::string&)> no_module_sum_;  // the earlier chained windows'
  Mat noise_;                                              // G x D seed noise of the whole batch
  bool stop_requested_ = false;                            // a rank was signalled (summed flag)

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

TrainResult run_training(const config::Config& config, Task task, const std::string& resume_dir, const TrainHooks& hooks) {
  Session session(config, task, resume_dir, hooks);
  return session.run();
}

}  // namespace gesturegru::train
