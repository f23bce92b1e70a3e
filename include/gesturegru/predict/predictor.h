// Speech to gesture motion with a trained speech-to-motion model: sound files in, one motion file
// per input out (BVH on the training skeleton, C3D, or NumPy .npy), as long as the audio.
//
// Windows of Te audio frames predict their last To motion frames, one every hop frames; window 0
// reads silence before the audio and starts from predict.seed_pose, window k+1 from window k's
// pose for frame (k+1) h - 1; overlapping outputs are joined by predict.join. The encoders of all
// windows run as batches of predict.encode_batch windows; the decoders run window after window, up
// to predict.batch files as the rows of one batch. docs/predict.md ("Windows", "Joining
// overlapping windows", "Batches and threads") has the rules and why.
#pragma once

#include <iosfwd>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "gesturegru/audio/audio_file.h"
#include "gesturegru/audio/logmel.h"
#include "gesturegru/metrics/realism.h"
#include "gesturegru/motion/representation.h"
#include "gesturegru/nn/float_mode.h"
#include "gesturegru/config/config.h"
#include "gesturegru/model/trained_model.h"

namespace gesturegru::predict {

// What happened to one input.
struct PredictedFile {
  std::string input;       // the sound file
  std::string output;      // the file written; empty when it failed
  bool ok = false;
  std::string error;       // why it failed (names the file)
  int model_frames = 0;    // frames at the model rate (= log-mel frames of the audio)
  int output_frames = 0;   // frames written (after resampling to predict.fps)
  int windows = 0;         // model windows run
  // With predict.report: realism_json of the motion at the model rate against the file's own
  // speech energy (no truth: in-range rate, worst segment, mean speed, energy-speed correlation);
  // null otherwise or when it could not be computed (realism_error says why).
  nlohmann::json realism;
  std::string realism_error;
  // With predict.report: how far the input's features lie from the training corpus's
  // (input_features_json); null when the model stores no feature range.
  nlohmann::json input_features;
};

// How unlike the training corpus an input is: {"frames_outside_range": share of frames with a band
// outside the training range, "bands_outside_range": share of (frame, band) values outside it,
// "level_difference_db": mean over frames and bands of the feature minus the training mean, in
// dB of the signal (20 / audio.power log10(e) per log unit)}. null without a stored range.
nlohmann::json input_features_json(const audio::FeatureMatrix& features, const corpus::Normalizer& audio_norm,
                                   double power);

struct PredictReport {
  std::vector<PredictedFile> files;  // in the order the inputs were given (folders: sorted names)
  int succeeded() const;
  int failed() const;
};

// One job's share of the inputs (predict --shard i/n, else an MPI launcher's rank and size), so
// that n jobs together write what one process writes, byte for byte. One process predicts its
// files in groups of `batch_rows` rows (predict_batch_rows), longest first, and a file's numbers
// depend a little on the rows beside it; so the shares are whole groups of that order (n at most
// the group count for every share to get work). Inputs one process skips (missing, unreadable
// header, an output name an earlier input claims) are warned about on `log` by share 0 and belong
// to no share. ConfigError for a `spec` that is not "i/n" with 0 <= i < n.
struct InputShare {
  std::vector<std::string> inputs;  // this share's files; not sharded: the inputs as given
  std::string label;                // "shard i/n"; "" when not sharded
  int skipped = 0;                  // inputs skipped (counted by share 0 only)
};
InputShare shard_inputs(const std::vector<std::string>& inputs, const std::string& spec, int batch_rows,
                        std::ostream& log);

class Predictor {
 public:
  // DataError when the model is not a speech-to-motion model or the seed pose file cannot be read
  // (its audio and motion rates are equal: a model's config is a resolved one, config.h);
  // ConfigError when predict.format is not one the representation writes or predict.hop exceeds
  // the model's decoder_steps.
  // `realism` (config keys "evaluate.*") shapes the realism numbers of predict.report; `numerics`
  // sets the float mode of every thread of predict() (nn/float_mode.h). `threads` (train.threads)
  // bounds predict()'s threads: its products, the helper encoder, the feature extraction of run();
  // 0 = nn::num_threads(), the process default.
  Predictor(model::TrainedModel model, const config::PredictOptions& options, const metrics::RealismOptions& realism = {},
            const nn::NumericsOptions& numerics = {}, int threads = 0);

