// Evaluation of trained models on a corpus's held-out takes (the evaluate executable; definitions
// and JSON fields: docs/evaluation.md):
//   * training-style losses (MSE in normalised space, angle loss) on a fixed, seeded window set
//     that depends only on the corpus, the seed and the window shape, so models compare on the
//     same windows;
//   * Martinez et al.'s protocol: Euler-angle error per predicted frame (root position and root
//     rotation excluded), for the model and the zero-velocity and mean-pose baselines, at
//     80/160/320/400 ms and at every frame;
//   * on whole takes predicted as predict does (Predictor): per-joint speed, acceleration and jerk
//     of world joint positions, the Hellinger distance between predicted and true speed
//     histograms, and the correlation of audio energy with motion speed;
//   * whole-take realism (realism.h) of the model, the truth and the zero-velocity and mean-pose
//     baselines: in-range rate against the checkpoint's pose range (overall and worst segment),
//     root-relative speed, speed ratio and Hellinger distance, energy-speed and envelope
//     correlations; and speech dependence: each take predicted from its own audio, another
//     validation take's audio and silence.
// Every time quantity follows the model's frame rate (corpus.fps of its run).
#pragma once

#include <functional>
#include <iosfwd>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "gesturegru/corpus/corpus.h"
#include "gesturegru/corpus/windows.h"
#include "gesturegru/motion/expmap_representation.h"
#include "gesturegru/motion/representation.h"
#include "gesturegru/motion/rotation.h"
#include "gesturegru/nn/float_mode.h"
#include "gesturegru/train/options.h"

namespace gesturegru::train {

struct EvaluationOptions {
  // Run folder (its checkpoint-best.ckpt) or checkpoint file.
  std::string model;
  // Corpus folder; empty: the one the model was trained on (its config's corpus.folder).
  std::string corpus;
  // Takes evaluated; empty: the corpus's validation takes (the model's split settings).
  std::vector<std::string> takes;
  // Windows in the fixed set; more than the paper's 8 so that small differences are not noise.
  int windows = 64;
  // Seeds the window set (nothing else is random).
  int seed = 1;
  // Martinez's horizons; those beyond the model's predicted frames are not reported.
  std::vector<double> horizons_ms = {80, 160, 320, 400};
  // Whole-take metrics (speech models only: they need audio); off makes evaluation quick.
  bool whole_takes = true;
  // Whole-take realism, speed histograms and the energy-speed lag search (config keys
  // "evaluate.*"; realism.h).
  RealismOptions realism;
  // Speech dependence: each take also predicted from another take's audio and from silence.
  bool speech_dependence = true;
  // Window written by dump_window (index into the window set; -1: the window whose true motion
  // moves most over the predicted frames) and channels dumped.
  int dump_window_index = 0;
  int dump_channels = 4;
  // TSV with true and predicted joint angles over one window (empty: none).
  std::string dump_window;
  // Worker threads (0: every core).
  int threads = 0;
  // Float mode of every thread of the evaluation (FTZ + DAZ by default, nn/float_mode.h).
  nn::NumericsOptions numerics;
  // Called after each whole take is predicted, with the true and predicted takes decoded to BVH
  // at the model's rate (evaluate --preview draws them); empty: nothing.
  std::function<void(const corpus::Take& take, const motion::BvhMotion& truth, const motion::BvhMotion& prediction)>
      on_whole_take;
};

// ---- building blocks (exposed for tests) ----------------------------------------------------

// The fixed window set: `count` windows drawn with nn::Rng(seed) by a WindowSampler over takes of
// these lengths. Depends on nothing else.
std::vector<corpus::Window> evaluation_windows(const std::vector<int>& take_lengths,
                                               const std::vector<std::string>& take_names,
                                               const corpus::WindowShape& shape, int count, int seed,
                                               std::ostream& log);

// Euler angles (radians, each joint's BVH channel order, principal solution of matrix_to_euler)
// of the selected non-root joints of an expmap representation.
class EulerAngles {
 public:
  explicit EulerAngles(const motion::ExpmapRepresentation& representation);
  // F x dims() for F representation frames (not normalised).
  Eigen::MatrixXd convert(const motion::FrameMatrix& frames) const;
  int dims() const { return static_cast<int>(names_.size()); }
  // "LeftArm:Zrotation", ...
  const std::vector<std::string>& names() const { return names_; }

 private:
  struct JointColumns {
    int column = 0;            // representation column of expmap_x
    motion::AxisOrder order;   // the joint's rotation channel order
  };
  std::vector<JointColumns> joints_;
  std::vector<std::string> names_;
};

// Martinez: per predicted frame, sqrt(sum over Euler dims of (truth - prediction)^2), averaged
// over windows. `truth` and `prediction` hold one W*To x dims block per window (window-major).
std::vector<double> euler_error_per_frame(const Eigen::MatrixXd& truth, const Eigen::MatrixXd& prediction,
                                          int frames_per_window);

// Frame count of a horizon: round(ms * fps / 1000); the error at that horizon is the one of
// predicted frame (count - 1). 0 when the horizon is shorter than half a frame.
int horizon_frames(double ms, double fps);

// The zero-velocity baseline: each window's known pose repeated (rows: W x D known poses,
// output W*To x D).
motion::FrameMatrix repeat_known_pose(const motion::FrameMatrix& known_poses, int frames_per_window);

// Speed, acceleration and jerk magnitudes of points moving over F frames at `fps`.
struct KinematicSeries {
  // (F-1) x J, (F-2) x J, (F-3) x J; units per second, per second squared, per second cubed.
  Eigen::MatrixXd speed, acceleration, jerk;
};
// positions: F x 3J (x y z of joint 0, joint 1, ...), e.g. motion::world_joint_positions.
// Finite differences: v_t = (p_{t+1} - p_t) fps, a_t = (v_{t+1} - v_t) fps, j_t likewise.
KinematicSeries kinematic_series(const Eigen::MatrixXd& positions, double fps);

// Column means (per joint) of a series; 0 for a series without rows.
Eigen::VectorXd column_means(const Eigen::MatrixXd& series);

// Histogram of `values` over [edges[0], edges.back()) in edges.size() - 1 bins plus one overflow
// bin for values >= edges.back() (values below edges[0] go into the first bin). Counts.
std::vector<double> histogram_with_overflow(const Eigen::VectorXd& values, const std::vector<double>& edges);
// Hellinger distance of two histograms (normalised here): sqrt(1 - sum_i sqrt(p_i q_i)); 0 for
// equal distributions, 1 for disjoint ones. DataError when sizes differ or a histogram is empty.
double hellinger_distance(const std::vector<double>& p, const std::vector<double>& q);

// Pearson correlation of x and y (same size); NaN when either is constant or shorter than 2.
double pearson_correlation(const Eigen::VectorXd& x, const Eigen::VectorXd& y);

// ---- the evaluation -------------------------------------------------------------------------

// Loads the model and the corpus, runs every part and returns the report (fields:
// docs/evaluation.md). Progress lines go to `log`. ConfigError / DataError as the model and corpus
// loaders throw them; DataError when a requested take is unknown or too short for one window.
nlohmann::json evaluate_model(const EvaluationOptions& options, std::ostream& log);

// The report as Markdown (headline tables).
std::string report_markdown(const nlohmann::json& report);
// Several reports side by side (one row per model; the paper grid's summary.md). `names` label
// the rows (empty: the model paths).
std::string summary_markdown(const std::vector<nlohmann::json>& reports, const std::vector<std::string>& names);

}  // namespace gesturegru::train
