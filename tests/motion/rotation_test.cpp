// Rotation conversions against SciPy (tests/fixtures/motion/rotation_fixture.json, written by
// make_rotation_fixture.py beside it) and against Martinez's published test vector.
#include <gtest/gtest.h>

#include <cmath>
#include <nlohmann/json.hpp>
#include <random>
#include <set>

#include "common/test_util.h"
#include "gesturegru/motion/rotation.h"
#include "gesturegru/util/atomic_file.h"
#include "gesturegru/util/error.h"

namespace gesturegru::motion {
namespace {

const nlohmann::json& fixture() {
  static const nlohmann::json j =
      nlohmann::json::parse(read_file(gesturegru::testing::fixture_path("motion/rotation_fixture.json")));
  return j;
}

Eigen::Matrix3d matrix_of(const nlohmann::json& rowmajor) {
  Eigen::Matrix3d M;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) M(r, c) = rowmajor[r * 3 + c].get<double>();
  }
  return M;
}

Eigen::Vector3d vec_of(const nlohmann::json& a) { return {a[0].get<double>(), a[1].get<double>(), a[2].get<double>()}; }

// Same rotation vector; at angle pi, v and -v are the same rotation.
void expect_same_rotvec(const Eigen::Vector3d& got, const Eigen::Vector3d& want, double tol) {
  if (want.norm() > M_PI - 1e-6 && (got + want).norm() < (got - want).norm()) {
    EXPECT_LT((got + want).norm(), tol) << got.transpose() << " vs " << want.transpose();
  } else {
    EXPECT_LT((got - want).norm(), tol) << got.transpose() << " vs " << want.transpose();
  }
}

double wrap_degrees(double a) { return a - 360.0 * std::round(a / 360.0); }

TEST(Rotation, FixtureCoversEveryOrder) {
  std::set<std::string> orders;
  for (const auto& c : fixture()["cases"]) orders.insert(c["order"].get<std::string>());
  EXPECT_EQ(orders.size(), 6u + 6u + 3u);
}

TEST(Rotation, EulerToMatrixQuaternionExpmapMatchSciPy) {
  for (const auto& c : fixture()["cases"]) {
    const AxisOrder order = AxisOrder::parse(c["order"].get<std::string>());
    SCOPED_TRACE(c.dump());
    double rad[3];
    for (int i = 0; i < order.size; ++i) rad[i] = deg2rad(c["degrees"][i].get<double>());
    const Eigen::Matrix3d want = matrix_of(c["matrix"]);
    const Eigen::Matrix3d R = euler_to_matrix(order, rad);
    EXPECT_LT((R - want).cwiseAbs().maxCoeff(), 1e-12);
    const Eigen::Quaterniond q = euler_to_quaternion(order, rad);
    const Eigen::Vector4d qw(c["quat_xyzw"][0].get<double>(), c["quat_xyzw"][1].get<double>(),
                             c["quat_xyzw"][2].get<double>(), c["quat_xyzw"][3].get<double>());
    EXPECT_LT(std::min((q.coeffs() - qw).norm(), (q.coeffs() + qw).norm()), 1e-12);  // Eigen coeffs are x y z w
    const Eigen::Vector3d rv = vec_of(c["rotvec"]);
    expect_same_rotvec(matrix_to_expmap(R), rv, 1e-9);
    expect_same_rotvec(quaternion_to_expmap(q), rv, 1e-9);
    EXPECT_LE(matrix_to_expmap(R).norm(), M_PI + 1e-12);
    EXPECT_LT((expmap_to_matrix(rv) - want).cwiseAbs().maxCoeff(), 1e-12);
    const Eigen::Quaterniond qe = expmap_to_quaternion(rv);
    EXPECT_LT(std::min((qe.coeffs() - qw).norm(), (qe.coeffs() + qw).norm()), 1e-12);
    // Float instantiation agrees to float precision.
    float radf[3];
    for (int i = 0; i < order.size; ++i) radf[i] = static_cast<float>(rad[i]);
    EXPECT_LT((euler_to_matrix(order, radf).cast<double>() - want).cwiseAbs().maxCoeff(), 2e-5);
  }
}

