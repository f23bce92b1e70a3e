#include "gesturegru/metrics/statistics.h"

#include <algorithm>
#include <string>

#include "gesturegru/metrics/keys.h"
#include "gesturegru/util/error.h"

namespace gesturegru::metrics {

using nlohmann::json;

KinematicSeries kinematic_series(const Eigen::MatrixXd& positions, double fps) {
  if (positions.cols() % 3 != 0) {
    throw DataError("kinematics: " + std::to_string(positions.cols()) + " position columns are not x y z triples");
  }
  if (!(fps > 0)) throw ConfigError("kinematics: frame rate must be positive");
  const Eigen::Index J = positions.cols() / 3;
  auto difference = [fps](const Eigen::MatrixXd& x) -> Eigen::MatrixXd {
    if (x.rows() < 2) return Eigen::MatrixXd(0, x.cols());
    return (x.bottomRows(x.rows() - 1) - x.topRows(x.rows() - 1)) * fps;
  };
  auto magnitude = [J](const Eigen::MatrixXd& x) {
    Eigen::MatrixXd m(x.rows(), J);
    for (Eigen::Index j = 0; j < J; ++j) m.col(j) = x.middleCols(3 * j, 3).rowwise().norm();
    return m;
  };
  const Eigen::MatrixXd v = difference(positions);
  const Eigen::MatrixXd a = difference(v);
  const Eigen::MatrixXd jk = difference(a);
  return {magnitude(v), magnitude(a), magnitude(jk)};
}

std::size_t cyclic_partner(std::size_t i, std::size_t n) { return (i + 1) % n; }

Eigen::VectorXd mean_speed_per_frame(const KinematicSeries& k) {
  if (k.speed.cols() == 0) return Eigen::VectorXd::Zero(k.speed.rows());
  return k.speed.rowwise().mean();
}

json kinematics_json(const KinematicSeries& k) {
  return {{key::kMeanSpeed, json_number(k.speed.size() ? k.speed.mean() : 0.0)},
          {key::kMeanAcceleration, json_number(k.acceleration.size() ? k.acceleration.mean() : 0.0)},
          {key::kMeanJerk, json_number(k.jerk.size() ? k.jerk.mean() : 0.0)}};
}

void KinematicsPool::add(const KinematicSeries& k) {
  if (speed_sum.size() == 0) speed_sum = accel_sum = jerk_sum = Eigen::VectorXd::Zero(k.speed.cols());
  speed_sum += k.speed.colwise().sum().transpose();
  accel_sum += k.acceleration.colwise().sum().transpose();
  jerk_sum += k.jerk.colwise().sum().transpose();
  speed_n += static_cast<double>(k.speed.rows());
  accel_n += static_cast<double>(k.acceleration.rows());
  jerk_n += static_cast<double>(k.jerk.rows());
  speeds.insert(speeds.end(), k.speed.data(), k.speed.data() + k.speed.size());
}

namespace {
Eigen::VectorXd mean_of(const Eigen::VectorXd& sum, double n) { return n > 0 ? Eigen::VectorXd(sum / n) : sum; }
double mean_or_zero(const Eigen::VectorXd& v) { return v.size() ? v.mean() : 0.0; }
}  // namespace

Eigen::VectorXd KinematicsPool::mean_speed() const { return mean_of(speed_sum, speed_n); }
Eigen::VectorXd KinematicsPool::mean_acceleration() const { return mean_of(accel_sum, accel_n); }
Eigen::VectorXd KinematicsPool::mean_jerk() const { return mean_of(jerk_sum, jerk_n); }

json KinematicsPool::to_json() const {
  return {{key::kMeanSpeed, json_number(mean_or_zero(mean_speed()))},
          {key::kMeanAcceleration, json_number(mean_or_zero(mean_acceleration()))},
          {key::kMeanJerk, json_number(mean_or_zero(mean_jerk()))},
          {key::kEnergySpeedCorrelation, json_number(correlation.value())},
          {key::kBestLagCorrelation, json_number(best_correlation.value())},
          {key::kBestLagSeconds, json_number(best_lag.value())}};
}

Eigen::VectorXd column_means(const Eigen::MatrixXd& series) {
  if (series.rows() == 0) return Eigen::VectorXd::Zero(series.cols());
  return series.colwise().mean().transpose();
}

std::vector<double> histogram_with_overflow(const Eigen::VectorXd& values, const std::vector<double>& edges) {
  if (edges.size() < 2) throw ConfigError("histogram: needs at least two bin edges");
  const std::size_t bins = edges.size() - 1;
  std::vector<double> counts(bins + 1, 0.0);
  for (Eigen::Index i = 0; i < values.size(); ++i) {
    const double x = values[i];
    if (!std::isfinite(x)) continue;
    if (x >= edges.back()) {
      counts[bins] += 1;
      continue;
    }
    // First edge greater than x; bin = its index - 1 (values below edges[0] into bin 0).
    const auto it = std::upper_bound(edges.begin(), edges.end(), x);
    const std::size_t bin = it == edges.begin() ? 0 : static_cast<std::size_t>(it - edges.begin()) - 1;
    counts[std::min(bin, bins - 1)] += 1;
  }
  return counts;
}

double hellinger_distance(const std::vector<double>& p, const std::vector<double>& q) {
  if (p.size() != q.size()) {
    throw DataError("Hellinger distance: histograms have " + std::to_string(p.size()) + " and " +
                    std::to_string(q.size()) + " bins");
  }
  double sp = 0, sq = 0;
  for (std::size_t i = 0; i < p.size(); ++i) {
    sp += p[i];
    sq += q[i];
  }
  if (!(sp > 0) || !(sq > 0)) throw DataError("Hellinger distance: empty histogram");
  double bc = 0;  // Bhattacharyya coefficient
  for (std::size_t i = 0; i < p.size(); ++i) bc += std::sqrt((p[i] / sp) * (q[i] / sq));
  return std::sqrt(std::max(0.0, 1.0 - bc));
}

double pearson_correlation(const Eigen::VectorXd& x, const Eigen::VectorXd& y) {
  if (x.size() != y.size()) {
    throw DataError("correlation: series of " + std::to_string(x.size()) + " and " + std::to_string(y.size()) +
                    " values");
  }
  if (x.size() < 2) return std::numeric_limits<double>::quiet_NaN();
  const Eigen::ArrayXd dx = x.array() - x.mean(), dy = y.array() - y.mean();
  const double sxx = (dx * dx).sum(), syy = (dy * dy).sum();
  if (!(sxx > 0) || !(syy > 0)) return std::numeric_limits<double>::quiet_NaN();
  return (dx * dy).sum() / std::sqrt(sxx * syy);
}

}  // namespace gesturegru::metrics
