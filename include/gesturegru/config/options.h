// Options of the training loop (config keys "train.*") and of prediction ("predict.*"); the
// whole-take realism options ("evaluate.*") are metrics::RealismOptions (metrics/realism.h). The
// defaults reproduce Martinez et al.'s training schedule used by the paper; the learning rate, its
// decay and gradient clipping are the optimiser's ("optim.*", nn/optimizer.h).
#pragma once

#include <string>
#include <vector>

#include "gesturegru/nn/gru.h"
#include "gesturegru/util/options.h"

namespace gesturegru::config {

struct TrainOptions {
  // Run folder (config.json, train-log.jsonl, checkpoints); required by the executables.
  std::string out;
  // Training steps; the paper trains every model for 100k.
  int iterations = 100000;
  // Windows per step (Martinez: 16).
  int batch_size = 16;
  // Steps between evaluations (one train-log.jsonl record each); Martinez: 1000.
  int eval_every = 1000;
  // Validation windows drawn per evaluation (paper: 8).
  int eval_windows = 8;
  // Steps between kept checkpoint-<iteration> files; 0 keeps only best and latest.
  int checkpoint_every = 10000;
  // Seeds weight initialisation, batch sampling and validation sampling (separate streams).
  int seed = 1;
  // Worker threads for Eigen/OpenMP; 0 uses every core.
  int threads = 0;
  // Parameter groups kept fixed: any of "encoder", "middle", "decoder" (paper: frozen decoder).
  std::vector<std::string> freeze;
  // Run folder or checkpoint whose motion decoder initialises this model (speech training).
  std::string init_decoder;
  // No progress line on stderr (the log records and errors are still written).
  bool quiet = false;
  // Seconds between progress lines when stderr is not a terminal.
  double progress_seconds = 30.0;
  // Consecutive windows per training sequence (speech training). The first starts from the true
  // pose before it, as in the paper (1); each later one from the model's own prediction of the
  // frame before it, as predict() chains them, with that seed pose detached (no gradient through
  // it). The loss is the mean over the windows; one optimiser step per sequence.
  int chain_windows = 1;
  // Standard deviation of Gaussian noise added to every training window's known pose (in the
  // normalised space, where each column has unit variance): teaches the decoder to recover from a
  // seed that is off, as its own chained predictions are; 0 = the paper's exact seed.
  double seed_noise = 0;
  // Expected share of training windows whose audio is replaced by a stretch of silence or noise
  // (digital zeros, 1-LSB dither, white and pink noise from -70 to -30 dBFS, computed by the
  // corpus's own log-mel extractor and clamped to the corpus's range as predict clamps them) and
  // whose target is the known pose held still: the model learns to come to rest when nobody
  // speaks. 0: the paper (every window as recorded).
  double rest_windows = 0;
  // Weight of the velocity term added to the MSE: the mean squared difference between the
  // predicted and the recorded frame-to-frame differences inside each window (normalised units).
  // MSE on poses alone rewards the mean of what might happen, which moves less than any of it;
  // matching the differences asks for the recording's speed. 0: the paper's loss.
  double velocity_loss = 0;
  // Weight of the motion-statistics term (nn::motion_statistics_loss): the squared log ratios of
  // each column's mean speed and mean acceleration over the batch, predicted against recorded.
  // Unlike the pose MSE and the velocity term it does not ask the frames to line up with the
  // recording's, only to move as much and as smoothly: the way out of the MSE's regression to the
  // mean (the acceleration half keeps jitter from buying the speed). Under mpirun the means are
  // over each rank's share of the batch. 0: the paper's loss.
  double statistics_loss = 0;
  // Weight of the adversarial term (nn::MotionCritic): a small GRU critic, trained alongside on the
  // same batches, scores each predicted window as recorded (1) or predicted (0) from its frames,
  // their velocities (the jump from the known pose included) and, for train-speech2motion, the
  // speech of the same frames; the model is asked, in the least-squares form, for windows the critic
  // scores as recorded. A pose loss rewards the mean of what might happen; the critic rejects it
  // because no recording moves so little. Not under mpirun. 0: the paper's loss.
  double adversarial_loss = 0;
  int critic_hidden = 64;              // the critic's GRU units
  // What the critic reads of each frame (nn::CriticInput): "pose_velocity" or "velocity" (how the
  // window moves, not where: the model is not pushed towards poses the critic finds recorded).
  std::string critic_input = "pose_velocity";
  double critic_learning_rate = 1e-3;  // the critic's Adam step (beta1 0.5, the usual GAN choice; 1e-4 left it blind)
  // Validation windows drawn once (from their own seeded stream) and reused at every evaluation,
  // so the best checkpoint is chosen by the model, not by which windows an evaluation drew.
  // false: drawn anew each time (the paper's evaluation).
  bool fixed_validation = false;
  // What chooses checkpoint-best at each evaluation: "validation_mse" (the paper: the windows'
  // MSE) or "whole_takes": the validation takes predicted whole and chained as predict does, the
  // lowest speed_hellinger + 10 (1 - in_range_rate) of the pooled realism (metrics/realism.h). On
  // a small corpus the windows' MSE is lowest for a model that barely moves (the mean of what
  // might follow), which is not what a user wants to keep.
  std::string best_by = "validation_mse";
  // Data-parallel runs (mpirun, docs/cluster.md). Windows each rank takes per step; 0 splits the
  // global batch train.batch_size across the ranks, so the run does not depend on their number.
  int rank_batch_size = 0;
  // Gradients are summed across the ranks in buckets of about this many MB, each started as soon
  // as it is packed; larger buckets send fewer messages.
  double allreduce_bucket_mb = 4;
  // Starts a module's buckets as soon as the backward pass has finished that module's gradients
  // (the decoder's sum runs during the encoder's backward), driven by a progress thread; the
  // sums are bit-identical either way (docs/cluster.md has the measurement).
  bool allreduce_overlap = true;
  // Seconds a rank waits for the others at a gradient sum before it ends the job (a peer that
  // hangs instead of dying; a dead one ends the job through mpirun at once); 0 waits forever.
  // Covers rank 0's evaluation and checkpoint writing between two steps.
  double rank_timeout_seconds = 600;