TEST(Rotation, MatrixToEulerMatchesSciPyAndHandlesGimbalLock) {
  int gimbal_cases = 0;
  for (const auto& c : fixture()["cases"]) {
    const AxisOrder order = AxisOrder::parse(c["order"].get<std::string>());
    SCOPED_TRACE(c.dump());
    const Eigen::Matrix3d R = matrix_of(c["matrix"]);
    double back[3];
    matrix_to_euler(order, R, back);
    double recomposed_input[3];
    for (int i = 0; i < order.size; ++i) recomposed_input[i] = back[i];
    EXPECT_LT((euler_to_matrix(order, recomposed_input) - R).cwiseAbs().maxCoeff(), 1e-9);
    if (c.contains("euler_back_degrees")) {
      for (int i = 0; i < 3; ++i) EXPECT_NEAR(rad2deg(back[i]), c["euler_back_degrees"][i].get<double>(), 1e-9);
    }
    if (c["gimbal"].get<bool>()) {
      ++gimbal_cases;
      EXPECT_NEAR(std::fabs(rad2deg(back[1])), 90.0, 1e-6);
      EXPECT_EQ(back[2], 0.0);
    }
    if (order.size < 3) {
      // Two- and one-axis rotations decompose exactly; angles equal the input modulo 360.
      for (int i = 0; i < order.size; ++i) {
        EXPECT_NEAR(wrap_degrees(rad2deg(back[i]) - c["degrees"][i].get<double>()), 0.0, 1e-9);
      }
    }
  }
  EXPECT_EQ(gimbal_cases, 12);
}

TEST(Rotation, EulerNearPreviousRecoversAnglesBeyond180) {
  for (const auto& c : fixture()["cases"]) {
    const AxisOrder order = AxisOrder::parse(c["order"].get<std::string>());
    SCOPED_TRACE(c.dump());
    double in[3], prev[3], out[3];
    std::mt19937 rng(static_cast<unsigned>(c["degrees"][0].get<double>() * 1000));
    std::uniform_real_distribution<double> jitter(-0.2, 0.2);  // previous frame a little off
    for (int i = 0; i < order.size; ++i) {
      in[i] = deg2rad(c["degrees"][i].get<double>());
      prev[i] = in[i] + jitter(rng);
    }
    const Eigen::Matrix3d R = euler_to_matrix(order, in);
    matrix_to_euler_near(order, R, prev, out);
    EXPECT_LT((euler_to_matrix(order, out) - R).cwiseAbs().maxCoeff(), 1e-9);
    if (c["gimbal"].get<bool>()) {
      EXPECT_NEAR(out[1], in[1], 1e-6);
      // The split between first and last angle is the one nearest the previous frame.
      double d_out = 0, d_in = 0;
      for (int i : {0, 2}) {
        d_out += (out[i] - prev[i]) * (out[i] - prev[i]);
        d_in += (in[i] - prev[i]) * (in[i] - prev[i]);
      }
      EXPECT_LE(d_out, d_in + 1e-9);
    } else {
      for (int i = 0; i < order.size; ++i) EXPECT_NEAR(out[i], in[i], 1e-9);
    }
  }
}

