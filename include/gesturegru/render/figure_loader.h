// Motion files to figures: BVH (bones by forward kinematics, motion/kinematics.h), C3D markers
// (dots) and the .npy + JSON sidecar of gesture-data and predict (BVH channels as exponential maps
// on a reference skeleton, or C3D points F x P x 3). Errors are DataError naming the file and the
// frame / column; see docs/render.md.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "gesturegru/motion/bvh.h"
#include "gesturegru/render/figure.h"

namespace gesturegru::render {

struct FigureLoadOptions {
  // Reference BVH for an exponential-map .npy (default: the sidecar's "source" when it is a BVH).
  std::string skeleton;
  // Up axis of C3D files and point .npy arrays: "z" (the C3D convention) or "y".
  std::string c3d_up = "z";
  void validate() const;  // ConfigError naming the flag
};

// Bones parent -> child and joint -> End Site; the head is the joint named "head" (any case), or
// else the first whose name contains it, drawn around the middle of its bone to its End Site or
// first child. DataError naming `source` for no frames or a non-finite channel value.
Figure figure_from_bvh(const motion::BvhMotion& motion, const std::string& source);

// `positions` F x 3P (NaN where a marker is invalid), `up` "z" or "y". Dots only, no bones.
// DataError naming `source` for no frames, no points, a non-positive rate, an infinite value, or
// no valid sample at all (a marker never valid is simply not drawn).
Figure figure_from_markers(const std::vector<std::string>& labels, const Eigen::MatrixXd& positions, double rate,
                           const std::string& up, const std::string& source);

// By extension: .bvh, .c3d, .npy (with its sidecar). The title is the file's stem.
Figure load_figure(const std::string& path, const FigureLoadOptions& options = {});

}  // namespace gesturegru::render
