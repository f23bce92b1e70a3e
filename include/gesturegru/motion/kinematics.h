// Forward kinematics: world positions of a BVH skeleton's joints, for metrics and checks.
// A joint's local transform is a translation by (OFFSET + its position channels) followed by its
// rotation (Euler angles in channel order, see rotation.h); world = parent world * local. Position
// channels therefore add to the OFFSET (for the usual root with OFFSET 0 they are the position).
#pragma once

#include <Eigen/Core>
#include <vector>

#include "gesturegru/motion/bvh.h"
#include "gesturegru/motion/rotation.h"

namespace gesturegru::motion {

// World pose of every joint for one frame. Buffers are sized on the first call and reused.
struct WorldPose {
  std::vector<Eigen::Matrix3d> rotation;  // J: joint frame -> world
  std::vector<Eigen::Vector3d> position;  // J: joint origin in world coordinates
  std::vector<Eigen::Vector3d> end_site;  // J: End Site position (joint position when it has none)
};

class ForwardKinematics {
 public:
  explicit ForwardKinematics(const Skeleton& skeleton);
  // `frame` holds the skeleton's num_channels() values (BVH units: degrees, file length units).
  void compute(const double* frame, WorldPose* pose) const;
  const Skeleton& skeleton() const { return skeleton_; }

 private:
  Skeleton skeleton_;
  std::vector<JointChannelLayout> layouts_;  // per joint, computed once
};

// F x 3J: row f holds x y z of joint 0, joint 1, ... in world coordinates at frame f.
Eigen::MatrixXd world_joint_positions(const BvhMotion& motion);

}  // namespace gesturegru::motion