TEST(Rotation, EulerUnwrappedKeepsTheUsualSolutionAndTurnsPast180) {
  std::mt19937 rng(11);
  std::uniform_int_distribution<int> turns(-1, 2);
  std::uniform_real_distribution<double> jitter(-0.5, 0.5);
  int checked = 0;
  for (const auto& c : fixture()["cases"]) {
    if (c["gimbal"].get<bool>()) continue;
    const AxisOrder order = AxisOrder::parse(c["order"].get<std::string>());
    SCOPED_TRACE(c.dump());
    const Eigen::Matrix3d R = matrix_of(c["matrix"]);
    double usual[3], prev[3], out[3], shift[3];
    matrix_to_euler(order, R, usual);
    for (int i = 0; i < order.size; ++i) {
      shift[i] = 2 * M_PI * turns(rng);
      prev[i] = usual[i] + shift[i] + jitter(rng);
    }
    matrix_to_euler_unwrapped(order, R, prev, out);
    for (int i = 0; i < order.size; ++i) EXPECT_NEAR(out[i], usual[i] + shift[i], 1e-9);
    ++checked;
  }
  EXPECT_GT(checked, 100);
  // Previous frame on the other three-axis solution: "unwrapped" stays on the usual one, "near"
  // follows the previous frame.
  const AxisOrder zxy = AxisOrder::parse("ZXY");
  const double in[3] = {0.3, 1.2, -0.4};
  const Eigen::Matrix3d R = euler_to_matrix(zxy, in);
  const double other[3] = {0.3 + M_PI, M_PI - 1.2, -0.4 + M_PI};
  EXPECT_LT((euler_to_matrix(zxy, other) - R).cwiseAbs().maxCoeff(), 1e-12);
  double u[3], n[3];
  matrix_to_euler_unwrapped(zxy, R, other, u);
  matrix_to_euler_near(zxy, R, other, n);
  for (int i = 0; i < 3; ++i) {
    // (the previous first and last angles are exactly pi away: either 2 pi shift is as near)
    EXPECT_NEAR(std::remainder(u[i] - in[i], 2 * M_PI), 0.0, 1e-9);
    EXPECT_NEAR(n[i], other[i], 1e-9);
  }
}

TEST(Rotation, RotationVectorsNearPiAndTiny) {
  for (const auto& c : fixture()["rotvecs"]) {
    SCOPED_TRACE(c.dump());
    const Eigen::Vector3d rv = vec_of(c["rotvec"]);
    const Eigen::Matrix3d want = matrix_of(c["matrix"]);
    EXPECT_LT((expmap_to_matrix(rv) - want).cwiseAbs().maxCoeff(), 1e-12);
    expect_same_rotvec(matrix_to_expmap(want), rv, rv.norm() > 3.14 ? 1e-7 : 1e-12);
    const Eigen::Quaterniond q = expmap_to_quaternion(rv);
    expect_same_rotvec(quaternion_to_expmap(q), rv, 1e-12);
    const Eigen::Vector3f rvf = rv.cast<float>();
    EXPECT_LT((expmap_to_matrix(rvf).cast<double>() - want).cwiseAbs().maxCoeff(), 1e-6);
  }
}

TEST(Rotation, ContinuousExpmapAcrossPi) {
  // A rotation about a fixed axis through 3 pi: plain logs jump at pi, continuous ones do not.
  const Eigen::Vector3d axis = Eigen::Vector3d(1, -2, 0.5).normalized();
  Eigen::Vector3d prev = Eigen::Vector3d::Zero();
  int jumps = 0;
  for (int i = 0; i <= 300; ++i) {
    const double angle = 3 * M_PI * i / 300.0;
    const Eigen::Matrix3d R = expmap_to_matrix(Eigen::Vector3d(axis * angle));
    const Eigen::Vector3d raw = matrix_to_expmap(R);
    EXPECT_LE(raw.norm(), M_PI + 1e-12);
    const Eigen::Vector3d r = nearest_equivalent_expmap(raw, prev);
    if (i > 0 && (raw - matrix_to_expmap(expmap_to_matrix(prev))).norm() > 1) ++jumps;
    EXPECT_LT((r - axis * angle).norm(), 1e-9) << i;
    EXPECT_LT((expmap_to_matrix(r) - R).cwiseAbs().maxCoeff(), 1e-12);
    prev = r;
  }
  EXPECT_GE(jumps, 1);  // the raw logs do jump, so the test exercises the correction
  // Identity after a long rotation keeps the previous axis (2 pi * k).
  const Eigen::Vector3d r = nearest_equivalent_expmap<double>(Eigen::Vector3d::Zero(), Eigen::Vector3d(axis * 6.2));
  EXPECT_LT((r - axis * 2 * M_PI).norm(), 1e-12);
}

