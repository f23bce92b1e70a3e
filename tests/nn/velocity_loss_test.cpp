// The velocity term of the loss (loss.h): value, accumulated gradient (finite differences in
// double, as the other gradient checks), and shape errors.
#include "grad_check.h"

#include "gesturegru/nn/loss.h"
#include "gesturegru/util/error.h"
#include "gesturegru/util/rng.h"

#include <gtest/gtest.h>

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

TEST(VelocityLoss, GradientAccumulatesAndMatchesFiniteDifferences) {
  Rng rng(5);
  const int windows = 3, steps = 4, D = 5;
  Matrix<double> p = random(rng, windows * steps, D);
  const Matrix<double> t = random(rng, windows * steps, D);
  const double weight = 0.7;
  const Matrix<double> start = random(rng, windows * steps, D);
  Matrix<double> grad = start;
  velocity_loss(p, t, steps, weight, &grad);
  const Matrix<double> analytic = grad - start;  // the term's own part: it adds, never overwrites
  ASSERT_GT(analytic.norm(), 0.0);
  const auto checks = testing::check_gradients(
      {{"prediction", p.data(), analytic.data(), p.size()}},
      [&] { return weight * velocity_loss(p, t, steps, 1.0, static_cast<Matrix<double>*>(nullptr)); });
  ASSERT_EQ(checks.size(), 1u);
  EXPECT_LT(checks[0].relative_error, 1e-6) << "worst element " << checks[0].worst_element;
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

}  // namespace
}  // namespace gesturegru::nn
