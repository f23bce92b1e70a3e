// Metrics of training-style windows (a context of Te frames, To predicted frames), used alike by
// the trainer's validation records and by evaluate (definitions: docs/evaluation.md):
//   * the windows' frames as a batch (batch-major, as nn::Seq2Seq expects);
//   * MSE in normalised space and the angle loss in the representation's own units, for the
//     model and the zero-velocity and mean-pose baselines;
//   * Martinez et al.'s Euler-angle error per predicted frame.
// Matrices: W windows, Te encoder frames, To predicted frames, Din encoder input dims, Dm model
// motion dims (normalised, corpus::Normalizer::model_dim).
#pragma once

#include <iosfwd>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "gesturegru/corpus/normalizer.h"
#include "gesturegru/corpus/windows.h"
#include "gesturegru/motion/expmap_representation.h"
#include "gesturegru/motion/representation.h"
#include "gesturegru/motion/rotation.h"
#include "gesturegru/nn/tensor.h"

namespace gesturegru::metrics {

using Mat = nn::Matrix<float>;

// ---- windows as a batch ------------------------------------------------------------------------

// A take as the model sees it: normalised model-dim rows.
struct NormalisedTake {
  std::string name;
  Mat motion;  // T x Dm
  Mat audio;   // T x Da (speech), empty for motion pretraining
};

// Copies the windows' frames into the batch buffers, sized by the caller: enc_in W*Te x Din
// (the take's audio for speech windows, else its motion), known W x Dm (the pose before the
// predicted frames), target W*To x Dm. Te and To are the shape's context and predicted frames.
void fill_batch(const std::vector<corpus::Window>& windows, const std::vector<NormalisedTake>& takes,
                const corpus::WindowShape& shape, bool speech, Mat& enc_in, Mat& known, Mat& target);

// The fixed evaluation window set: `count` windows drawn with nn::Rng(seed) by a WindowSampler
// over takes of these lengths. Depends on nothing else.
std::vector<corpus::Window> evaluation_windows(const std::vector<int>& take_lengths,
                                               const std::vector<std::string>& take_names,
                                               const corpus::WindowShape& shape, int count, int seed,
                                               std::ostream& log);

// The zero-velocity baseline: each window's known pose repeated To times (known W x D, out W*To x D).
motion::FrameMatrix repeat_known_pose(const motion::FrameMatrix& known_poses, int frames_per_window);
// The same into a buffer of W*To x D (allocated once by the caller).
void repeat_known_pose(const motion::FrameMatrix& known_poses, int frames_per_window, motion::FrameMatrix& out);

// ---- losses ----------------------------------------------------------------------------------

// The paper's "angle loss" as the product reports it: mean over rows (windows x frames) of the
// Euclidean norm of the error over the angle columns, in the representation's own units (radians
// for exponential maps): the normalised error times the column's standard deviation. With every
// column and unit scales it is the PyTorch fixture's angle_loss (tests/metrics). Computed in double.
class AngleLoss {
 public:
  AngleLoss() = default;
  // Over the model columns (indices into the normalised vector) of every rotation column of an
  // exponential-map representation, i.e. all but the root translation (whose unit is the file's
  // length unit); for marker positions every column counts.
  AngleLoss(const motion::MotionRepresentation& representation, const corpus::Normalizer& norm);
  // `scale[i]` multiplies the error of column `columns[i]`.
  AngleLoss(std::vector<int> columns, std::vector<double> scale);
  template <class T>
  double operator()(const nn::Matrix<T>& prediction, const nn::Matrix<T>& target) const;

 private:
  std::vector<int> columns_;
  std::vector<double> scale_;
};

struct WindowLoss {
  double mse = 0;    // nn::mse_loss, normalised space
  double angle = 0;  // AngleLoss
};
struct WindowLosses {
  WindowLoss model, zero_velocity, mean_pose;
};
// The model's losses and the two baselines' on the same windows: zero velocity repeats each
// window's known pose, the mean pose is the training mean (0 normalised). prediction and target
// W*To x Dm, known W x Dm; `baseline` is a W*To x Dm workspace (allocated once by the caller).
WindowLosses window_losses(const Mat& prediction, const Mat& known, const Mat& target, int frames_per_window,
                           const AngleLoss& angle_loss, Mat& baseline);

// ---- Martinez et al.'s Euler-angle error ------------------------------------------------------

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

// Per predicted frame, sqrt(sum over Euler dims of (truth - prediction)^2), averaged over
// windows. `truth` and `prediction` hold one W*To x dims block per window (window-major).
std::vector<double> euler_error_per_frame(const Eigen::MatrixXd& truth, const Eigen::MatrixXd& prediction,
                                          int frames_per_window);

// Frame count of a horizon: round(ms * fps / 1000); the error at that horizon is the one of
// predicted frame (count - 1). 0 when the horizon is shorter than half a frame.
int horizon_frames(double ms, double fps);

// One window as TSV for tools/plot_angles.sh (docs/evaluation.md, "Window dump"): a "# title"
// line, a header, then per frame of `truth` (total x D Euler angles, radians) its index, time and,
// for the `channels` channels that vary most over the window, the true and predicted angle in
// degrees, unwrapped along time (`prediction`: To x D from frame first_pred; NaN elsewhere).
std::string window_angles_tsv(const Eigen::MatrixXd& truth, const Eigen::MatrixXd& prediction,
                              const std::vector<std::string>& names, int first_pred, int channels, double fps,
                              const std::string& title);

}  // namespace gesturegru::metrics