TEST(Rotation, MartinezTestVector) {
  // Martinez's data_utils: r = (0.1, -0.2, 0.3) -> rotmat2euler = (-0.129826, 0.181535, -0.313083).
  // His expmap2rotmat is plain Rodrigues (our expmap_to_matrix); his rotmat2euler returns
  // E2 = -asin(R02), E1 = atan2(R12, R22), E3 = atan2(R01, R00), which is minus our intrinsic XYZ
  // angles: R = Rx(-E1) Ry(-E2) Rz(-E3), i.e. the XYZ Euler angles of R's transpose (inverse)
  // taken extrinsically.
  const Eigen::Matrix3d R = expmap_to_matrix(Eigen::Vector3d(0.1, -0.2, 0.3));
  double xyz[3];
  matrix_to_euler(AxisOrder::parse("XYZ"), R, xyz);
  EXPECT_NEAR(-xyz[0], -0.129826, 1e-6);
  EXPECT_NEAR(-xyz[1], 0.181535, 1e-6);
  EXPECT_NEAR(-xyz[2], -0.313083, 1e-6);
  // His formula written out, on our matrix.
  const double E2 = -std::asin(R(0, 2));
  const double E1 = std::atan2(R(1, 2) / std::cos(E2), R(2, 2) / std::cos(E2));
  const double E3 = std::atan2(R(0, 1) / std::cos(E2), R(0, 0) / std::cos(E2));
  EXPECT_NEAR(E1, -0.129826, 1e-6);
  EXPECT_NEAR(E2, 0.181535, 1e-6);
  EXPECT_NEAR(E3, -0.313083, 1e-6);
  // The library function used for his Euler-angle error.
  const Eigen::Vector3d m = martinez_euler_from_expmap(Eigen::Vector3d(0.1, -0.2, 0.3));
  EXPECT_NEAR(m[0], -0.129826, 1e-6);
  EXPECT_NEAR(m[1], 0.181535, 1e-6);
  EXPECT_NEAR(m[2], -0.313083, 1e-6);
  for (const auto& c : fixture()["cases"]) {  // equals minus our XYZ angles away from gimbal lock
    const Eigen::Vector3d rv = vec_of(c["rotvec"]);
    double xyz_c[3];
    matrix_to_euler(AxisOrder::parse("XYZ"), expmap_to_matrix(rv), xyz_c);
    if (std::fabs(std::fabs(xyz_c[1]) - M_PI / 2) < 1e-3) continue;
    const Eigen::Vector3d e = martinez_euler_from_expmap(rv);
    for (int i = 0; i < 3; ++i) EXPECT_NEAR(e[i], -xyz_c[i], 1e-9) << c.dump();
  }
  // Our ZYX extrinsic reading of R^T gives the same: R^T = Rz(E3) Ry(E2) Rx(E1).
  const double e[3] = {E3, E2, E1};
  EXPECT_LT((euler_to_matrix(AxisOrder::parse("ZYX"), e) - R.transpose()).cwiseAbs().maxCoeff(), 1e-12);
}

TEST(Rotation, AxisOrderParsingAndLayout) {
  EXPECT_EQ(AxisOrder::parse("zxy").to_string(), "ZXY");
  EXPECT_EQ(AxisOrder::parse("").size, 0);
  EXPECT_THROW(AxisOrder::parse("XX"), ConfigError);
  EXPECT_THROW(AxisOrder::parse("XYW"), ConfigError);
  EXPECT_THROW(AxisOrder::parse("XYZX"), ConfigError);
  Joint j;
  j.channels = {Channel::kYrotation, Channel::kZposition, Channel::kXrotation, Channel::kXposition};
  const JointChannelLayout l = JointChannelLayout::of_joint(j);
  EXPECT_EQ(l.order.to_string(), "YX");
  EXPECT_EQ(l.rotation_column[0], 0);
  EXPECT_EQ(l.rotation_column[1], 2);
  EXPECT_EQ(l.position_column[0], 3);
  EXPECT_EQ(l.position_column[1], -1);
  EXPECT_EQ(l.position_column[2], 1);
  EXPECT_TRUE(l.has_position());
  // No rotation channels: identity.
  EXPECT_EQ(euler_to_matrix<double>(AxisOrder::parse(""), nullptr), Eigen::Matrix3d::Identity());
}

}  // namespace
}  // namespace gesturegru::motion
