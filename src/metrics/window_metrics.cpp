#include "gesturegru/metrics/window_metrics.h"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <utility>

#include "gesturegru/nn/loss.h"
#include "gesturegru/util/rng.h"
#include "gesturegru/util/error.h"
#include "gesturegru/util/text.h"

namespace gesturegru::metrics {

void fill_batch(const std::vector<corpus::Window>& windows, const std::vector<NormalisedTake>& takes,
                const corpus::WindowShape& shape, bool speech, Mat& enc_in, Mat& known, Mat& target) {
  const int Te = shape.context_frames, To = shape.predicted_frames;
  for (std::size_t b = 0; b < windows.size(); ++b) {
    const corpus::Window& w = windows[b];
    const NormalisedTake& take = takes[static_cast<std::size_t>(w.take)];
    const Mat& source = speech ? take.audio : take.motion;
    const auto row = static_cast<Eigen::Index>(b);
    enc_in.middleRows(row * Te, Te) = source.middleRows(w.context_begin(), Te);
    known.row(row) = take.motion.row(w.known_pose(shape));
    target.middleRows(row * To, To) = take.motion.middleRows(w.predicted_begin(shape), To);
  }
}

std::vector<corpus::Window> evaluation_windows(const std::vector<int>& take_lengths,
                                               const std::vector<std::string>& take_names,
                                               const corpus::WindowShape& shape, int count, int seed,
                                               std::ostream& log) {
  if (count <= 0) throw ConfigError("evaluate --windows: expected a positive window count, got " + std::to_string(count));
  const corpus::WindowSampler sampler(take_lengths, take_names, shape, log, "evaluated takes");
  nn::Rng rng(static_cast<std::uint64_t>(seed));
  return sampler.draw(rng, count);
}

void repeat_known_pose(const motion::FrameMatrix& known_poses, int frames_per_window, motion::FrameMatrix& out) {
  for (Eigen::Index w = 0; w < known_poses.rows(); ++w) {
    out.middleRows(w * frames_per_window, frames_per_window).rowwise() = known_poses.row(w);
  }
}

motion::FrameMatrix repeat_known_pose(const motion::FrameMatrix& known_poses, int frames_per_window) {
  motion::FrameMatrix out(known_poses.rows() * frames_per_window, known_poses.cols());
  repeat_known_pose(known_poses, frames_per_window, out);
  return out;
}

AngleLoss::AngleLoss(const motion::MotionRepresentation& representation, const corpus::Normalizer& norm) {
  const auto& names = representation.column_names();
  for (int m = 0; m < norm.model_dim(); ++m) {
    const int full = norm.kept()[static_cast<std::size_t>(m)];
    const std::string name = lowercase(names[static_cast<std::size_t>(full)]);
    if (representation.kind() == "expmap" && name.find("position") != std::string::npos) continue;
    columns_.push_back(m);
    scale_.push_back(norm.std()[full]);
  }
}

AngleLoss::AngleLoss(std::vector<int> columns, std::vector<double> scale)
    : columns_(std::move(columns)), scale_(std::move(scale)) {
  if (columns_.size() != scale_.size()) {
    throw ConfigError("angle loss: " + std::to_string(columns_.size()) + " columns but " +
                      std::to_string(scale_.size()) + " scales");
  }
}

template <class T>
double AngleLoss::operator()(const nn::Matrix<T>& prediction, const nn::Matrix<T>& target) const {
  double total = 0;
  for (Eigen::Index r = 0; r < prediction.rows(); ++r) {
    double sum = 0;
    for (std::size_t i = 0; i < columns_.size(); ++i) {
      const int c = columns_[i];
      const double e = (static_cast<double>(prediction(r, c)) - target(r, c)) * scale_[i];
      sum += e * e;
    }
    total += std::sqrt(sum);
  }
  return prediction.rows() > 0 ? total / static_cast<double>(prediction.rows()) : 0.0;
}
template double AngleLoss::operator()(const nn::Matrix<float>&, const nn::Matrix<float>&) const;
template double AngleLoss::operator()(const nn::Matrix<double>&, const nn::Matrix<double>&) const;

WindowLosses window_losses(const Mat& prediction, const Mat& known, const Mat& target, int frames_per_window,
                           const AngleLoss& angle_loss, Mat& baseline) {
  WindowLosses out;
  out.model = {nn::mse_loss<float>(prediction, target, nullptr), angle_loss(prediction, target)};
  repeat_known_pose(known, frames_per_window, baseline);
  out.zero_velocity = {nn::mse_loss<float>(baseline, target, nullptr), angle_loss(baseline, target)};
  baseline.setZero();
  out.mean_pose = {nn::mse_loss<float>(baseline, target, nullptr), angle_loss(baseline, target)};
  return out;
}

EulerAngles::EulerAngles(const motion::ExpmapRepresentation& representation) {
  const motion::Skeleton& skeleton = representation.skeleton();
  const auto& columns = representation.column_names();
  for (int j : representation.selected_joints()) {
    const motion::Joint& joint = skeleton.joints[static_cast<std::size_t>(j)];
    if (joint.parent < 0) continue;  // global rotation is excluded (Martinez)
    const auto it = std::find(columns.begin(), columns.end(), joint.name + ":expmap_x");
    if (it == columns.end()) {
      throw DataError("expmap representation: no column '" + joint.name + ":expmap_x' for a selected joint");
    }
    JointColumns jc;
    jc.column = static_cast<int>(it - columns.begin());
    jc.order = motion::AxisOrder::of_joint(joint);
    const char* axis_names[3] = {"X", "Y", "Z"};
    for (int i = 0; i < jc.order.size; ++i) {
      names_.push_back(joint.name + ":" + axis_names[jc.order.axes[static_cast<std::size_t>(i)]] + "rotation");
    }
    joints_.push_back(jc);
  }
}

Eigen::MatrixXd EulerAngles::convert(const motion::FrameMatrix& frames) const {
  Eigen::MatrixXd out(frames.rows(), dims());
  for (Eigen::Index f = 0; f < frames.rows(); ++f) {
    int d = 0;
    for (const JointColumns& jc : joints_) {
      const motion::Vector3<double> r(frames(f, jc.column), frames(f, jc.column + 1), frames(f, jc.column + 2));
      double angles[3];
      motion::matrix_to_euler(jc.order, motion::expmap_to_matrix(r), angles);
      for (int i = 0; i < jc.order.size; ++i) out(f, d++) = angles[i];
    }
  }
  return out;
}

std::vector<double> euler_error_per_frame(const Eigen::MatrixXd& truth, const Eigen::MatrixXd& prediction,
                                          int frames_per_window) {
  if (truth.rows() != prediction.rows() || truth.cols() != prediction.cols()) {
    throw DataError("Euler error: truth is " + std::to_string(truth.rows()) + " x " + std::to_string(truth.cols()) +
                    ", prediction " + std::to_string(prediction.rows()) + " x " + std::to_string(prediction.cols()));
  }
  if (frames_per_window <= 0 || truth.rows() % frames_per_window != 0) {
    throw DataError("Euler error: " + std::to_string(truth.rows()) + " rows are not whole windows of " +
                    std::to_string(frames_per_window) + " frames");
  }
  const Eigen::Index windows = truth.rows() / frames_per_window;
  std::vector<double> error(static_cast<std::size_t>(frames_per_window), 0.0);
  for (Eigen::Index w = 0; w < windows; ++w) {
    for (int t = 0; t < frames_per_window; ++t) {
      const Eigen::Index row = w * frames_per_window + t;
      error[static_cast<std::size_t>(t)] += (truth.row(row) - prediction.row(row)).norm();
    }
  }
  for (double& e : error) e /= static_cast<double>(std::max<Eigen::Index>(windows, 1));
  return error;
}

int horizon_frames(double ms, double fps) { return static_cast<int>(std::lround(ms * fps / 1000.0)); }

std::string window_angles_tsv(const Eigen::MatrixXd& truth, const Eigen::MatrixXd& prediction,
                              const std::vector<std::string>& names, int first_pred, int channels, double fps,
                              const std::string& title) {
  constexpr double kPi = 3.14159265358979323846;
  // Nearest 2 pi multiple of `angle` to `previous` (plots only: keeps a track continuous).
  auto unwrap_near = [](double angle, double previous) {
    return angle - 2 * kPi * std::round((angle - previous) / (2 * kPi));
  };
  const int D = static_cast<int>(truth.cols()), total = static_cast<int>(truth.rows());
  const int To = static_cast<int>(prediction.rows());
  // The channels that move most over the window.
  std::vector<int> order(static_cast<std::size_t>(D));
  for (int d = 0; d < D; ++d) order[static_cast<std::size_t>(d)] = d;
  Eigen::VectorXd var(D);
  for (int d = 0; d < D; ++d) {
    const Eigen::ArrayXd c = truth.col(d).array() - truth.col(d).mean();
    var[d] = (c * c).mean();
  }
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return var[a] > var[b]; });
  order.resize(static_cast<std::size_t>(std::min(channels, D)));
  std::ostringstream tsv;
  tsv << "# " << title << "\n";
  tsv << "frame\tseconds";
  for (int d : order) {
    const std::string& name = names[static_cast<std::size_t>(d)];
    tsv << "\t" << name << " true\t" << name << " predicted";
  }
  tsv << "\n";
  std::vector<double> prev_true(order.size()), prev_pred(order.size());
  for (int f = 0; f < total; ++f) {
    tsv << f << "\t" << f / fps;
    for (std::size_t c = 0; c < order.size(); ++c) {
      const int d = order[c];
      double t = truth(f, d);
      if (f > 0) t = unwrap_near(t, prev_true[c]);
      prev_true[c] = t;
      tsv << "\t" << t * 180 / kPi << "\t";
      if (f >= first_pred && f < first_pred + To) {
        double p = prediction(f - first_pred, d);
        // Continue from the true angle at the known pose, then from the previous prediction.
        p = unwrap_near(p, f == first_pred ? (f > 0 ? prev_true[c] : t) : prev_pred[c]);
        prev_pred[c] = p;
        tsv << p * 180 / kPi;
      } else {
        tsv << "NaN";
      }
    }
    tsv << "\n";
  }
  return tsv.str();
}

}  // namespace gesturegru::metrics