  // Log-mel features of a clip with the model's audio options (T x bands, not normalised).
  audio::FeatureMatrix features(const audio::AudioClip& clip) const;

  // Motion at the model rate for each clip's features (T_i x representation dims, not
  // normalised), the clips run together as batch rows. DataError naming `names[i]` for a clip
  // whose band count differs from the model's or that has no frames.
  std::vector<motion::FrameMatrix> predict(const std::vector<const audio::FeatureMatrix*>& features,
                                           const std::vector<std::string>& names);
  motion::FrameMatrix predict(const audio::FeatureMatrix& features, const std::string& name = "features");

  // Writes model-rate frames in predict.format at predict.fps (atomically; npy with a JSON sidecar
  // beside it). Returns the frame count written.
  int write(const motion::FrameMatrix& frames, const std::string& path, const std::string& source = "") const;

  // Reads, predicts and writes every input into out_dir/<stem>.<format>. A file that fails
  // (unreadable, too short, name clash, write error) is reported on `log` as
  // "warning: skipping '<file>': <why>" and skipped; the others are still written. Progress lines
  // unless `quiet`. ConfigError when out_dir cannot be created. With predict.report the realism
  // numbers of every output are logged and written (atomically) to that JSON file
  // (predict_report_json).
  PredictReport run(const std::vector<std::string>& inputs, const std::string& out_dir, std::ostream& log,
                    bool quiet = false);

  const model::TrainedModel& model() const { return model_; }
  double model_fps() const { return model_.config.corpus.fps; }
  double output_fps() const { return options_.fps > 0 ? options_.fps : model_fps(); }
  int hop() const { return hop_; }
  // Windows run for T model frames: max(1, ceil((T - To) / hop) + 1).
  int window_count(int frames) const;
  // Output frame count for T model frames (after resampling to output_fps()).
  int output_frame_count(int frames) const;
  // The float mode of each thread that ran the model's arithmetic in the last predict(), read in
  // that thread while it ran: the calling thread, then the OpenMP workers of its products or the
  // helper encoder thread.
  const std::vector<nn::FloatMode>& arithmetic_thread_modes() const { return thread_modes_; }

