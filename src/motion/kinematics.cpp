#include "gesturegru/motion/kinematics.h"

namespace gesturegru::motion {

ForwardKinematics::ForwardKinematics(const Skeleton& skeleton) : skeleton_(skeleton) {
  layouts_.reserve(skeleton_.joints.size());
  for (const Joint& j : skeleton_.joints) layouts_.push_back(JointChannelLayout::of_joint(j));
}

void ForwardKinematics::compute(const double* frame, WorldPose* pose) const {
  const size_t J = skeleton_.joints.size();
  pose->rotation.resize(J);
  pose->position.resize(J);
  pose->end_site.resize(J);
  for (size_t j = 0; j < J; ++j) {
    const Joint& joint = skeleton_.joints[j];
    const JointChannelLayout& l = layouts_[j];
    const double* values = frame + joint.first_channel;
    Eigen::Vector3d translation = joint.offset;
    for (int axis = 0; axis < 3; ++axis) {
      if (l.position_column[axis] >= 0) translation[axis] += values[l.position_column[axis]];
    }
    double angles[3];
    for (int i = 0; i < l.order.size; ++i) angles[i] = deg2rad(values[l.rotation_column[i]]);
    const Eigen::Matrix3d local = euler_to_matrix(l.order, angles);
    if (joint.parent < 0) {
      pose->rotation[j] = local;
      pose->position[j] = translation;
    } else {
      const size_t p = static_cast<size_t>(joint.parent);  // parents come first (depth-first order)
      pose->position[j] = pose->position[p] + pose->rotation[p] * translation;
      pose->rotation[j] = pose->rotation[p] * local;
    }
    pose->end_site[j] = joint.has_end_site ? Eigen::Vector3d(pose->position[j] + pose->rotation[j] * joint.end_site)
                                           : pose->position[j];
  }
}

Eigen::MatrixXd world_joint_positions(const BvhMotion& motion) {
  const ForwardKinematics fk(motion.skeleton);
  const int F = motion.num_frames();
  const int J = static_cast<int>(motion.skeleton.joints.size());
  Eigen::MatrixXd out(F, 3 * J);
  // Row-major copy of the frames so each frame's channels are contiguous.
  const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> rows = motion.frames;
  WorldPose pose;
  for (int f = 0; f < F; ++f) {
    fk.compute(rows.data() + static_cast<Eigen::Index>(f) * rows.cols(), &pose);
    for (int j = 0; j < J; ++j) out.block<1, 3>(f, 3 * j) = pose.position[j].transpose();
  }
  return out;
}

}  // namespace gesturegru::motion
