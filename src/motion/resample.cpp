#include "gesturegru/motion/resample.h"

#include <cmath>
#include <string>

#include "gesturegru/util/error.h"

namespace gesturegru::motion {

ResampleGrid make_resample_grid(int frames_in, double fps_in, double fps_out) {
  if (!(fps_in > 0) || !std::isfinite(fps_in) || !(fps_out > 0) || !std::isfinite(fps_out)) {
    throw ConfigError("resampling from " + std::to_string(fps_in) + " to " + std::to_string(fps_out) +
                      " fps: frame rates must be positive and finite");
  }
  ResampleGrid g;
  g.frames_in = frames_in;
  g.fps_in = fps_in;
  g.fps_out = fps_out;
  g.identity = std::fabs(fps_out / fps_in - 1.0) < 1e-9;
  if (frames_in <= 0) {
    g.frames_out = 0;
  } else if (g.identity) {
    g.frames_out = frames_in;
  } else {
    // The small tolerance keeps a last frame that lands exactly on the grid despite rounding.
    g.frames_out = static_cast<int>(std::floor(static_cast<double>(frames_in - 1) * fps_out / fps_in + 1e-9)) + 1;
  }
  return g;
}

void ResampleGrid::source(int i, int* index, double* weight) const {
  if (identity) {
    *index = i;
    *weight = 0;
    return;
  }
  const double s = static_cast<double>(i) * fps_in / fps_out;  // position in input frames
  double k = std::floor(s);
  double w = s - k;
  if (w > 1 - 1e-9) {  // rounding just below a whole frame
    k += 1;
    w = 0;
  } else if (w < 1e-9) {
    w = 0;
  }
  if (k >= frames_in - 1) {
    k = frames_in - 1;
    w = 0;
  }
  *index = static_cast<int>(k);
  *weight = w;
}

template <typename T>
Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic> resample_linear(
    const Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>& in, const ResampleGrid& grid) {
  if (in.rows() != grid.frames_in) {
    throw RuntimeFailure("resample_linear: " + std::to_string(in.rows()) + " rows for a grid of " +
                         std::to_string(grid.frames_in) + " frames");
  }
  Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic> out(grid.frames_out, in.cols());
  for (int i = 0; i < grid.frames_out; ++i) {
    int k;
    double w;
    grid.source(i, &k, &w);
    if (w == 0) {
      out.row(i) = in.row(k);
    } else {
      out.row(i) = (1 - static_cast<T>(w)) * in.row(k) + static_cast<T>(w) * in.row(k + 1);
    }
  }
  return out;
}

template <typename T>
std::vector<Quaternion<T>> resample_slerp(const std::vector<Quaternion<T>>& in, const ResampleGrid& grid) {
  if (static_cast<int>(in.size()) != grid.frames_in) {
    throw RuntimeFailure("resample_slerp: " + std::to_string(in.size()) + " rotations for a grid of " +
                         std::to_string(grid.frames_in) + " frames");
  }
  std::vector<Quaternion<T>> out(static_cast<size_t>(grid.frames_out));
  for (int i = 0; i < grid.frames_out; ++i) {
    int k;
    double w;
    grid.source(i, &k, &w);
    // Eigen's slerp takes the shorter arc (q and -q are the same rotation).
    out[i] = w == 0 ? in[k] : in[k].slerp(static_cast<T>(w), in[k + 1]);
  }
  return out;
}

BvhMotion resample_bvh(const BvhMotion& motion, double fps_out) {
  const int F = motion.num_frames();
  const ResampleGrid grid = make_resample_grid(F, motion.fps(), fps_out);
  if (grid.identity) return motion;
  BvhMotion out;
  out.skeleton = motion.skeleton;
  out.frame_time = 1.0 / fps_out;
  const int N = grid.frames_out;
  out.frames.resize(N, motion.frames.cols());
  std::vector<Quaternion<double>> track(static_cast<size_t>(F));
  for (const Joint& joint : motion.skeleton.joints) {
    const JointChannelLayout l = JointChannelLayout::of_joint(joint);
    for (int axis = 0; axis < 3; ++axis) {
      const int c = l.position_column[axis];
      if (c < 0) continue;
      const Eigen::MatrixXd col = motion.frames.col(joint.first_channel + c);
      out.frames.col(joint.first_channel + c) = resample_linear<double>(col, grid);
    }
    if (l.order.size == 0) continue;
    for (int f = 0; f < F; ++f) {
      double a[3];
      for (int i = 0; i < l.order.size; ++i) a[i] = deg2rad(motion.frames(f, joint.first_channel + l.rotation_column[i]));
      track[f] = euler_to_quaternion(l.order, a);
    }
    const std::vector<Quaternion<double>> q = resample_slerp(track, grid);
    // Start continuity from the input's first frame so angles keep their range (e.g. beyond 180).
    double prev[3] = {0, 0, 0};
    for (int i = 0; i < l.order.size; ++i) prev[i] = deg2rad(motion.frames(0, joint.first_channel + l.rotation_column[i]));
    for (int n = 0; n < N; ++n) {
      double a[3];
      matrix_to_euler_unwrapped(l.order, q[n].toRotationMatrix(), prev, a);
      for (int i = 0; i < l.order.size; ++i) {
        out.frames(n, joint.first_channel + l.rotation_column[i]) = rad2deg(a[i]);
        prev[i] = a[i];
      }
    }
  }
  return out;
}

template Eigen::MatrixXf resample_linear<float>(const Eigen::MatrixXf&, const ResampleGrid&);
template Eigen::MatrixXd resample_linear<double>(const Eigen::MatrixXd&, const ResampleGrid&);
template std::vector<Quaternion<float>> resample_slerp<float>(const std::vector<Quaternion<float>>&,
                                                              const ResampleGrid&);
template std::vector<Quaternion<double>> resample_slerp<double>(const std::vector<Quaternion<double>>&,
                                                                const ResampleGrid&);

}  // namespace gesturegru::motion