  // What a streaming predictor (stream_predictor.h) shares with predict(), so that both chain the
  // same windows: the first window's known pose (1 x Dm, normalised), the normalised silence
  // frame (1 x Din) that pads the audio, the float mode options, and the weight of offset j of a
  // window in the overlap-add (the ramps over the overlaps with the previous and the next window).
  const nn::Matrix<float>& seed_pose() const { return seed_pose_; }
  const nn::Matrix<float>& silence_frame() const { return silence_; }
  const nn::NumericsOptions& numerics() const { return numerics_; }
  // predict.clamp_features / predict.clamp_margin on normalised rows (in place; no-ops when off or
  // when the model's statistics carry no training range).
  void bound_features(nn::Matrix<float>& rows) const;
  void bound_motion(nn::Matrix<float>& frames) const;
  // predict.step_margin on B decoded windows (B*To x Dm, normalised, in place; window b's frame
  // before its first is row b of `known`): each frame's change from the one before clamped, in
  // order, so that the clamped frames chain. No-op when off or without a stored step range.
  void bound_steps(nn::Matrix<float>& windows, const nn::Matrix<float>& known) const;
  // predict.rest_*: whether the window whose normalised audio rows end just before row `end` of
  // `rows` rests (its last rest_seconds all quiet, or its last rest_steady_seconds steady; false
  // when the gate is off or the model's statistics hold no range). `rows` holds at least
  // min(end, rest_lookback()) rows before `end`.
  bool window_rests(const nn::Matrix<float>& rows, Eigen::Index end) const;
  // The audio rows before a window's end that window_rests reads.
  int rest_lookback() const { return std::max(rest_frames_, steady_frames_); }
  // The numbers behind those safeguards, for a host that repeats them (onnx/export.h): the
  // feature and motion clamp bounds (1 x Din, 1 x Dm normalised; empty when off), the step clamp
  // bounds on a frame's change from the one before (1 x Dm normalised; empty when off), the rest
  // gate's quiet frames (0: off) and level, its steady frames (0: none) and spread, and whether
  // the pose guarantee is in force.
  const Eigen::RowVectorXf& feature_low() const { return feature_low_; }
  const Eigen::RowVectorXf& feature_high() const { return feature_high_; }
  const Eigen::RowVectorXf& motion_low() const { return motion_low_; }
  const Eigen::RowVectorXf& motion_high() const { return motion_high_; }
  const Eigen::RowVectorXf& step_low() const { return step_low_; }
  const Eigen::RowVectorXf& step_high() const { return step_high_; }
  int rest_frames() const { return rest_frames_; }
  float quiet_energy() const { return quiet_energy_; }
  int steady_frames() const { return steady_frames_; }
  float steady_spread() const { return steady_spread_; }
  bool pose_guard() const { return pose_guard_; }
  // predict.pose_margin on normalised frames (in place): each frame out of the pose range is scaled
  // towards 0 (the training mean pose) by the largest factor in [0, 1] (to 1/256) that is in range.
  // No-op when off, without a stored pose range, or when the mean pose itself is out of it.
  void keep_in_pose_range(nn::Matrix<float>& frames) const;
  // All of them on B decoded windows (B*To x Dm, normalised, in place; window b's seed pose is row b
  // of `known`): the step clamps, the column clamps, the pose guarantee, then the rest gate where rests(b) says
  // window b's audio is quiet (window_rests). What predict() and StreamPredictor run per window.
  template <class Rests>
  void safeguard_windows(nn::Matrix<float>& windows, const nn::Matrix<float>& known, Rests rests) const;
  // The threads predict() uses (the constructor's `threads`, or the process default).
  int threads() const { return threads_ > 0 ? threads_ : nn::num_threads(); }
  float window_weight(int j, bool has_previous, bool has_next) const;
  // predict.join "newest": whether it is set, the first offset window k contributes (0 for the
  // first window, To - h after), and that window's frames: offsets [newest_offset(k),
  // newest_offset(k) + count) of `window` (To x Dm, normalised) into rows [0, count) of `out`
  // (at least count x Dm), with d = previous - (the window's own pose of the frame before them:
  // its row newest_offset(k) - 1, or `known`, its decoder's known pose, at offset 0) added with
  // weights (B - r) / (B + 1) to rows r < B = min(predict.join_blend, h) (h for -1). `previous` (1 x Dm) is
  // the frame written before them. predict() and StreamPredictor share this arithmetic.
  bool newest_join() const { return newest_join_; }
  int newest_offset(int k) const { return k == 0 ? 0 : model_.model_config.decoder_steps - hop_; }
  void join_newest(const nn::Matrix<float>& window, const nn::Matrix<float>& known, int k,
                   const nn::Matrix<float>& previous, int count, nn::Matrix<float>& out) const;
  // The network, whose encode() / decode() keep workspaces (not thread-safe).
  nn::Seq2Seq<float>& network() { return *model_.model; }

 private:
  // predict()'s steps (predictor.cpp): the clips of the call as batch rows (padded audio, sums,
  // the window schedule), their encoders (a helper thread among them, see there), window k's
  // decoder over the clips still running, its overlap-add into clip order[b]'s sums, and the
  // blended, denormalised takes.
  // The constructor's last step: the clamp bounds, the pose guarantee and the rest gate from the
  // model's stored ranges and the options (the silence frame bounded too).
  void set_safeguards();
  struct Batch;
  class Encoders;
  Batch prepare_batch(const std::vector<const audio::FeatureMatrix*>& features,
                      const std::vector<std::string>& names) const;
  void decode_window(int k, Batch& batch);
  void add_window(int k, int b, Batch& batch);
  std::vector<motion::FrameMatrix> blend(const Batch& batch) const;
  // run()'s steps (predict_files.cpp): the inputs expanded into report.files (the ones that cannot
  // be predicted with their error, warned on `log`), out_dir created, and the rest as
  // (header length in ms, index in report.files), longest first; then one group of batch rows
  // (indices into report.files): read, predicted, written, reported.
  std::vector<std::pair<long long, std::size_t>> plan_outputs(const std::vector<std::string>& inputs,
                                                              const std::string& out_dir, PredictReport& report,
                                                              std::ostream& log) const;
  void predict_group(PredictReport& report, const std::vector<std::size_t>& members, std::ostream& log, bool quiet);
  // predict.report: the realism numbers of one output into `entry` (a failure is a warning).
  void file_realism(PredictedFile& entry, const motion::FrameMatrix& frames, const audio::FeatureMatrix& features,
                    std::ostream& log, bool quiet) const;

