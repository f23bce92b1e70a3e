// Frame-rate resampling (count rule, exactness on constant-velocity motion, round trips) and
// forward kinematics.
#include <gtest/gtest.h>

#include <cmath>

#include "common/test_util.h"
#include "gesturegru/motion/bvh.h"
#include "gesturegru/motion/kinematics.h"
#include "gesturegru/motion/resample.h"
#include "gesturegru/motion/rotation.h"
#include "gesturegru/util/error.h"

namespace gesturegru::motion {
namespace {

// Root (XYZ position + ZXY rotation) with one child (ZXY rotation): 9 channels.
BvhMotion two_joint_motion(int frames, double fps) {
  BvhMotion m;
  Joint root;
  root.name = "Hips";
  root.channels = {Channel::kXposition, Channel::kYposition, Channel::kZposition,
                   Channel::kZrotation, Channel::kXrotation, Channel::kYrotation};
  Joint arm;
  arm.name = "Arm";
  arm.parent = 0;
  arm.offset = Eigen::Vector3d(0, 10, 0);
  arm.channels = {Channel::kZrotation, Channel::kXrotation, Channel::kYrotation};
  arm.first_channel = 6;
  arm.has_end_site = true;
  arm.end_site = Eigen::Vector3d(0, 4, 0);
  m.skeleton.joints = {root, arm};
  m.frame_time = 1.0 / fps;
  m.frames = Eigen::MatrixXd::Zero(frames, 9);
  return m;
}

// Euler angles (degrees, ZXY) of R written into row f, columns c..c+2.
void set_rotation(BvhMotion& m, int f, int c, const Eigen::Matrix3d& R, const double* prev_deg = nullptr) {
  double a[3];
  if (prev_deg) {
    double p[3] = {deg2rad(prev_deg[0]), deg2rad(prev_deg[1]), deg2rad(prev_deg[2])};
    matrix_to_euler_near(AxisOrder::parse("ZXY"), R, p, a);
  } else {
    matrix_to_euler(AxisOrder::parse("ZXY"), R, a);
  }
  for (int i = 0; i < 3; ++i) m.frames(f, c + i) = rad2deg(a[i]);
}

Eigen::Matrix3d rotation_at(const BvhMotion& m, int f, int c) {
  const double a[3] = {deg2rad(m.frames(f, c)), deg2rad(m.frames(f, c + 1)), deg2rad(m.frames(f, c + 2))};
  return euler_to_matrix(AxisOrder::parse("ZXY"), a);
}

TEST(Resample, FrameCountRule) {
  EXPECT_EQ(make_resample_grid(121, 120, 50).frames_out, 51);   // 1 s exactly: last frame kept
  EXPECT_EQ(make_resample_grid(61, 60, 50).frames_out, 51);
  EXPECT_EQ(make_resample_grid(600, 59.94, 50).frames_out, 500);  // floor(599 * 50 / 59.94) + 1
  EXPECT_EQ(make_resample_grid(500, 50, 59.94).frames_out, 599);  // floor(499 * 59.94 / 50) + 1
  EXPECT_EQ(make_resample_grid(1, 120, 50).frames_out, 1);
  EXPECT_EQ(make_resample_grid(0, 120, 50).frames_out, 0);
  EXPECT_TRUE(make_resample_grid(10, 50, 50).identity);
  EXPECT_EQ(make_resample_grid(10, 50, 50).frames_out, 10);
  EXPECT_THROW(make_resample_grid(10, 0, 50), ConfigError);
  EXPECT_THROW(make_resample_grid(10, 50, NAN), ConfigError);
  // The last output frame of an aligned span sits exactly on the last input frame.
  const ResampleGrid g = make_resample_grid(121, 120, 50);
  int k;
  double w;
  g.source(50, &k, &w);
  EXPECT_EQ(k, 120);
  EXPECT_EQ(w, 0);
  g.source(1, &k, &w);
  EXPECT_EQ(k, 2);
  EXPECT_NEAR(w, 0.4, 1e-12);
  // Every output time stays inside the input span.
  for (double fin : {59.94, 60.0, 120.0, 30.0003}) {
    for (int F : {2, 7, 455, 1000}) {
      const ResampleGrid h = make_resample_grid(F, fin, 50);
      h.source(h.frames_out - 1, &k, &w);
      EXPECT_LE(k + w, F - 1 + 1e-9);
      EXPECT_GT((h.frames_out) * fin / 50.0, F - 1 - 1e-9);  // one more output frame would overrun
    }
  }
}

TEST(Resample, ConstantVelocityRotationAndTranslationAreExact) {
  // 120 fps: the arm turns at a constant rate about a fixed oblique axis (through more than 180
  // degrees), the root translates at constant velocity. Slerp and lerp reproduce both exactly.
  const Eigen::Vector3d axis = Eigen::Vector3d(0.3, 1, -0.5).normalized();
  const double omega = 2.0;  // rad/s
  const Eigen::Vector3d vel(10, -3, 25);
  BvhMotion m = two_joint_motion(241, 120);
  for (int f = 0; f < 241; ++f) {
    const double t = f / 120.0;
    for (int i = 0; i < 3; ++i) m.frames(f, i) = 5 + vel[i] * t;
    const double prev[3] = {f ? m.frames(f - 1, 6) : 0, f ? m.frames(f - 1, 7) : 0, f ? m.frames(f - 1, 8) : 0};
    set_rotation(m, f, 6, expmap_to_matrix(Eigen::Vector3d(axis * omega * t)), f ? prev : nullptr);
    set_rotation(m, f, 3, axis_rotation(1, 0.5 * t));
  }
  for (double fps_out : {50.0, 59.94, 30.0}) {
    SCOPED_TRACE(fps_out);
    const BvhMotion r = resample_bvh(m, fps_out);
    EXPECT_EQ(r.num_frames(), static_cast<int>(std::floor(240 * fps_out / 120 + 1e-9)) + 1);
    EXPECT_EQ(r.frame_time, 1.0 / fps_out);
    for (int n = 0; n < r.num_frames(); ++n) {
      const double t = n / fps_out;
      for (int i = 0; i < 3; ++i) EXPECT_NEAR(r.frames(n, i), 5 + vel[i] * t, 1e-9);
      EXPECT_LT((rotation_at(r, n, 6) - expmap_to_matrix(Eigen::Vector3d(axis * omega * t))).cwiseAbs().maxCoeff(),
                1e-9)
          << n;
      EXPECT_LT((rotation_at(r, n, 3) - axis_rotation(1, 0.5 * t)).cwiseAbs().maxCoeff(), 1e-9) << n;
    }
    // Endpoints: first frame identical; last frame identical when the span is aligned.
    EXPECT_TRUE(r.frames.row(0) == m.frames.row(0));
    if (fps_out == 50.0 || fps_out == 30.0) {
      EXPECT_LT((r.frames.row(r.num_frames() - 1) - m.frames.row(240)).cwiseAbs().maxCoeff(), 1e-9);
    }
  }
}

TEST(Resample, RoundTripIsClose) {
  // Smooth motion at 59.94 -> 50 -> 59.94, and 50 -> 59.94 -> 50.
  BvhMotion m = two_joint_motion(600, 59.94);
  for (int f = 0; f < 600; ++f) {
    const double t = f / 59.94;
    m.frames(f, 0) = 20 * std::sin(0.7 * t);
    m.frames(f, 3) = 30 * std::sin(1.3 * t);
    m.frames(f, 4) = 15 * std::cos(0.9 * t);
    m.frames(f, 6) = 40 * std::sin(1.1 * t + 0.2);
    m.frames(f, 8) = -25 * std::sin(0.5 * t);
  }
  const BvhMotion down = resample_bvh(m, 50);
  EXPECT_EQ(down.num_frames(), 500);
  const BvhMotion back = resample_bvh(down, 59.94);
  ASSERT_EQ(back.num_frames(), 599);  // the last 59.94 frame lies beyond the 50 fps grid
  const double err = (back.frames - m.frames.topRows(599)).cwiseAbs().maxCoeff();
  EXPECT_LT(err, 0.05);  // degrees / units; second-order interpolation error at ~1 Hz motion
  EXPECT_GT(err, 0);     // resampling really happened
  const BvhMotion up = resample_bvh(down, 59.94);
  ASSERT_EQ(up.num_frames(), 599);     // floor(499 * 59.94 / 50) + 1
  const BvhMotion again = resample_bvh(up, 50);
  ASSERT_EQ(again.num_frames(), 499);  // floor(598 * 50 / 59.94) + 1
  EXPECT_LT((again.frames - down.frames.topRows(again.num_frames())).cwiseAbs().maxCoeff(), 0.05);
  // Same rate: the take comes back untouched.
  EXPECT_TRUE(resample_bvh(m, 59.94).frames == m.frames);
}

TEST(Resample, SlerpTakesShortArcAndLinearMatchesSingleAxis) {
  // Quaternion signs flipping between frames must not make the interpolation swing around.
  std::vector<Eigen::Quaterniond> q;
  for (int f = 0; f < 11; ++f) {
    Eigen::Quaterniond x(Eigen::AngleAxisd(0.1 * f, Eigen::Vector3d::UnitZ()));
    if (f % 2) x.coeffs() = -x.coeffs();
    q.push_back(x);
  }
  const ResampleGrid g = make_resample_grid(11, 10, 25);
  const std::vector<Eigen::Quaterniond> r = resample_slerp(q, g);
  ASSERT_EQ(r.size(), 26u);
  for (int n = 0; n < 26; ++n) {
    const Eigen::Quaterniond want(Eigen::AngleAxisd(0.1 * n * 10 / 25.0, Eigen::Vector3d::UnitZ()));
    EXPECT_NEAR(std::fabs(r[n].dot(want)), 1.0, 1e-12) << n;
  }
}

TEST(Resample, SinusoidalRealFileTo50) {
  GESTUREGRU_REALDATA_FILE(path, "bvh/sinusoidal.bvh");
  const BvhMotion m = read_bvh(path);
  const BvhMotion r = resample_bvh(m, 50);
  ASSERT_EQ(r.num_frames(), 100);  // floor(119 * 50 / 60) + 1
  const int c = m.skeleton.joints[m.skeleton.find("child2")].first_channel;  // Xrotation first (XYZ)
  for (int n = 0; n < 100; ++n) {
    // A single-axis rotation: slerp is linear in the angle.
    const double s = n * 60.0 / 50.0;
    const int k = static_cast<int>(std::floor(s + 1e-12));
    const double w = s - k;
    const double want = w < 1e-12 ? m.frames(k, c) : (1 - w) * m.frames(k, c) + w * m.frames(k + 1, c);
    EXPECT_NEAR(r.frames(n, c), want, 1e-9) << n;
    EXPECT_NEAR(r.frames(n, c + 1), 0, 1e-9);
    EXPECT_NEAR(r.frames(n, c + 2), 0, 1e-9);
    for (int i = 0; i < 3; ++i) EXPECT_NEAR(r.frames(n, i), m.frames(0, i), 1e-12);
  }
}

TEST(Kinematics, HandBuiltChain) {
  BvhMotion m = two_joint_motion(2, 50);
  m.frames.row(1) << 1, 2, 3, 90, 0, 0, 0, 0, 0;  // root at (1,2,3), turned 90 degrees about Z
  const ForwardKinematics fk(m.skeleton);
  WorldPose pose;
  const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> rows = m.frames;
  fk.compute(rows.data() + 9, &pose);
  EXPECT_LT((pose.position[0] - Eigen::Vector3d(1, 2, 3)).norm(), 1e-12);
  EXPECT_LT((pose.position[1] - Eigen::Vector3d(1 - 10, 2, 3)).norm(), 1e-12);  // +Y turned to -X
  EXPECT_LT((pose.end_site[1] - Eigen::Vector3d(1 - 14, 2, 3)).norm(), 1e-12);
  const Eigen::MatrixXd p = world_joint_positions(m);
  ASSERT_EQ(p.rows(), 2);
  ASSERT_EQ(p.cols(), 6);
  EXPECT_NEAR(p(0, 4), 10, 1e-12);
  EXPECT_NEAR(p(1, 3), -9, 1e-12);
}

TEST(Kinematics, RealFiles) {
  GESTUREGRU_REALDATA_FILE(path, "bvh/sinusoidal.bvh");
  const BvhMotion m = read_bvh(path);
  const Eigen::MatrixXd p = world_joint_positions(m);
  // Frame 0: root at OFFSET + (-3, 6, 5); child2 is turned -90 degrees about X, so child3's
  // OFFSET (0, 3, 0) points along -Z.
  const Eigen::Vector3d root = m.skeleton.joints[0].offset + Eigen::Vector3d(-3, 6, 5);
  EXPECT_LT((p.block<1, 3>(0, 0).transpose() - root).norm(), 1e-12);
  EXPECT_LT((p.block<1, 3>(0, 3).transpose() - (root + Eigen::Vector3d(0, 5, 0))).norm(), 1e-12);
  EXPECT_LT((p.block<1, 3>(0, 6).transpose() - (root + Eigen::Vector3d(-5, 5, 0))).norm(), 1e-12);
  EXPECT_LT((p.block<1, 3>(0, 9).transpose() - (root + Eigen::Vector3d(-5, 5, -3))).norm(), 1e-12);

  GESTUREGRU_REALDATA_FILE(mocap, "bvh/test_mocapbank.bvh");
  const BvhMotion b = read_bvh(mocap);
  const Eigen::MatrixXd q = world_joint_positions(b);
  // Rigid bones: joint-to-parent distances equal the OFFSET lengths at every frame.
  for (size_t j = 1; j < b.skeleton.joints.size(); ++j) {
    const int parent = b.skeleton.joints[j].parent;
    const double len = b.skeleton.joints[j].offset.norm();
    for (int f = 0; f < b.num_frames(); f += 17) {
      const double d = (q.block<1, 3>(f, 3 * j) - q.block<1, 3>(f, 3 * parent)).norm();
      EXPECT_NEAR(d, len, 1e-9) << b.skeleton.joints[j].name << " frame " << f;
    }
  }
  // The root follows its position channels.
  EXPECT_NEAR(q(22, 0), b.frames(22, 0), 1e-12);
}

}  // namespace
}  // namespace gesturegru::motion
