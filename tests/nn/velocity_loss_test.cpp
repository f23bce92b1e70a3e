// The velocity term of the loss (loss.h): value, accumulated gradient (finite differences in
// double, as the other gradient checks), and shape errors.
#include "grad_check.h"

#include "gesturegru/nn/loss.h"
#include "gesturegru/util/error.h"
#include "gesturegru/util/rng.h"

#include <gtest/gtest.h>

#include <cmath>

namespace gesturegru::nn {
namespace {

Matrix<double> random(Rng& rng, int rows, int cols) {
  Matrix<double> m(rows, cols);
  for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = rng.uniform(-1, 1);
  return m;
}

TEST(VelocityLoss, ValueOnAHandExample) {
  // One window of 3 frames, 1 column: prediction 0, 1, 3 (differences 1, 2); target 0, 0, 0.
  Matrix<double> p(3, 1), t = Matrix<double>::Zero(3, 1);
  p << 0, 1, 3;
  EXPECT_NEAR(velocity_loss(p, t, 3, 1.0, static_cast<Matrix<double>*>(nullptr)), (1.0 + 4.0) / 2.0, 1e-12);
  // A constant offset does not move the differences.
  EXPECT_NEAR(velocity_loss(Matrix<double>(p.array() + 5.0), p, 3, 1.0, static_cast<Matrix<double>*>(nullptr)), 0.0,
              1e-12);
}

// A windowed loss term `term(p, t, steps, weight, d_p)` that adds weight * dL/dp to d_p: its part
// of an already filled gradient against finite differences of weight * L, on random windows.
template <class Term>
void expect_accumulated_gradient(Term term, unsigned seed, int windows, int steps, int D) {
  Rng rng(seed);
  Matrix<double> p = random(rng, windows * steps, D);
  const Matrix<double> t = random(rng, windows * steps, D);
  const double weight = 0.7;
  const Matrix<double> start = random(rng, windows * steps, D);
  Matrix<double> grad = start;
  term(p, t, steps, weight, &grad);
  const Matrix<double> analytic = grad - start;  // the term's own part: it adds, never overwrites
  ASSERT_GT(analytic.norm(), 0.0);
  const auto checks = testing::check_gradients({{"prediction", p.data(), analytic.data(), p.size()}},
                                               [&] { return weight * term(p, t, steps, 1.0, nullptr); });
  ASSERT_EQ(checks.size(), 1u);
  EXPECT_LT(checks[0].relative_error, testing::kGradientTolerance) << "worst element " << checks[0].worst_element;
}

TEST(VelocityLoss, GradientAccumulatesAndMatchesFiniteDifferences) {
  expect_accumulated_gradient(
      [](const Matrix<double>& p, const Matrix<double>& t, int steps, double weight, Matrix<double>* d) {
        return velocity_loss(p, t, steps, weight, d);
      },
      5, 3, 4, 5);
}

TEST(VelocityLoss, WindowsDoNotReachAcrossEachOther) {
  // Two windows of 2 frames whose second window starts far from the first's end: no difference
  // across the boundary is counted.
  Matrix<double> p(4, 1), t(4, 1);
  p << 0, 1, 100, 101;
  t << 0, 1, -50, -49;
  EXPECT_NEAR(velocity_loss(p, t, 2, 1.0, static_cast<Matrix<double>*>(nullptr)), 0.0, 1e-12);
}

TEST(VelocityLoss, ShapeErrors) {
  Matrix<float> p(6, 2), t(6, 2), wrong(5, 2), grad(6, 3);
  p.setZero();
  t.setZero();
  EXPECT_THROW(velocity_loss(p, wrong, 3, 1.0f, static_cast<Matrix<float>*>(nullptr)), ConfigError);
  EXPECT_THROW(velocity_loss(p, t, 1, 1.0f, static_cast<Matrix<float>*>(nullptr)), ConfigError);
  EXPECT_THROW(velocity_loss(p, t, 4, 1.0f, static_cast<Matrix<float>*>(nullptr)), ConfigError);  // 6 % 4
  EXPECT_THROW(velocity_loss(p, t, 3, 1.0f, &grad), ConfigError);
}


// The motion-statistics term: the value on a hand example (a target moving twice as fast and
// changing direction twice as hard costs 2 ln(2)^2 per column whatever the frames), jitter
// costing through the acceleration half, the accumulated gradient against finite differences,
// and shape errors.
TEST(MotionStatisticsLoss, ValueIsTheSquaredLogRatiosOfMeanSpeedAndAcceleration) {
  Eigen::Matrix<double, 4, Eigen::Dynamic> statistics;
  auto loss = [&](const Matrix<double>& p, const Matrix<double>& t) {
    return motion_statistics_loss(p, t, 3, 1.0, static_cast<Matrix<double>*>(nullptr), statistics);
  };
  // Two windows of 3 frames, 2 columns; the target is the prediction scaled by -2 plus offsets.
  Matrix<double> p(6, 2);
  p << 0, 0,   1, 2,   3, 3,     5, 1,   6, 4,   8, 5;
  Matrix<double> t = -2.0 * p;
  t.col(0).array() += 7.0;
  const double expected = 2 * std::log(2.0) * std::log(2.0);  // speed and acceleration, per column
  EXPECT_NEAR(loss(p, t), expected, 1e-4);
  EXPECT_NEAR(loss(t, t), 0.0, 1e-12);
  // A still prediction against a moving target is far off (the term cannot be met by standing still).
  EXPECT_GT(loss(Matrix<double>::Zero(6, 2), t), 10.0);
  // Jitter at the recording's mean speed: every frame alternating +-1 around the target's smooth
  // ramp of speed 1: the speeds agree, the accelerations do not.
  Matrix<double> ramp(6, 1), jitter(6, 1);
  ramp << 0, 1, 2, 0, 1, 2;
  jitter << 0, 1, 0, 0, 1, 0;
  EXPECT_GT(loss(jitter, ramp), 1.0);
}

TEST(MotionStatisticsLoss, GradientAccumulatesAndMatchesFiniteDifferences) {
  Eigen::Matrix<double, 4, Eigen::Dynamic> statistics;
  expect_accumulated_gradient(
      [&](const Matrix<double>& p, const Matrix<double>& t, int steps, double weight, Matrix<double>* d) {
        return motion_statistics_loss(p, t, steps, weight, d, statistics);
      },
      6, 3, 5, 4);
}

TEST(MotionStatisticsLoss, ShapeErrors) {
  Eigen::Matrix<double, 4, Eigen::Dynamic> statistics;
  const Matrix<float> p = Matrix<float>::Zero(6, 2), wrong = Matrix<float>::Zero(6, 3);
  Matrix<float> grad = Matrix<float>::Zero(5, 2);
  auto value = [&](const Matrix<float>& a, const Matrix<float>& b, int steps, Matrix<float>* g) {
    return motion_statistics_loss(a, b, steps, 1.0f, g, statistics);
  };
  EXPECT_THROW(value(p, wrong, 3, nullptr), ConfigError);
  EXPECT_THROW(value(p, p, 2, nullptr), ConfigError);  // no acceleration in 2 frames
  EXPECT_THROW(value(p, p, 4, nullptr), ConfigError);  // 6 % 4
  EXPECT_THROW(value(p, p, 3, &grad), ConfigError);
}

}  // namespace
}  // namespace gesturegru::nn
