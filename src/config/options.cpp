#include "gesturegru/config/options.h"

#include <algorithm>
#include <iterator>
#include <set>

#include "gesturegru/nn/critic.h"
#include "gesturegru/nn/gru.h"
#include "gesturegru/util/error.h"

namespace gesturegru::config {

using util::at_least;
using util::between;
using util::one_of;

void TrainOptions::register_options(util::OptionRegistry<TrainOptions>& r) {
  using T = TrainOptions;
  r.field("out", &T::out, "run folder (config, log, checkpoints)");
  r.field("iterations", &T::iterations, "training steps", at_least(0));
  r.field("batch_size", &T::batch_size, "windows per step", at_least(1));
  r.field("eval_every", &T::eval_every, "steps between evaluations / log records", at_least(1));
  r.field("eval_windows", &T::eval_windows, "validation windows per evaluation", at_least(1));
  r.field("checkpoint_every", &T::checkpoint_every, "steps between kept checkpoint-<iteration> files (0: none)",
          at_least(0));
  r.field("seed", &T::seed, "seed of initialisation, batches and validation windows");
  r.field("threads", &T::threads, "worker threads (0: all cores)", between(0, 1024));
  r.field("freeze", &T::freeze, "parameter groups kept fixed", one_of({"encoder", "middle", "decoder"}));
  r.field("init_decoder", &T::init_decoder, "run folder or checkpoint whose motion decoder initialises this model");
  r.field("quiet", &T::quiet, "no progress line on stderr");
  r.field("progress_seconds", &T::progress_seconds, "seconds between progress lines when stderr is not a terminal",
          at_least(0));
  r.field("chain_windows", &T::chain_windows,
          "consecutive windows per training sequence, each after the first seeded by the model's own "
          "prediction as predict chains them (1: the paper, every window from the true pose)",
          between(1, 1000));
  r.field("seed_noise", &T::seed_noise,
          "std of Gaussian noise on each training window's known pose, normalised units (0: exact seed)",
          between(0, 10));
  r.field("rest_windows", &T::rest_windows,
          "expected share of training windows with silence or noise as audio and the known pose held as "
          "target (0: none)",
          between(0, 1));
  r.field("velocity_loss", &T::velocity_loss,
          "weight of the frame-difference (velocity) term added to the pose MSE (0: the paper's loss)",
          between(0, 1e6));
  r.field("statistics_loss", &T::statistics_loss,
          "weight of the motion-statistics term: squared log ratios of each column's mean speed and mean "
          "acceleration over the batch, predicted against recorded (0: the paper's loss)",
          between(0, 1e6));
  r.field("adversarial_loss", &T::adversarial_loss,
          "weight of the adversarial term: a GRU critic over each predicted window's frames, velocities and "
          "speech asks for windows it scores as recorded (0: the paper's loss; not under mpirun)",
          between(0, 1e6));
  r.field("critic_hidden", &T::critic_hidden, "GRU units of the adversarial critic (train.adversarial_loss)",
          between(1, 4096));
  r.field("critic_input", &T::critic_input,
          "what the adversarial critic reads of each frame: pose_velocity (the pose and its change) or velocity "
          "(the change only: how the window moves, not where)",
          one_of(nn::critic_input_names()));
  r.field("critic_learning_rate", &T::critic_learning_rate,
          "Adam learning rate of the adversarial critic (train.adversarial_loss)", between(1e-8, 1));
  r.field("fixed_validation", &T::fixed_validation,
          "draw the validation windows once and reuse them at every evaluation (false: anew each time)");
  r.field("best_by", &T::best_by,
          "what chooses checkpoint-best: validation_mse (the windows) or whole_takes (the validation takes "
          "predicted whole: speed Hellinger + 10 x share of frames out of range)",
          one_of({"validation_mse", "whole_takes"}));
  r.field("rank_batch_size", &T::rank_batch_size,
          "windows per rank and step under mpirun (0: train.batch_size split across the ranks, same run for "
          "any number of ranks)",
          between(0, 1000000));
  r.field("allreduce_bucket_mb", &T::allreduce_bucket_mb,
          "MB of gradients summed across the ranks per message under mpirun", between(0.001, 4096));
  r.field("allreduce_overlap", &T::allreduce_overlap,
          "under mpirun, sum a module's gradients while the backward pass of the modules before it runs");
  r.field("rank_timeout_seconds", &T::rank_timeout_seconds,
          "seconds a rank waits for the others' gradient sum under mpirun before ending the job (0: forever)",
          between(0, 1e7));
}

void TrainOptions::validate() const {
  util::check_options(*this);
  std::set<std::string> groups;
  for (const auto& group : freeze) {
    if (!groups.insert(group).second) throw ConfigError("config key 'train.freeze': \"" + group + "\" listed twice");
  }
}

namespace {
constexpr const char* kWindowJoinNames[] = {"crossfade", "newest"};  // enum order
}  // namespace

std::string to_string(WindowJoin join) { return kWindowJoinNames[static_cast<int>(join)]; }

WindowJoin parse_window_join(const std::string& name) {
  for (int i = 0; i < static_cast<int>(std::size(kWindowJoinNames)); ++i) {
    if (name == kWindowJoinNames[i]) return static_cast<WindowJoin>(i);
  }
  throw ConfigError("join '" + name + "': expected one of " + format_list(window_join_names()));
}

std::vector<std::string> window_join_names() { return {std::begin(kWindowJoinNames), std::end(kWindowJoinNames)}; }

std::vector<std::string> motion_file_formats() { return {"bvh", "c3d", "npy"}; }
std::vector<std::string> motion_stream_formats() { return {"bvh", "jsonl", "raw-f32"}; }

std::vector<std::string> motion_format_names() {
  std::vector<std::string> names = motion_file_formats();
  for (const std::string& f : motion_stream_formats()) {
    if (!is_motion_file_format(f)) names.push_back(f);
  }
  return names;
}

bool is_motion_file_format(const std::string& format) {
  const std::vector<std::string> formats = motion_file_formats();
  return std::find(formats.begin(), formats.end(), format) != formats.end();
}

bool is_motion_stream_format(const std::string& format) {
  const std::vector<std::string> formats = motion_stream_formats();
  return std::find(formats.begin(), formats.end(), format) != formats.end();
}

std::string format_list(const std::vector<std::string>& formats) {
  std::string text;
  for (std::size_t i = 0; i < formats.size(); ++i) {
    text += (i == 0 ? "" : i + 1 == formats.size() ? " or " : ", ") + formats[i];
  }
  return text;
}

void PredictOptions::register_options(util::OptionRegistry<PredictOptions>& r) {
  using P = PredictOptions;
  r.field("hop", &P::hop, "motion frames between successive prediction windows (0: the model's decoder_steps)",
          at_least(0));
  auto comma_list = [](const std::vector<std::string>& names) {
    std::string text;
    for (const std::string& n : names) text += (text.empty() ? "" : ", ") + n;
    return text;
  };
  r.field("format", &P::format,
          "output motion format: " + comma_list(motion_file_formats()) + " files; " +
              comma_list(motion_stream_formats()) + " streams (--stream)",
          one_of(motion_format_names()));
  r.field("fps", &P::fps, "output frame rate (0: the model's rate)", between(0, 1000));
  r.field("seed_pose", &P::seed_pose, "first window's known pose: mean, or a BVH/C3D file whose last frame is used");
  r.field("batch", &P::batch, "files predicted together as batch rows (0: " + std::to_string(kDefaultPredictBatch) + ")",
          between(0, 1024));
  r.field("encode_batch", &P::encode_batch,
          "windows whose encoders run together as one batch (0: " + std::to_string(kDefaultEncodeBatch) + ")",
          between(0, 4096));
  r.named_field(
      "arithmetic", &P::arithmetic,
      "recurrent products in float, or bfloat16 (about 2x faster per file; needs AVX512_BF16; poses within ~1e-3 rad)",
      nn::gru_arithmetic_names(), [](nn::GruArithmetic a) { return nn::to_string(a); },
      [](const std::string& s) { return nn::parse_gru_arithmetic(s); });
  r.field("report", &P::report, "JSON file of the realism numbers of every output (empty: none)");
  r.field("clamp_features", &P::clamp_features,
          "clamp the audio features to the training corpus's per-band range (inputs unlike the corpus "
          "look like its nearest sound)");
  r.field("clamp_margin", &P::clamp_margin,
          "clamp every predicted motion column to the training range widened by this fraction of its width "
          "(the chained take cannot drift out of it); -1: no clamp",
          between(-1, 10));
  r.field("step_margin", &P::step_margin,
          "clamp each predicted frame's change from the frame before to the training takes' range of changes "
          "widened by this fraction (-1: no clamp)",
          between(-1, 10));
  r.field("pose_margin", &P::pose_margin,
          "pull a predicted frame whose joints leave the training pose range widened by this fraction back "
          "towards the mean pose (-1: no guarantee)",
          between(-1, 10));
  r.field("rest_seconds", &P::rest_seconds,
          "a window whose last this many seconds of audio are quiet holds its seed pose (0: no rest gate)",
          between(0, 60));
  r.field("rest_threshold", &P::rest_threshold,
          "quiet: a frame's mean normalised band below the floor plus this share of the way to the corpus mean",
          between(0, 1));
  r.field("rest_steady_seconds", &P::rest_steady_seconds,
          "a window whose last this many seconds of audio are steady rests too (0: quiet audio only)",
          between(0, 60));
  r.field("rest_steadiness", &P::rest_steadiness,
          "steady: the mean normalised band's standard deviation over rest_steady_seconds below this "
          "(stationary noise 0.01-0.03, speech 0.1-0.5; 0: quiet audio only)",
          between(0, 10));
  r.named_field("join", &P::join,
                "overlapping windows: crossfade (lag = the window) or newest (each window's newest hop frames; "
                "lag = the hop)",
                window_join_names(), [](WindowJoin j) { return to_string(j); },
                [](const std::string& s) { return parse_window_join(s); });
  r.field("join_blend", &P::join_blend,
          "join newest: frames over which the jump to each new window is faded out (-1: the hop; 0: none; "
          "at most the hop counts)",
          between(-1, 1000));
}

void PredictOptions::validate() const { util::check_options(*this); }

}  // namespace gesturegru::config
