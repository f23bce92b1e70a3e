// Processed pose arrays as users bring them (the ZEGGS / DiffuseStyleGesture layout: T x J x 7, per
// joint the GLOBAL position x, y, z and the GLOBAL orientation quaternion) with a parent list, turned
// into a BVH take: local rotation = inverse(parent global) * child global, each bone's OFFSET the
// median over frames of the child's position in its parent's frame, the root as given. The maths and
// the error bound: docs/motion.md ("Pose arrays").
#pragma once

#include <string>
#include <vector>

#include "gesturegru/motion/bvh.h"
#include "gesturegru/util/npy.h"

namespace gesturegru::motion {

// Order of the four quaternion values after the position: x, y, z, w (SciPy's from_quat, the
// ZEGGS arrays) or w, x, y, z (Eigen's constructor, many others).
enum class QuaternionOrder { kXyzw, kWxyz };
// "xyzw" / "wxyz" (case-insensitive); ConfigError naming `key` otherwise.
QuaternionOrder parse_quaternion_order(const std::string& text, const std::string& key);

struct PoseImportOptions {
  // parents[j]: index of joint j's parent; -1 or j itself for the one root. A parent must come
  // before its child. Joints are written in depth-first order (children in index order), which is
  // the array's order whenever the list already is depth-first.
  std::vector<int> parents;
  std::vector<std::string> names;  // one per joint, no white space; empty: joint_0, joint_1, ...
  double fps = 60.0;
  double position_scale = 1.0;     // positions (and so offsets) are multiplied by it (m -> cm: 100)
  QuaternionOrder quaternion_order = QuaternionOrder::kXyzw;
  std::string euler_order = "ZXY";  // rotation channels written for every joint
  // A quaternion whose norm differs from 1 by more than this is an error (then it is normalised).
  double unit_tolerance = 1e-3;

  // ConfigError naming the option (--parents, --names, --fps, ...).
  void validate() const;
};

// The BVH of `poses` (shape T x J x 7, T >= 1). DataError naming `source` and the place: wrong
// shape, a parent list of another length, a non-finite position, a NaN or non-unit quaternion (frame
// and joint index); ConfigError for invalid options (a parent after its child, several roots, ...).
BvhMotion pose_array_to_bvh(const NpyArray& poses, const PoseImportOptions& options, const std::string& source);
// read_npy(path) (float32 or float64), then pose_array_to_bvh.
BvhMotion read_pose_array(const std::string& path, const PoseImportOptions& options);

}  // namespace gesturegru::motion
