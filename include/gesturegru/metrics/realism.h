// Whole-take realism of motion: does a long prediction stay a human pose, move like the recording
// and follow the speech? Used by evaluate (with the truth) and predict --report (without it).
// Definitions and JSON fields: docs/evaluation.md ("Whole-take realism"): root-relative joint
// positions, the PoseRange fitted on the training takes, in-range rates, speeds and their envelope,
// the energy-speed correlation.
#pragma once

#include <cmath>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "gesturegru/audio/logmel.h"
#include "gesturegru/motion/representation.h"
#include "gesturegru/util/options.h"

namespace gesturegru::metrics {

// Whole-take realism options (config keys "evaluate.*", docs/evaluation.md): evaluate and predict --report.
struct RealismOptions {
  // A frame is in range when every joint lies within its training range widened by this share.
  double range_margin = 0.25;
  // In-range rate per segment of this length (slow drift shows in the last segments).
  double segment_seconds = 10.0;
  // Speed envelope: joint-mean speed per frame, moving average over this many seconds.
  double envelope_seconds = 0.5;
  // Energy-speed correlation is searched over motion lags in [0, this] seconds (gesture follows
  // speech by a fraction of a second).
  double max_lag_seconds = 0.5;
  // max_lag_seconds in frames of motion at `fps` (rounded): the one conversion every lag search uses.
  int max_lag_frames(double fps) const { return static_cast<int>(std::lround(max_lag_seconds * fps)); }
  // Speed histograms: this many equal bins over [0, this quantile of the true speeds) plus one
  // overflow bin, so that a few fast outliers do not stretch the bins.
  int histogram_bins = 20;
  double histogram_quantile = 0.99;

  static constexpr const char* kSection = "evaluate";
  static void register_options(util::OptionRegistry<RealismOptions>& r);
  // The registered ranges (ConfigError naming the key); no check spans keys.
  void validate() const;
};

// Per joint (J = skeleton joints, skeleton order): mean root-relative position and the largest
// distance from it over the fitted frames. Stored in checkpoint headers as "pose_range".
struct PoseRange {
  std::vector<std::string> joints;  // J joint names
  Eigen::MatrixXd mean;             // J x 3, BVH length units
  Eigen::VectorXd range;            // J
  long long frames = 0;             // frames fitted