  static constexpr const char* kSection = "train";
  static void register_options(util::OptionRegistry<TrainOptions>& r);
  // ConfigError naming the key for a value outside its registered range or choices, or a
  // parameter group frozen twice.
  void validate() const;
};

// How overlapping windows are joined (predict.join, below).
enum class WindowJoin { kCrossfade, kNewest };
// "crossfade" / "newest".
std::string to_string(WindowJoin join);
// ConfigError listing the names for any other text.
WindowJoin parse_window_join(const std::string& name);
// Every join's name, in enum order.
std::vector<std::string> window_join_names();

// The motion formats predict writes, each list stated once: files (bvh and c3d as the model's
// representation allows, npy with its JSON sidecar) and streams (predict --stream,
// motion_stream_writer.h). predict.format accepts their union.
std::vector<std::string> motion_file_formats();    // bvh, c3d, npy
std::vector<std::string> motion_stream_formats();  // bvh, jsonl, raw-f32
std::vector<std::string> motion_format_names();    // the union: bvh, c3d, npy, jsonl, raw-f32
bool is_motion_file_format(const std::string& format);
bool is_motion_stream_format(const std::string& format);
// "bvh, c3d or npy": a list of formats as messages name it.
std::string format_list(const std::vector<std::string>& formats);

struct PredictOptions {
  // Motion frames advanced between successive windows; 0 = the model's decoder_steps (the paper
  // predicts 20 per 4 s context, windows chained without overlap). Smaller values overlap the
  // windows, joined as predict.join says (docs/predict.md).
  int hop = 0;
  // How overlapping windows (hop < decoder_steps) are joined: "crossfade" (linear cross-fade over
  // the overlap; a frame is final once every window covering it has run, so the lag is the whole
  // window) or "newest" (each window contributes only its newest `hop` frames, the ones no earlier
  // window reached: the lag is the hop; docs/predict.md). The windows themselves are the same.
  WindowJoin join = WindowJoin::kCrossfade;
  // predict.join "newest": frames over which the jump between the last frame written and the new
  // window's own prediction of it is faded out; -1 = the hop (all of the window's new frames),
  // 0 = none (the joins then jump: 2-7x the mean step elsewhere, docs/predict.md).
  int join_blend = -1;
  // Output format: a file format or, for predict --stream, a stream format (the lists above).
  std::string format = "bvh";
  // Output frame rate; 0 = the model's rate (50). 59.94 / 60 suit animation tools.
  double fps = 0;
  // First window's known pose: "mean" (training mean pose) or a motion file (BVH/C3D) whose last
  // frame is used.
  std::string seed_pose = "mean";
  // Files predicted together as rows of one batch (independent of each other, so they share the
  // matrix products); 0 = kDefaultPredictBatch (predict_batch_rows below).
  int batch = 0;
  // Windows whose encoders run together as one batch (they do not depend on the chained poses);
  // 0 = kDefaultEncodeBatch. Larger batches make the matrix products a little more efficient;
  // each window costs ~4 MB of encoder workspace at the paper size (twice with the helper thread of predict()).
  int encode_batch = 0;
  // Arithmetic of the GRUs' recurrent products: float (the default; as trained) or bfloat16
  // (W_hh and each step's state rounded to bfloat16, float accumulation; needs AVX512_BF16; its
  // speed and accuracy: the key's registered help and docs/predict.md).
  nn::GruArithmetic arithmetic = nn::GruArithmetic::kFloat;
  // Audio features clamped to the training corpus's per-band range before the encoder reads
  // them: a louder, quieter or noisier input than any training take (digital silence, a
  // clipping microphone, a DC offset) then looks like the nearest sound the model was trained on.
  bool clamp_features = true;
  // Every predicted frame's model columns (root position and rotation, joint rotations) clamped to
  // the training takes' range, widened by clamp_margin times each column's width on both sides,
  // before the frame is written or seeds the next window: the hard guarantee that a chained
  // prediction cannot drift out of the training range however long it runs. -1: no clamp.
  double clamp_margin = 0.1;
  // Every predicted frame's change from the frame before (its window's seed pose for the first),
  // per model column, clamped to the training takes' range of frame-to-frame changes widened by
  // step_margin times that range's width, before the column clamps: the hard guarantee that the
  // root cannot turn, tilt or travel faster than the recorded speaker did (nor any joint swing
  // faster), so a chained prediction cannot spin or slide. -1: no clamp.
  double step_margin = 0.1;
  // The pose guarantee: a predicted frame whose root-relative joint positions leave the training
  // takes' pose range widened by pose_margin (metrics/realism.h, as evaluate's in-range rate with
  // its 0.25) is pulled towards the training mean pose, by the least blend that brings it back;
  // the column clamps alone bound every angle but not their combination. -1: no guarantee.
  double pose_margin = 0.2;
  // The rest gate: a window whose last rest_seconds of audio are all quiet holds the pose it was
  // seeded with (the speaker stops when the speech stops) instead of running its decoder. A frame is
  // quiet when the mean of its normalised bands lies below the floor (the training range's lowest
  // mean) plus rest_threshold times the distance from that floor to the corpus mean: digital
  // silence and dither are quiet, speech is not. The window also rests when its audio has been
  // steady for the last rest_steady_seconds: the standard deviation of that band mean over them
  // below rest_steadiness (stationary noise such as a room's hum, a fan, white or pink noise:
  // 0.01-0.03 normalised units; speech and music: 0.1-0.5, docs/predict.md), so that no speech,
  // however loud its background, is no speech. Longer than rest_seconds: a pause in speech with a
  // noise floor is steady too, and a speaker keeps moving through a short one. 0 seconds: no gate.
  double rest_seconds = 1.0;
  double rest_threshold = 0.05;
  double rest_steady_seconds = 3.0;
  double rest_steadiness = 0.05;
  // JSON file with the realism numbers of every output (metrics/realism.h; empty: none). Written
  // atomically after the outputs.
  std::string report;

  static constexpr const char* kSection = "predict";
  static void register_options(util::OptionRegistry<PredictOptions>& r);
  // ConfigError naming the key for a value outside its registered range or choices.
  void validate() const;
};

// Files decoded together as the rows of one batch: predict.batch, or 8 when it is 0.
constexpr int kDefaultPredictBatch = 8;
inline int predict_batch_rows(const PredictOptions& options) {
  return options.batch > 0 ? options.batch : kDefaultPredictBatch;
}
// Windows encoded together: predict.encode_batch, or 32 when it is 0.
constexpr int kDefaultEncodeBatch = 32;

}  // namespace gesturegru::config
