// The angle loss that the trainer and evaluate report (metrics::AngleLoss) against the PyTorch
// fixture tests/fixtures/nn/seq2seq_reference.json (make_fixture.py beside it): over every column
// with unit scales it is the paper's angle loss, mean over rows of ||p_row - t_row||_2.
#include "gesturegru/metrics/window_metrics.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <fstream>
#include <numeric>

#include "common/test_util.h"
#include "gesturegru/util/error.h"

namespace gesturegru::metrics {
namespace {

using M = nn::Matrix<double>;

M to_matrix(const nlohmann::json& j) {
  const int rows = j.at("shape")[0].get<int>(), cols = j.at("shape")[1].get<int>();
  const auto data = j.at("data").get<std::vector<double>>();
  EXPECT_EQ(data.size(), static_cast<size_t>(rows) * cols);
  return Eigen::Map<const M>(data.data(), rows, cols);
}

nlohmann::json fixture_cases() {
  const std::string path = testing::fixture_path("nn/seq2seq_reference.json");
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot open fixture " + path);
  return nlohmann::json::parse(in).at("cases");
}

TEST(AngleLoss, EveryColumnWithUnitScaleMatchesThePytorchFixture) {
  const nlohmann::json cases = fixture_cases();
  ASSERT_GE(cases.size(), 2u);
  for (const auto& c : cases) {
    SCOPED_TRACE(c.at("arrangement").get<std::string>());
    const M prediction = to_matrix(c.at("prediction")), target = to_matrix(c.at("target"));
    ASSERT_GT(prediction.rows(), 0);
    std::vector<int> columns(static_cast<std::size_t>(prediction.cols()));
    std::iota(columns.begin(), columns.end(), 0);
    const AngleLoss loss(columns, std::vector<double>(columns.size(), 1.0));
    const double expected = c.at("angle_loss").get<double>();
    ASSERT_GT(expected, 0.0);
    EXPECT_NEAR(loss(prediction, target), expected, 1e-9 * std::max(1.0, expected));
    // The float path the trainer takes agrees to float precision.
    const nn::Matrix<float> pf = prediction.cast<float>(), tf = target.cast<float>();
    EXPECT_NEAR(loss(pf, tf), expected, 1e-5 * std::max(1.0, expected));
  }
}

TEST(AngleLoss, ScalesTheChosenColumnsOnly) {
  const nlohmann::json c = fixture_cases().at(0);
  const M prediction = to_matrix(c.at("prediction")), target = to_matrix(c.at("target"));
  ASSERT_GE(prediction.cols(), 3);
  // Columns 0 and 2 in units of 0.5 and 3 (standard deviations): by hand.
  double total = 0;
  for (Eigen::Index r = 0; r < prediction.rows(); ++r) {
    const double a = (prediction(r, 0) - target(r, 0)) * 0.5, b = (prediction(r, 2) - target(r, 2)) * 3.0;
    total += std::sqrt(a * a + b * b);
  }
  const double expected = total / static_cast<double>(prediction.rows());
  ASSERT_GT(expected, 0.0);
  EXPECT_NEAR(AngleLoss({0, 2}, {0.5, 3.0})(prediction, target), expected, 1e-12);
  EXPECT_NE(AngleLoss({0, 2}, {1.0, 1.0})(prediction, target), expected);
  EXPECT_THROW(AngleLoss({0, 2}, {1.0}), ConfigError);
}

}  // namespace
}  // namespace gesturegru::metrics