  int num_joints() const { return static_cast<int>(joints.size()); }
  // {"joints": [...], "mean": [[x, y, z], ...], "range": [...], "frames": N}
  nlohmann::json to_json() const;
  // DataError naming `source` for a malformed or inconsistent description.
  static PoseRange from_json(const nlohmann::json& description, const std::string& source);
};

// F x 3J root-relative joint positions of F representation frames (not normalised) at `fps`.
// DataError when the representation has no skeleton.
Eigen::MatrixXd root_relative_positions(const motion::FrameMatrix& frames,
                                        const motion::MotionRepresentation& representation, double fps);

// Fitted over every frame of `takes` (representation frames, not normalised); std::nullopt for a
// representation without a skeleton. DataError when no take has frames.
std::optional<PoseRange> fit_pose_range(const std::vector<const motion::FrameMatrix*>& takes,
                                        const motion::MotionRepresentation& representation, double fps);

// Per joint j (J): the largest distance from its mean that is in range, (1 + margin) range_j plus
// a rounding tolerance of 1e-9 of the skeleton's size (a joint of range 0, the root, stays in range).
Eigen::VectorXd pose_limits(const PoseRange& range, double margin);
// Per frame: 1 when every joint is within pose_limits of its mean. DataError when the joint
// counts differ.
std::vector<unsigned char> in_range_frames(const Eigen::MatrixXd& positions, const PoseRange& range, double margin);

// What realism needs of one take's motion, computed once (forward kinematics is the cost).
struct MotionTrace {
  double fps = 50;
  Eigen::MatrixXd positions;            // F x 3J root-relative
  std::vector<unsigned char> in_range;  // F; empty without a pose range
  Eigen::MatrixXd speed;                // (F-1) x J, length units / s
  Eigen::VectorXd mean_speed;           // F-1: joint mean of speed per frame transition
  Eigen::VectorXd envelope;             // F-1: mean_speed smoothed over envelope_seconds
  int frames() const { return static_cast<int>(positions.rows()); }
};

// From F x 3J root-relative joint positions at `fps` (any system's motion); `range` may be null.
MotionTrace trace_positions(Eigen::MatrixXd positions, double fps, const PoseRange* range,
                            const RealismOptions& options);
// From representation frames (not normalised); `range` may be null (no in-range numbers).
MotionTrace trace_motion(const motion::FrameMatrix& frames, const motion::MotionRepresentation& representation,
                         double fps, const PoseRange* range, const RealismOptions& options);

// Centred moving average over `window` values (truncated at the ends); window <= 1 copies.
Eigen::VectorXd moving_average(const Eigen::VectorXd& values, int window);

// Frames per segment: max(1, round(segment_seconds * fps)).
int segment_frames(double segment_seconds, double fps);
// In-range rate of each consecutive segment of `frames_per_segment` frames; a remainder shorter
// than half a segment joins the previous segment. Empty for an empty input.
std::vector<double> segment_rates(const std::vector<unsigned char>& in_range, int frames_per_segment);

// Correlation of energy[t] with speed[t + lag] for lag = 0 .. max_lag frames (gesture follows
// speech): the value at lag 0, the highest value and its lag. NaN when undefined (a constant
// series).
struct LagCorrelation {
  double at_zero = std::numeric_limits<double>::quiet_NaN();
  double best = std::numeric_limits<double>::quiet_NaN();
  int best_lag = 0;
};
LagCorrelation lag_correlation(const Eigen::VectorXd& energy, const Eigen::VectorXd& speed, int max_lag);

// Histogram bin edges: `bins` equal bins over [0, q) with q the `quantile` of `reference` (1 when
// q is not positive); bins + 1 values. With histogram_with_overflow (statistics.h) every model
// evaluated on the same takes is binned alike.
std::vector<double> histogram_edges(std::vector<double> reference, int bins, double quantile);

// The speed histograms of a motion and of its truth, binned alike by the truth's speeds
// (histogram_edges with the options' bins and quantile), and their Hellinger distance: the
// realism's speed_hellinger and the whole-take report's. NaN when either has no speeds.
struct SpeedHistograms {
  std::vector<double> edges;          // bins + 1
  std::vector<double> truth, motion;  // counts of bins + 1 (the last: overflow)
  double hellinger = std::numeric_limits<double>::quiet_NaN();
};
SpeedHistograms speed_histograms(const std::vector<double>& truth_speeds, const std::vector<double>& speeds,
                                 const RealismOptions& options);

// Speech energy per frame: the mean of the log-mel bands (T values).
Eigen::VectorXd speech_energy(const audio::FeatureMatrix& features);

// The numbers of one take, or of several pooled. NaN (null in JSON) where not computable: no pose
// range, no truth, no energy, or a motionless series.
struct RealismNumbers {
  long long frames = 0;
  double in_range_rate = std::numeric_limits<double>::quiet_NaN();
  std::vector<double> segment_rates;   // one take: per segment; pooled: empty
  double worst_segment_rate = std::numeric_limits<double>::quiet_NaN();
  int worst_segment_take = -1;         // pooled: which take (index into the pooled list)
  int worst_segment = -1;              // segment index within that take (the last of equal ones)
  double worst_segment_start_seconds = std::numeric_limits<double>::quiet_NaN();
  double mean_speed = 0;               // over frames and joints, length units / s
  double speed_ratio = std::numeric_limits<double>::quiet_NaN();
  double speed_hellinger = std::numeric_limits<double>::quiet_NaN();
  // Against the energy given: Pearson r at lag 0, the best r over lags 0 .. max_lag_seconds and
  // its lag (pooled: frame-weighted means of the takes' values).
  double energy_speed_correlation = std::numeric_limits<double>::quiet_NaN();
  double best_lag_correlation = std::numeric_limits<double>::quiet_NaN();
  double best_lag_seconds = std::numeric_limits<double>::quiet_NaN();
  double envelope_correlation = std::numeric_limits<double>::quiet_NaN();
  double fps = 50;
};

// One take. `energy` (T values; the first F-1 are used) and `truth` (same frame count) are optional.
RealismNumbers measure_realism(const MotionTrace& motion, const RealismOptions& options,
                               const Eigen::VectorXd* energy = nullptr, const MotionTrace* truth = nullptr);
// Several takes pooled: in-range rate over all frames, the worst segment of any take, speeds and
// histograms over all frames, correlations as the frame-weighted mean of the per-take values.
// `energies` and `truths` are empty or hold one (possibly null) entry per take.
RealismNumbers pool_realism(const std::vector<const MotionTrace*>& motions, const RealismOptions& options,
                            const std::vector<const Eigen::VectorXd*>& energies = {},
                            const std::vector<const MotionTrace*>& truths = {});

// {"frames", "in_range_rate", "worst_segment": {"index", "take", "start_seconds", "seconds",
//  "in_range_rate"}, "segments" (one take), "mean_speed", "speed_ratio", "speed_hellinger",
//  "energy_speed_correlation", "best_lag_correlation", "best_lag_seconds", "envelope_correlation"};
// non-finite numbers as null. `take_names` (pooled) names worst_segment.take.
nlohmann::json realism_json(const RealismNumbers& numbers, const RealismOptions& options,
                            const std::vector<std::string>& take_names = {});

}  // namespace gesturegru::metrics
