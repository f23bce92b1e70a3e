// Rotation conversions between BVH Euler angles, rotation matrices, quaternions and exponential
// maps. Conventions (see docs/motion.md):
//   * column vectors, v' = R v; right-handed axes X = 0, Y = 1, Z = 2;
//   * Euler angles are intrinsic and applied in the order the joint lists its rotation channels:
//     a joint with "Zrotation Xrotation Yrotation" has R = Rz(z) * Rx(x) * Ry(y) (SciPy's uppercase
//     "ZXY"); one or two channels are the same with fewer factors;
//   * exponential map = rotation vector axis * angle (radians), angle in [0, pi] unless made
//     continuous with a previous frame (nearest_equivalent_expmap).
// Angles here are radians; BVH files hold degrees (deg2rad / rad2deg). Every function is a template
// instantiated for float and double.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <string>
#include <string_view>

#include "gesturegru/motion/bvh.h"

namespace gesturegru::motion {

template <typename T>
using Matrix3 = Eigen::Matrix<T, 3, 3>;
template <typename T>
using Vector3 = Eigen::Matrix<T, 3, 1>;
template <typename T>
using Quaternion = Eigen::Quaternion<T>;

// 0 to 3 distinct axes (0 = X, 1 = Y, 2 = Z) in the order their rotations are applied.
struct AxisOrder {
  std::array<int, 3> axes{0, 1, 2};
  int size = 3;

  // "ZXY", "zx", "Y" (case-insensitive); ConfigError on repeated or unknown letters.
  static AxisOrder parse(std::string_view letters);
  // The joint's rotation channels in file order (position channels skipped).
  static AxisOrder of_joint(const Joint& joint);
  std::string to_string() const;  // "ZXY"
  bool operator==(const AxisOrder& o) const;
};

// Column offsets (relative to Joint::first_channel) of a joint's rotation channels, in order, and
// of its X/Y/Z position channels (-1 when absent).
struct JointChannelLayout {
  AxisOrder order;
  std::array<int, 3> rotation_column{-1, -1, -1};  // rotation_column[i] holds the angle of order.axes[i]
  std::array<int, 3> position_column{-1, -1, -1};  // indexed by axis X, Y, Z
  static JointChannelLayout of_joint(const Joint& joint);
  bool has_position() const { return position_column[0] >= 0 || position_column[1] >= 0 || position_column[2] >= 0; }
};

template <typename T>
T deg2rad(T degrees);
template <typename T>
T rad2deg(T radians);

// Rotation by `angle` about one coordinate axis.
template <typename T>
Matrix3<T> axis_rotation(int axis, T angle);

// R = R_axes[0](angles[0]) * R_axes[1](angles[1]) * ...; `angles` has order.size entries, any range.
template <typename T>
Matrix3<T> euler_to_matrix(const AxisOrder& order, const T* angles);
template <typename T>
Quaternion<T> euler_to_quaternion(const AxisOrder& order, const T* angles);

// Euler angles in `order` of R. Three axes: first and last in (-pi, pi], middle in [-pi/2, pi/2];
// at gimbal lock (middle = +-pi/2) the last angle is set to 0 and the first carries the rotation.
// Two or one axes: exact when R is such a rotation; otherwise the angles of the nearest
// decomposition with the missing axis dropped (the rotation about it is lost).
template <typename T>
void matrix_to_euler(const AxisOrder& order, const Matrix3<T>& R, T* angles);

// As matrix_to_euler, but among all angle triples that give R (both three-axis solutions, any
// multiple of 2 pi per angle; at gimbal lock, the split between first and last angle) picks the
// one nearest `previous`: the smoothest track, which may stay on the other solution (middle
// angle beyond +-pi/2) after passing near gimbal lock.
template <typename T>
void matrix_to_euler_near(const AxisOrder& order, const Matrix3<T>& R, const T* previous, T* angles);

// The usual solution of matrix_to_euler (middle angle in [-pi/2, pi/2]) with each angle shifted by
// the multiple of 2 pi nearest `previous`, and at gimbal lock the first/last split nearest
// `previous`: angles keep turning past +-pi (a root turning around) without jumps of 2 pi, and
// a file written this way reads back to the angles mocap software writes. Used for BVH output.
template <typename T>
void matrix_to_euler_unwrapped(const AxisOrder& order, const Matrix3<T>& R, const T* previous, T* angles);

// Rodrigues: R = I + sin(t) K + (1 - cos(t)) K^2 (series near t = 0).
template <typename T>
Matrix3<T> expmap_to_matrix(const Vector3<T>& r);
template <typename T>
Quaternion<T> expmap_to_quaternion(const Vector3<T>& r);

// Rotation vector with angle in [0, pi] (matrix logarithm, computed through the quaternion).
template <typename T>
Vector3<T> matrix_to_expmap(const Matrix3<T>& R);
template <typename T>
Vector3<T> quaternion_to_expmap(const Quaternion<T>& q);

// The rotation vector axis * (angle + 2 pi k) equivalent to r that is nearest `previous`; keeps
// exponential maps continuous across frames (no jump when the angle passes pi).
template <typename T>
Vector3<T> nearest_equivalent_expmap(const Vector3<T>& r, const Vector3<T>& previous);

// Martinez et al.'s evaluation angles: his rotmat2euler(expmap2rotmat(r)), i.e. minus the
// intrinsic XYZ angles of R (R = Rx(-e0) Ry(-e1) Rz(-e2)); his gimbal-lock branch included. Used for
// the Euler-angle error he reports; r = (0.1, -0.2, 0.3) gives (-0.129826, 0.181535, -0.313083).
template <typename T>
Vector3<T> martinez_euler_from_expmap(const Vector3<T>& r);

}  // namespace gesturegru::motion
