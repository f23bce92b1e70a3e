// Pose arrays (global positions + quaternions with a parent list) to BVH: the written file, read
// back and run through forward kinematics, gives the positions the array held; bad input errors.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "common/test_util.h"
#include "gesturegru/motion/bvh.h"
#include "gesturegru/motion/kinematics.h"
#include "gesturegru/motion/pose_import.h"
#include "gesturegru/util/error.h"
#include "gesturegru/util/npy.h"

namespace gesturegru::motion {
namespace {

// A pose array in memory: T x J x 7, position then quaternion (x, y, z, w).
struct Poses {
  int T = 0, J = 0;
  std::vector<Eigen::Vector3d> position;     // T*J
  std::vector<Eigen::Quaterniond> rotation;  // T*J
  NpyArray array() const {
    NpyArray a;
    a.shape = {T, J, 7};
    for (int i = 0; i < T * J; ++i) {
      const Eigen::Vector3d& p = position[i];
      const Eigen::Quaterniond& q = rotation[i];
      for (double v : {p.x(), p.y(), p.z(), q.x(), q.y(), q.z(), q.w()}) a.data.push_back(static_cast<float>(v));
    }
    return a;
  }
};

Eigen::Quaterniond random_rotation(std::mt19937& rng, double max_angle) {
  std::normal_distribution<double> n;
  std::uniform_real_distribution<double> u(-max_angle, max_angle);
  const Eigen::Vector3d axis = Eigen::Vector3d(n(rng), n(rng), n(rng)).normalized();
  return Eigen::Quaterniond(Eigen::AngleAxisd(u(rng), axis));
}

// parents {-1, 0, 0, 1, 3, 2}: not depth-first (joint 2 before joint 1's subtree ends), so the
// importer must reorder. Bone 0-2 changes length by +-`wobble` (median 0); all others are rigid.
constexpr int kWobblyJoint = 2;
Poses synthetic_poses(int T, double wobble, std::vector<int>* parents) {
  *parents = {-1, 0, 0, 1, 3, 2};
  const std::vector<Eigen::Vector3d> offsets = {{0, 0, 0}, {0, 0.3, 0}, {0.1, -0.05, 0}, {0.25, 0.02, 0}, {0, -0.28, 0.01}, {-0.02, -0.4, 0}};
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1, 1);
  Poses p;
  p.T = T;
  p.J = 6;
  for (int f = 0; f < T; ++f) {
    for (int j = 0; j < p.J; ++j) {
      // Local rotations up to 170 degrees (the root's too), so the Euler angles cover every range.
      const Eigen::Quaterniond local = random_rotation(rng, 2.97);
      if (j == 0) {
        p.position.push_back(Eigen::Vector3d(u(rng), 0.9 + 0.1 * u(rng), u(rng)));
        p.rotation.push_back(local);
        continue;
      }
      const int par = (*parents)[j];
      Eigen::Vector3d off = offsets[j];
      if (j == kWobblyJoint) off *= 1.0 + wobble * (f % 3 - 1) / off.norm();  // -, 0, + in turn: median = offset
      const std::size_t pi = static_cast<std::size_t>(f) * p.J + par;
      p.position.push_back(p.position[pi] + p.rotation[pi] * off);
      p.rotation.push_back(p.rotation[pi] * local);
    }
  }
  return p;
}

// FK of `bvh` (after a write -> read round trip) per array joint: world positions, T x J.
std::vector<Eigen::Vector3d> fk_positions(const BvhMotion& written, const std::vector<std::string>& names,
                                          std::vector<Eigen::Matrix3d>* rotations = nullptr) {
  testing::TempDir dir;
  write_bvh(dir.file("out.bvh"), written);
  const BvhMotion m = read_bvh(dir.file("out.bvh"));
  const ForwardKinematics fk(m.skeleton);
  const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> rows = m.frames;
  std::vector<Eigen::Vector3d> out;
  WorldPose pose;
  for (int f = 0; f < m.num_frames(); ++f) {
    fk.compute(rows.data() + static_cast<Eigen::Index>(f) * rows.cols(), &pose);
    for (const std::string& n : names) {
      const int j = m.skeleton.find(n);
      EXPECT_GE(j, 0) << n;
      out.push_back(pose.position[j]);
      if (rotations) rotations->push_back(pose.rotation[j]);
    }
  }
  return out;
}

TEST(PoseImport, SyntheticArrayComesBackThroughForwardKinematics) {
  const int T = 40;
  const double wobble = 0.01;
  std::vector<int> parents;
  const Poses poses = synthetic_poses(T, wobble, &parents);
  testing::TempDir dir;
  const NpyArray a = poses.array();
  write_npy(dir.file("poses.npy"), a.data.data(), a.shape);  // through a file, as users bring them

  PoseImportOptions o;
  o.parents = parents;
  o.names = {"root", "spine", "side", "neck", "head", "hand"};
  o.fps = 30;
  const BvhMotion m = read_pose_array(dir.file("poses.npy"), o);
  ASSERT_EQ(m.num_frames(), T);
  EXPECT_NEAR(m.fps(), 30.0, 1e-12);
  // Depth-first: root, spine, neck, head, then side and hand.
  std::vector<std::string> written;
  for (const Joint& j : m.skeleton.joints) written.push_back(j.name);
  EXPECT_EQ(written, (std::vector<std::string>{"root", "spine", "neck", "head", "side", "hand"}));
  EXPECT_NEAR((m.skeleton.joints[m.skeleton.find("side")].offset - Eigen::Vector3d(0.1, -0.05, 0)).norm(), 0, 1e-6);

  std::vector<Eigen::Matrix3d> rot;
  const std::vector<Eigen::Vector3d> got = fk_positions(m, o.names, &rot);
  ASSERT_EQ(got.size(), poses.position.size());
  // Float32 storage of the array: about 1e-7 relative. Joints below the wobbly bone inherit its
  // length error (at most `wobble`, the distance of its extremes from the median); the others are exact.
  const double exact = 2e-6;
  for (int f = 0; f < T; ++f) {
    for (int j = 0; j < poses.J; ++j) {
      const std::size_t i = static_cast<std::size_t>(f) * poses.J + j;
      const bool below_wobble = j == kWobblyJoint || j == 5;
      EXPECT_LE((got[i] - poses.position[i]).norm(), below_wobble ? wobble + exact : exact) << "frame " << f << " joint " << j;
      EXPECT_LE((rot[i] - poses.rotation[i].toRotationMatrix()).cwiseAbs().maxCoeff(), exact) << "frame " << f << " joint " << j;
      if (j == 5) {  // rigid bone below the wobbly one: its vector is exact
        const std::size_t pi = static_cast<std::size_t>(f) * poses.J + 2;
        EXPECT_LE(((got[i] - got[pi]) - (poses.position[i] - poses.position[pi])).norm(), exact) << "frame " << f;
      }
    }
  }
}

TEST(PoseImport, WxyzOrderAndScaleAndDefaultNames) {
  std::vector<int> parents;
  const Poses poses = synthetic_poses(5, 0.0, &parents);
  NpyArray a = poses.array();
  for (std::size_t k = 0; k < a.data.size(); k += 7) std::rotate(a.data.begin() + k + 3, a.data.begin() + k + 6, a.data.begin() + k + 7);
  PoseImportOptions o;
  o.parents = parents;
  o.parents[0] = 0;  // the root as its own parent
  o.quaternion_order = QuaternionOrder::kWxyz;
  o.position_scale = 100;
  o.euler_order = "XYZ";
  const BvhMotion m = pose_array_to_bvh(a, o, "mem");
  EXPECT_EQ(m.skeleton.joints[0].name, "joint_0");
  EXPECT_EQ(m.skeleton.joints[0].channels[3], Channel::kXrotation);
  const std::vector<Eigen::Vector3d> got = fk_positions(m, {"joint_0", "joint_1", "joint_2", "joint_3", "joint_4", "joint_5"});
  for (std::size_t i = 0; i < got.size(); ++i) EXPECT_LE((got[i] - 100 * poses.position[i]).norm(), 2e-4) << i;
}

// The ZEGGS pair's motion (MANIFEST.md, pairs/): 7286 frames of 9 joints at 60 fps, metres.
TEST(PoseImport, RealZeggsArrayMatchesItsPositions) {
  GESTUREGRU_REALDATA_FILE(npy, "pairs/001_Neutral_0_x_1_0.npy");
  PoseImportOptions o;
  o.parents = {0, 0, 1, 2, 3, 4, 2, 6, 7};
  o.names = {"hips", "spine", "chest", "right_upper_arm", "right_forearm", "right_hand", "left_upper_arm", "left_forearm", "left_hand"};
  o.fps = 60;
  const BvhMotion m = read_pose_array(npy, o);
  ASSERT_EQ(m.num_frames(), 7286);
  EXPECT_NEAR(m.fps(), 60.0, 1e-12);
  const NpyArray a = read_npy(npy);
  const std::vector<Eigen::Vector3d> got = fk_positions(m, o.names);
  const int J = 9;
  auto given = [&](int f, int j) {
    const float* v = a.data.data() + (static_cast<std::size_t>(f) * J + j) * 7;
    return Eigen::Vector3d(v[0], v[1], v[2]);
  };
  // MANIFEST: bones 1-2, 3-4, 4-5, 6-7, 7-8 keep their length exactly; 0-1, 2-3, 2-6 (skipped spine
  // and clavicle joints) vary, their offsets in the parent's frame by up to 1.4 cm. Each such bone on
  // a joint's path from the root adds at most that much to the joint's position error; rigid bone
  // vectors and the root are exact up to float32 storage (1e-7 relative: 2 um here).
  const double varying = 0.014, exact = 2e-6;
  const std::vector<int> varying_bones_above = {0, 1, 1, 2, 2, 2, 2, 2, 2};
  const std::vector<std::pair<int, int>> rigid = {{1, 2}, {3, 4}, {4, 5}, {6, 7}, {7, 8}};
  std::vector<double> worst(J, 0.0), worst_rigid(J, 0.0);
  for (int f = 0; f < m.num_frames(); ++f) {
    for (int j = 0; j < J; ++j) worst[j] = std::max(worst[j], (got[f * J + j] - given(f, j)).norm());
    for (auto [p, c] : rigid) {
      const Eigen::Vector3d bone = got[f * J + c] - got[f * J + p], truth = given(f, c) - given(f, p);
      worst_rigid[c] = std::max(worst_rigid[c], (bone - truth).norm());
    }
  }
  for (int j = 0; j < J; ++j) {
    EXPECT_LE(worst[j], varying * varying_bones_above[j] + exact) << "joint " << j << " (" << o.names[j] << ")";
    std::cout << "joint " << j << " " << o.names[j] << ": worst position error " << worst[j] * 1000 << " mm";
    if (worst_rigid[j] > 0 || j == 2) std::cout << ", rigid bone vector " << worst_rigid[j] * 1e6 << " um";
    std::cout << "\n";
  }
  for (auto [p, c] : rigid) EXPECT_LE(worst_rigid[c], exact) << "bone " << p << "-" << c;
}

using testing::error_of;

TEST(PoseImport, BadInputErrorsNameTheFileAndThePlace) {
  std::vector<int> parents;
  const Poses poses = synthetic_poses(6, 0.0, &parents);
  PoseImportOptions o;
  o.parents = parents;
  auto convert = [&](const NpyArray& a) { return pose_array_to_bvh(a, o, "p.npy"); };

  NpyArray flat = poses.array();
  flat.shape = {6, 42};
  EXPECT_NE(error_of<DataError>([&] { convert(flat); }).find("'p.npy': shape (6 x 42), expected frames x joints x 7"), std::string::npos);
  NpyArray six = poses.array();
  six.shape = {6, 7, 6};
  EXPECT_NE(error_of<DataError>([&] { convert(six); }).find("shape (6 x 7 x 6)"), std::string::npos);

  o.parents.push_back(5);
  EXPECT_NE(error_of<DataError>([&] { convert(poses.array()); }).find("'p.npy': 6 joints, but --parents lists 7"), std::string::npos);
  o.parents = {-1, 0, 3, 1, 3, 2};
  EXPECT_NE(error_of<ConfigError>([&] { convert(poses.array()); }).find("joint 2 has parent 3, which comes after it"), std::string::npos);
  o.parents = {-1, 0, -1, 1, 3, 2};
  EXPECT_NE(error_of<ConfigError>([&] { convert(poses.array()); }).find("joint 2 is a second root"), std::string::npos);
  o.parents = {-1, 0, 9, 1, 3, 2};
  EXPECT_NE(error_of<ConfigError>([&] { convert(poses.array()); }).find("joint 2 has parent 9, but there are 6 joints"), std::string::npos);
  o.parents = parents;
  o.names = {"a", "b"};
  EXPECT_NE(error_of<ConfigError>([&] { convert(poses.array()); }).find("--names: 2 names for 6 joints"), std::string::npos);
  o.names = {};

  NpyArray nan = poses.array();
  nan.data[(3 * 6 + 2) * 7 + 4] = std::nanf("");
  EXPECT_NE(error_of<DataError>([&] { convert(nan); }).find("'p.npy': frame 3, joint 2: non-finite quaternion value"), std::string::npos);
  NpyArray long_q = poses.array();
  for (int k = 3; k < 7; ++k) long_q.data[(4 * 6 + 5) * 7 + k] *= 2;
  EXPECT_NE(error_of<DataError>([&] { convert(long_q); }).find("'p.npy': frame 4, joint 5: quaternion norm 2.0"), std::string::npos);
  NpyArray inf = poses.array();
  inf.data[(1 * 6 + 0) * 7 + 1] = INFINITY;
  EXPECT_NE(error_of<DataError>([&] { convert(inf); }).find("frame 1, joint 0: non-finite position value"), std::string::npos);

  testing::TempDir dir;
  EXPECT_NE(error_of<DataError>([&] { read_pose_array(dir.file("missing.npy"), o); }).find("missing.npy"), std::string::npos);
}

}  // namespace
}  // namespace gesturegru::motion
