#include "gesturegru/motion/pose_import.h"

#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <functional>
#include <set>

#include "gesturegru/motion/rotation.h"
#include "gesturegru/util/error.h"
#include "gesturegru/util/text.h"

namespace gesturegru::motion {

namespace {

// Values per joint and frame: position x, y, z, then the quaternion.
constexpr int kPoseValues = 7;

bool is_root(const std::vector<int>& parents, int j) { return parents[j] < 0 || parents[j] == j; }

}  // namespace

QuaternionOrder parse_quaternion_order(const std::string& text, const std::string& key) {
  if (iequals(text, "xyzw")) return QuaternionOrder::kXyzw;
  if (iequals(text, "wxyz")) return QuaternionOrder::kWxyz;
  throw ConfigError(key + ": expected xyzw or wxyz, got '" + text + "'");
}

void PoseImportOptions::validate() const {
  const int J = static_cast<int>(parents.size());
  if (J == 0) throw ConfigError("--parents: the parent list is empty (one entry per joint, -1 for the root)");
  int roots = 0;
  for (int j = 0; j < J; ++j) {
    const int p = parents[j];
    if (is_root(parents, j)) {
      if (++roots > 1) {
        throw ConfigError("--parents: joint " + std::to_string(j) + " is a second root (parent " + std::to_string(p) +
                          "); a BVH has one root, which is -1 or its own index");
      }
    } else if (p >= J) {
      throw ConfigError("--parents: joint " + std::to_string(j) + " has parent " + std::to_string(p) + ", but there are " +
                        std::to_string(J) + " joints");
    } else if (p > j) {
      throw ConfigError("--parents: joint " + std::to_string(j) + " has parent " + std::to_string(p) +
                        ", which comes after it (parents must come before their children)");
    }
  }
  if (roots == 0) throw ConfigError("--parents: no root (the root's parent is -1 or its own index)");
  if (!names.empty()) {
    if (names.size() != parents.size()) {
      throw ConfigError("--names: " + std::to_string(names.size()) + " names for " + std::to_string(J) +
                        " joints (--parents)");
    }
    std::set<std::string> seen;
    for (const std::string& n : names) {
      if (n.empty() || std::any_of(n.begin(), n.end(), [](unsigned char c) { return std::isspace(c); })) {
        throw ConfigError("--names: '" + n + "' is empty or contains white space (BVH names cannot)");
      }
      if (!seen.insert(n).second) throw ConfigError("--names: '" + n + "' appears twice");
    }
  }
  if (!(fps > 0) || !std::isfinite(fps)) throw ConfigError("--fps: must be positive, got " + std::to_string(fps));
  if (!(position_scale > 0) || !std::isfinite(position_scale)) {
    throw ConfigError("--position-scale: must be positive, got " + std::to_string(position_scale));
  }
  if (AxisOrder::parse(euler_order).size != 3) throw ConfigError("--euler-order: expected three axes, e.g. ZXY");
  if (!(unit_tolerance > 0)) throw ConfigError("unit_tolerance: must be positive");
}

namespace {

// Global positions (scaled) and rotations of every frame and joint, each value checked:
// element f * J + j.
struct GlobalPoses {
  int frames = 0, joints = 0;
  std::vector<Eigen::Vector3d> position;
  std::vector<Eigen::Matrix3d> rotation;
  std::size_t at(int f, int j) const { return static_cast<std::size_t>(f) * joints + j; }
};

GlobalPoses read_global_poses(const NpyArray& poses, const PoseImportOptions& options, const std::string& where) {
  if (poses.shape.size() != 3 || poses.shape[2] != kPoseValues || poses.shape[0] < 1) {
    std::string shape;
    for (std::size_t i = 0; i < poses.shape.size(); ++i) shape += (i ? " x " : "") + std::to_string(poses.shape[i]);
    throw DataError(where + ": shape (" + shape + "), expected frames x joints x 7 (position x y z, quaternion) " +
                    "with at least one frame");
  }
  GlobalPoses g;
  g.frames = static_cast<int>(poses.shape[0]);
  g.joints = static_cast<int>(poses.shape[1]);
  const int T = g.frames, J = g.joints;
  if (J != static_cast<int>(options.parents.size())) {
    throw DataError(where + ": " + std::to_string(J) + " joints, but --parents lists " +
                    std::to_string(options.parents.size()));
  }
  const bool xyzw = options.quaternion_order == QuaternionOrder::kXyzw;
  g.position.resize(static_cast<std::size_t>(T) * J);
  g.rotation.resize(static_cast<std::size_t>(T) * J);
  for (int f = 0; f < T; ++f) {
    for (int j = 0; j < J; ++j) {
      const float* v = poses.data.data() + g.at(f, j) * kPoseValues;
      auto place = [&] { return where + ": frame " + std::to_string(f) + ", joint " + std::to_string(j); };
      for (int k = 0; k < kPoseValues; ++k) {
        if (!std::isfinite(v[k])) {
          throw DataError(place() + ": non-finite " + (k < 3 ? "position" : "quaternion") + " value " +
                          std::to_string(v[k]));
        }
      }
      const Eigen::Quaterniond q = xyzw ? Eigen::Quaterniond(v[6], v[3], v[4], v[5])
                                        : Eigen::Quaterniond(v[3], v[4], v[5], v[6]);
      const double norm = q.norm();
      if (std::abs(norm - 1.0) > options.unit_tolerance) {
        throw DataError(place() + ": quaternion norm " + std::to_string(norm) + " is not 1 (within " +
                        std::to_string(options.unit_tolerance) + "); wrong --quaternion-order or not a rotation?");
      }
      g.position[g.at(f, j)] = options.position_scale * Eigen::Vector3d(v[0], v[1], v[2]);
      g.rotation[g.at(f, j)] = q.normalized().toRotationMatrix();
    }
  }
  return g;
}

// Depth-first order (children in index order): order[n] is the array joint written n-th, and
// written_as[j] the place of array joint j.
void depth_first_order(const std::vector<int>& parents, std::vector<int>& order, std::vector<int>& written_as) {
  const int J = static_cast<int>(parents.size());
  written_as.assign(J, -1);
  std::function<void(int)> visit = [&](int j) {
    written_as[j] = static_cast<int>(order.size());
    order.push_back(j);
    for (int c = j + 1; c < J; ++c) {
      if (!is_root(parents, c) && parents[c] == j) visit(c);
    }
  };
  for (int j = 0; j < J; ++j) {
    if (is_root(parents, j)) visit(j);
  }
}

// OFFSET of joint j below parent p: the per-axis median of the child's position in its parent's frame.
Eigen::Vector3d median_offset(const GlobalPoses& g, int j, int p) {
  const int T = g.frames;
  std::array<std::vector<double>, 3> local;
  for (auto& l : local) l.resize(T);
  for (int f = 0; f < T; ++f) {
    const Eigen::Vector3d d = g.rotation[g.at(f, p)].transpose() * (g.position[g.at(f, j)] - g.position[g.at(f, p)]);
    for (int a = 0; a < 3; ++a) local[a][f] = d[a];
  }
  Eigen::Vector3d offset;
  for (int a = 0; a < 3; ++a) {
    std::vector<double>& v = local[a];
    std::nth_element(v.begin(), v.begin() + T / 2, v.end());
    double median = v[T / 2];
    if (T % 2 == 0) median = 0.5 * (median + *std::max_element(v.begin(), v.begin() + T / 2));
    offset[a] = median;
  }
  return offset;
}

// Channels: the root's position as given, then every joint's local rotation as Euler angles,
// unwrapped frame to frame (as all BVH output, docs/motion.md).
void fill_channels(BvhMotion& m, const GlobalPoses& g, const std::vector<int>& order, const std::vector<int>& parents,
                   const AxisOrder& axes) {
  const int T = g.frames;
  m.frames.resize(T, m.skeleton.num_channels());
  for (int n = 0; n < g.joints; ++n) {
    const int j = order[n];
    const Joint& joint = m.skeleton.joints[n];
    const bool root = joint.parent < 0;
    const int rot_col = joint.first_channel + (root ? 3 : 0);
    double prev[3] = {0, 0, 0};
    for (int f = 0; f < T; ++f) {
      const Eigen::Matrix3d local =
          root ? g.rotation[g.at(f, j)] : Eigen::Matrix3d(g.rotation[g.at(f, parents[j])].transpose() * g.rotation[g.at(f, j)]);
      double a[3] = {0, 0, 0};  // both conversions write all three
      if (f == 0) {
        matrix_to_euler(axes, local, a);
      } else {
        matrix_to_euler_unwrapped(axes, local, prev, a);
      }
      for (int i = 0; i < 3; ++i) {
        m.frames(f, rot_col + i) = rad2deg(a[i]);
        prev[i] = a[i];
      }
      if (root) {
        for (int a3 = 0; a3 < 3; ++a3) m.frames(f, joint.first_channel + a3) = g.position[g.at(f, j)][a3];
      }
    }
  }
}

}  // namespace

BvhMotion pose_array_to_bvh(const NpyArray& poses, const PoseImportOptions& options, const std::string& source) {
  options.validate();
  const GlobalPoses g = read_global_poses(poses, options, "'" + source + "'");
  std::vector<int> order, written_as;
  depth_first_order(options.parents, order, written_as);

  const AxisOrder axes = AxisOrder::parse(options.euler_order);
  BvhMotion m;
  m.frame_time = 1.0 / options.fps;
  for (int n = 0; n < g.joints; ++n) {
    const int j = order[n];
    Joint joint;
    joint.name = options.names.empty() ? "joint_" + std::to_string(j) : options.names[j];
    const bool root = is_root(options.parents, j);
    joint.parent = root ? -1 : written_as[options.parents[j]];
    if (root) joint.channels = {Channel::kXposition, Channel::kYposition, Channel::kZposition};
    for (int i = 0; i < 3; ++i) joint.channels.push_back(static_cast<Channel>(static_cast<int>(Channel::kXrotation) + axes.axes[i]));
    joint.first_channel = m.skeleton.num_channels();
    if (!root) joint.offset = median_offset(g, j, options.parents[j]);
    m.skeleton.joints.push_back(std::move(joint));
  }
  fill_channels(m, g, order, options.parents, axes);
  return m;
}

BvhMotion read_pose_array(const std::string& path, const PoseImportOptions& options) {
  options.validate();  // option errors before the file is read
  return pose_array_to_bvh(read_npy(path), options, path);
}

}  // namespace gesturegru::motion
