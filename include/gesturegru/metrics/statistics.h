// Whole-take kinematics and the statistics the metrics are made of: speed, acceleration and jerk
// of joint positions, histograms, the Hellinger distance, Pearson correlation and frame-weighted
// pooling. Definitions: docs/evaluation.md.
#pragma once

#include <cmath>
#include <cstddef>
#include <limits>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

namespace gesturegru::metrics {

// The value of a measure that is undefined for its input (too few frames, no variance); JSON null.
inline constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// JSON has no NaN: non-finite numbers become null.
inline nlohmann::json json_number(double x) { return std::isfinite(x) ? nlohmann::json(x) : nlohmann::json(nullptr); }

// Frame-weighted mean of the finite values added (NaN when none): pools per-take numbers.
struct WeightedMean {
  double sum = 0, weight = 0;
  void add(double x, double w) {
    if (std::isfinite(x)) {
      sum += x * w;
      weight += w;
    }
  }
  double value() const { return weight > 0 ? sum / weight : std::numeric_limits<double>::quiet_NaN(); }
};

// The take paired with take i of n (n >= 1) in the cyclic pairings "take i with take i+1": the
// mismatched source of the gesture metrics, the other audio of speech dependence.
std::size_t cyclic_partner(std::size_t i, std::size_t n);

// Speed, acceleration and jerk magnitudes of points moving over F frames at `fps`.
struct KinematicSeries {
  // (F-1) x J, (F-2) x J, (F-3) x J; units per second, per second squared, per second cubed.
  Eigen::MatrixXd speed, acceleration, jerk;
};
// positions: F x 3J (x y z of joint 0, joint 1, ...), e.g. motion::world_joint_positions.
// Finite differences: v_t = (p_{t+1} - p_t) fps, a_t = (v_{t+1} - v_t) fps, j_t likewise.
KinematicSeries kinematic_series(const Eigen::MatrixXd& positions, double fps);

// Mean joint speed per frame transition (F-1 values; zeros without joints).
Eigen::VectorXd mean_speed_per_frame(const KinematicSeries& k);

// {"mean_speed", "mean_acceleration", "mean_jerk"} over frames and joints of one series.
nlohmann::json kinematics_json(const KinematicSeries& k);

// Kinematic series of several takes pooled: per-joint sums over every frame and every speed
// value (for the histogram), plus the frame-weighted energy-speed correlations.
struct KinematicsPool {
  Eigen::VectorXd speed_sum, accel_sum, jerk_sum;  // J, summed over frames of every take
  double speed_n = 0, accel_n = 0, jerk_n = 0;
  std::vector<double> speeds;                      // every (frame, joint) speed
  WeightedMean correlation, best_correlation, best_lag;

  void add(const KinematicSeries& k);
  // Per-joint means (J).
  Eigen::VectorXd mean_speed() const;
  Eigen::VectorXd mean_acceleration() const;
  Eigen::VectorXd mean_jerk() const;
  // kinematics_json of the pool plus "energy_speed_correlation", "best_lag_correlation",
  // "best_lag_seconds".
  nlohmann::json to_json() const;
};

// Column means (per joint) of a series; 0 for a series without rows.
Eigen::VectorXd column_means(const Eigen::MatrixXd& series);

// Histogram of `values` over [edges[0], edges.back()) in edges.size() - 1 bins plus one overflow
// bin for values >= edges.back() (values below edges[0] go into the first bin). Counts.
std::vector<double> histogram_with_overflow(const Eigen::VectorXd& values, const std::vector<double>& edges);
// Hellinger distance of two histograms (normalised here): sqrt(1 - sum_i sqrt(p_i q_i)); 0 for
// equal distributions, 1 for disjoint ones. DataError when sizes differ or a histogram is empty.
double hellinger_distance(const std::vector<double>& p, const std::vector<double>& q);

// Pearson correlation of x and y (same size); NaN when either is constant or shorter than 2.
double pearson_correlation(const Eigen::VectorXd& x, const Eigen::VectorXd& y);

}  // namespace gesturegru::metrics
