// Changing the frame rate of motion: rotations by quaternion slerp, positions linearly.
//
// Frame count rule: F input frames at fps_in span (F - 1) / fps_in seconds; the output has
//   N = floor((F - 1) * fps_out / fps_in) + 1
// frames at times i / fps_out (i = 0 .. N-1), all inside the input's span, so nothing is
// extrapolated. The first frame is always kept; the last input frame is kept exactly whenever the
// span is a whole number of output frames (e.g. 121 frames at 120 fps -> 51 at 50 fps); otherwise
// less than one output frame time of the end is dropped. The same rate returns the input as is.
#pragma once

#include <Eigen/Core>
#include <vector>

#include "gesturegru/motion/bvh.h"
#include "gesturegru/motion/rotation.h"

namespace gesturegru::motion {

struct ResampleGrid {
  int frames_in = 0;
  int frames_out = 0;
  double fps_in = 0;
  double fps_out = 0;
  bool identity = true;  // same rate: output frame i is input frame i
  // Output frame i lies between input frames `index` and index + 1, at `weight` (0 .. 1) from
  // `index`; the last input frame has weight 0.
  void source(int i, int* index, double* weight) const;
};

// ConfigError for non-positive or non-finite rates. Rates within 1e-9 (relative) count as equal.
ResampleGrid make_resample_grid(int frames_in, double fps_in, double fps_out);

// Rows of `in` (F x D) interpolated linearly onto the grid (N x D).
template <typename T>
Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic> resample_linear(
    const Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>& in, const ResampleGrid& grid);

// One rotation track (F quaternions) slerped onto the grid (shortest arc between neighbours).
template <typename T>
std::vector<Quaternion<T>> resample_slerp(const std::vector<Quaternion<T>>& in, const ResampleGrid& grid);

// A whole BVH take: each joint's rotation channels by slerp (written back as Euler angles in the
// joint's order, continuous with the previous output frame), position channels linearly.
BvhMotion resample_bvh(const BvhMotion& motion, double fps_out);

}  // namespace gesturegru::motion