  model::TrainedModel model_;
  config::PredictOptions options_;
  nn::NumericsOptions numerics_;
  int threads_ = 0;  // 0: nn::num_threads()
  std::vector<nn::FloatMode> thread_modes_;
  metrics::RealismOptions realism_;
  int hop_ = 0;
  bool newest_join_ = false;
  nn::GruArithmetic arithmetic_ = nn::GruArithmetic::kFloat;  // predict.arithmetic
  int join_blend_ = 0;               // B = min(predict.join_blend, hop); the hop for -1
  int batch_ = 8;
  nn::Matrix<float> seed_pose_;         // 1 x Dm, normalised
  nn::Matrix<float> silence_;           // 1 x Din, normalised log-floor frame
  // Clamp bounds in normalised units (empty: no clamp): the audio bands' and the motion columns'.
  Eigen::RowVectorXf feature_low_, feature_high_;    // 1 x Din
  Eigen::RowVectorXf motion_low_, motion_high_;      // 1 x Dm
  Eigen::RowVectorXf step_low_, step_high_;          // 1 x Dm   a frame's change from the one before
  int rest_frames_ = 0;                 // the rest gate's frames (0: off)
  bool pose_guard_ = false;             // predict.pose_margin in force
  float quiet_energy_ = 0;              // a frame's mean normalised band below this is quiet
  int steady_frames_ = 0;               // predict.rest_steady_seconds in frames (0: no steady rest)
  float steady_spread_ = 0;             // predict.rest_steadiness
  nn::Matrix<float> bounded_;           // B*To x Dm   a decoder batch's windows, clamped
  int encode_batch_ = 32;
  // A second copy of the encoder (and middle GRU) for the helper thread of predict().
  std::unique_ptr<nn::Seq2Seq<float>> helper_model_;
  // Workspaces, reallocated only when the number of rows in flight changes.
  nn::Matrix<float> encoder_input_;     // E*Te x Din   E = windows encoded together
  nn::Matrix<float> helper_input_;      // E*Te x Din   the helper thread's
  nn::Matrix<float> initial_states_;    // W x H        decoder initial state of every window
  nn::Matrix<float> decoder_state_;     // B x H        B = clips still running
  nn::Matrix<float> known_pose_;        // B x Dm
  nn::Matrix<float> window_;            // To x Dm      join "newest": one window's prediction
  nn::Matrix<float> joined_;            // To x Dm      its frames as joined
  nn::Matrix<float> previous_;          // 1 x Dm       the frame before them
};

// The predict.report file: {"format": "gesturegru-predict-report", "version": 1, "model",
// "iteration", "pose_range" ({"joints", "frames"} or null), "note" (why in-range rates are
// missing, or null), "options", "files": [{"input", "output", "ok", "error", "realism",
// "realism_error"}]} (docs/predict.md).
nlohmann::json predict_report_json(const PredictReport& report, const model::TrainedModel& model,
                                   const metrics::RealismOptions& realism);

// The predict executable's work: loads the model, predicts every input with train.threads threads.
// Errors loading the model or creating out_dir propagate (DataError / ConfigError).
PredictReport predict_files(const config::Config& config, const std::string& model, const std::string& out_dir,
                            const std::vector<std::string>& inputs, std::ostream& log);

template <class Rests>
void Predictor::safeguard_windows(nn::Matrix<float>& windows, const nn::Matrix<float>& known, Rests rests) const {
  bound_steps(windows, known);
  bound_motion(windows);
  keep_in_pose_range(windows);
  const Eigen::Index To = windows.rows() / known.rows();
  for (Eigen::Index b = 0; b < known.rows(); ++b) {
    if (rests(static_cast<int>(b))) windows.middleRows(b * To, To).rowwise() = known.row(b);
  }
}

}  // namespace gesturegru::predict
