#include "gesturegru/audio/onset.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace gesturegru::audio {

void OnsetOptions::register_options(util::OptionRegistry<OnsetOptions>& r) {
  using util::between;
  using O = OnsetOptions;
  r.field("pre_max_seconds", &O::pre_max_seconds, "onset: the largest strength since this long before", between(0, 10));
  r.field("post_max_seconds", &O::post_max_seconds, "onset: the largest strength until this long after (+1 frame)",
          between(0, 10));
  r.field("pre_avg_seconds", &O::pre_avg_seconds, "onset: above the mean strength over this long before",
          between(0, 10));
  r.field("post_avg_seconds", &O::post_avg_seconds, "onset: above the mean strength over this long after (+1 frame)",
          between(0, 10));
  r.field("delta", &O::delta, "onset: above that mean by this much (strength normalised to [0, 1])", between(0, 1));
  r.field("wait_seconds", &O::wait_seconds, "onset: minimum gap after the previous onset", between(0, 10));
  r.field("range_db", &O::range_db, "onset: features floored this many dB below their maximum", util::above(0));
}

void OnsetOptions::validate() const { util::check_options(*this); }

PeakWindows peak_windows(const OnsetOptions& options, double fps) {
  // floor(seconds * fps) with a margin for products such as 0.1 * 50 = 5.000000000000001.
  auto frames = [fps](double seconds) { return static_cast<int>(std::floor(seconds * fps + 1e-9)); };
  PeakWindows w;
  w.pre_max = frames(options.pre_max_seconds);
  w.post_max = frames(options.post_max_seconds) + 1;
  w.pre_avg = frames(options.pre_avg_seconds);
  w.post_avg = frames(options.post_avg_seconds) + 1;
  w.wait = frames(options.wait_seconds);
  w.delta = options.delta;
  return w;
}

Eigen::VectorXd onset_strength(const FeatureMatrix& logmel, double power, double range_db) {
  const Eigen::Index T = logmel.rows(), B = logmel.cols();
  Eigen::VectorXd o = Eigen::VectorXd::Zero(T);
  if (T == 0 || B == 0) return o;
  const double to_db = 20.0 / (power * std::log(10.0));
  const double floor_db = static_cast<double>(logmel.maxCoeff()) * to_db - range_db;
  auto db = [&](Eigen::Index t, Eigen::Index b) { return std::max(static_cast<double>(logmel(t, b)) * to_db, floor_db); };
  for (Eigen::Index t = 1; t < T; ++t) {
    double sum = 0;
    for (Eigen::Index b = 0; b < B; ++b) sum += std::max(0.0, db(t, b) - db(t - 1, b));
    o[t] = sum / static_cast<double>(B);
  }
  return o;
}

std::vector<int> pick_peaks(const Eigen::VectorXd& x, const PeakWindows& w) {
  const int n = static_cast<int>(x.size());
  std::vector<int> peaks;
  long long last = std::numeric_limits<int>::min();
  // Running sums would drift; the windows are a few frames, so each is summed directly.
  for (int i = 0; i < n; ++i) {
    if (!(x[i] > 0)) continue;
    const int max_lo = std::max(0, i - w.pre_max), max_hi = std::min(n, i + w.post_max);
    bool is_max = true;
    for (int k = max_lo; k < max_hi && is_max; ++k) is_max = x[k] <= x[i];
    if (!is_max) continue;
    const int avg_lo = std::max(0, i - w.pre_avg), avg_hi = std::min(n, i + w.post_avg);
    double sum = 0;
    for (int k = avg_lo; k < avg_hi; ++k) sum += x[k];
    if (x[i] < sum / (avg_hi - avg_lo) + w.delta) continue;
    if (i > last + w.wait) {
      peaks.push_back(i);
      last = i;
    }
  }
  return peaks;
}

std::vector<int> onset_frames(const FeatureMatrix& logmel, double fps, double power, const OnsetOptions& options) {
  options.validate();
  Eigen::VectorXd o = onset_strength(logmel, power, options.range_db);
  if (o.size() == 0) return {};
  o.array() -= o.minCoeff();
  const double top = o.maxCoeff();
  if (!(top > 0)) return {};
  o /= top;
  return pick_peaks(o, peak_windows(options, fps));
}

std::vector<double> onset_times(const FeatureMatrix& logmel, double fps, double power, const OnsetOptions& options) {
  std::vector<double> out;
  for (int f : onset_frames(logmel, fps, power, options)) out.push_back(f / fps);
  return out;
}

}  // namespace gesturegru::audio
