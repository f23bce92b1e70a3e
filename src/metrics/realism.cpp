#include "gesturegru/metrics/realism.h"

#include <utility>

#include <algorithm>
#include <cmath>

#include "gesturegru/motion/expmap_representation.h"
#include "gesturegru/motion/kinematics.h"
#include "gesturegru/metrics/keys.h"
#include "gesturegru/metrics/statistics.h"
#include "gesturegru/util/error.h"

namespace gesturegru::metrics {

using nlohmann::json;

namespace {

// Distances compare after rounding: a frame of the fitted takes is in range exactly, and a joint
// whose range is 0 (the root) stays in range up to this fraction of the skeleton's size.
constexpr double kRelativeTolerance = 1e-9;

double all_speeds_mean(const std::vector<const MotionTrace*>& traces) {
  double sum = 0, n = 0;
  for (const MotionTrace* t : traces) {
    sum += t->speed.sum();
    n += static_cast<double>(t->speed.size());
  }
  return n > 0 ? sum / n : 0.0;
}

std::vector<double> all_speeds(const std::vector<const MotionTrace*>& traces) {
  std::vector<double> out;
  for (const MotionTrace* t : traces) out.insert(out.end(), t->speed.data(), t->speed.data() + t->speed.size());
  return out;
}

}  // namespace

void RealismOptions::register_options(util::OptionRegistry<RealismOptions>& r) {
  using util::between;
  using R = RealismOptions;
  r.field(key::kRangeMargin, &R::range_margin, "in range: every joint within its training range widened by this share",
          between(0, 100));
  r.field(key::kSegmentSeconds, &R::segment_seconds, "in-range rate per segment of this length; the worst is reported",
          between(0.1, 1e6));
  r.field(key::kEnvelopeSeconds, &R::envelope_seconds, "speed envelope: joint-mean speed smoothed over this window",
          between(0, 60));
  r.field(key::kMaxLagSeconds, &R::max_lag_seconds, "energy-speed correlation searched over motion lags up to this",
          between(0, 10));
  r.field("histogram_bins", &R::histogram_bins, "speed histogram bins (plus one overflow bin)", between(1, 100000));
  r.field("histogram_quantile", &R::histogram_quantile,
          "speed histogram bins span [0, this quantile of the true speeds)", between(0.01, 1));
}

void RealismOptions::validate() const { util::check_options(*this); }

// ---- pose range ------------------------------------------------------------------------------

json PoseRange::to_json() const {
  json mean_rows = json::array();
  for (Eigen::Index j = 0; j < mean.rows(); ++j) mean_rows.push_back({mean(j, 0), mean(j, 1), mean(j, 2)});
  return {{"joints", joints},
          {"mean", mean_rows},
          {"range", std::vector<double>(range.data(), range.data() + range.size())},
          {"frames", frames}};
}

PoseRange PoseRange::from_json(const json& description, const std::string& source) {
  auto bad = [&](const std::string& what) -> DataError {
    return DataError(source + ": pose range: " + what);
  };
  if (!description.is_object()) throw bad("expected an object with joints, mean, range and frames");
  PoseRange out;
  try {
    out.joints = description.at("joints").get<std::vector<std::string>>();
    const json& mean = description.at("mean");
    const std::vector<double> range = description.at("range").get<std::vector<double>>();
    const std::size_t J = out.joints.size();
    if (!mean.is_array() || mean.size() != J || range.size() != J) {
      throw bad(std::to_string(J) + " joints but " + std::to_string(mean.size()) + " mean positions and " +
                std::to_string(range.size()) + " ranges");
    }
    out.mean.resize(static_cast<Eigen::Index>(J), 3);
    out.range.resize(static_cast<Eigen::Index>(J));
    for (std::size_t j = 0; j < J; ++j) {
      const std::vector<double> m = mean[j].get<std::vector<double>>();
      if (m.size() != 3) throw bad("mean position of joint " + std::to_string(j) + " has " + std::to_string(m.size()) + " values, expected 3");
      for (int k = 0; k < 3; ++k) out.mean(static_cast<Eigen::Index>(j), k) = m[static_cast<std::size_t>(k)];
      out.range[static_cast<Eigen::Index>(j)] = range[j];
      if (!std::isfinite(range[j]) || range[j] < 0 || !out.mean.row(static_cast<Eigen::Index>(j)).allFinite()) {
        throw bad("joint " + std::to_string(j) + " ('" + out.joints[j] + "'): expected finite values and a range >= 0");
      }
    }
    out.frames = description.at("frames").get<long long>();
  } catch (const json::exception& e) {
    throw bad(std::string("a field is missing or of the wrong type: ") + e.what());
  }
  return out;
}

Eigen::MatrixXd root_relative_positions(const motion::FrameMatrix& frames,
                                        const motion::MotionRepresentation& representation, double fps) {
  const auto* expmap = dynamic_cast<const motion::ExpmapRepresentation*>(&representation);
  if (!expmap) {
    throw DataError("realism: the " + representation.kind() + " representation has no skeleton for joint positions");
  }
  Eigen::MatrixXd positions = motion::world_joint_positions(expmap->decode(frames, fps));  // F x 3J
  const Eigen::Index J = positions.cols() / 3;
  // Joint 0 is the BVH root (parents come first).
  const Eigen::MatrixXd root = positions.leftCols(3);
  for (Eigen::Index j = 0; j < J; ++j) positions.middleCols(3 * j, 3) -= root;
  return positions;
}

std::optional<PoseRange> fit_pose_range(const std::vector<const motion::FrameMatrix*>& takes,
                                        const motion::MotionRepresentation& representation, double fps) {
  const auto* expmap = dynamic_cast<const motion::ExpmapRepresentation*>(&representation);
  if (!expmap) return std::nullopt;
  PoseRange out;
  for (const auto& joint : expmap->skeleton().joints) out.joints.push_back(joint.name);
  const auto J = static_cast<Eigen::Index>(out.joints.size());
  out.mean = Eigen::MatrixXd::Zero(J, 3);
  out.range = Eigen::VectorXd::Zero(J);
  // Two passes (the mean needs every frame before any distance can be taken), one take's positions
  // at a time, computed again for the second pass: hours of motion would not fit in memory as
  // positions at once.
  for (const motion::FrameMatrix* t : takes) {
    const Eigen::MatrixXd p = root_relative_positions(*t, representation, fps);
    if (p.cols() != 3 * J) {
      throw DataError("pose range: positions have " + std::to_string(p.cols()) + " columns, expected 3 x " +
                      std::to_string(J) + " joints");
    }
    for (Eigen::Index j = 0; j < J; ++j) out.mean.row(j) += p.middleCols(3 * j, 3).colwise().sum();
    out.frames += p.rows();
  }
  if (out.frames == 0) throw DataError("pose range: the training takes have no frames");
  out.mean /= static_cast<double>(out.frames);
  for (const motion::FrameMatrix* t : takes) {
    const Eigen::MatrixXd p = root_relative_positions(*t, representation, fps);
    if (p.rows() == 0) continue;  // no distances (maxCoeff needs a row)
    for (Eigen::Index j = 0; j < J; ++j) {
      const double d = (p.middleCols(3 * j, 3).rowwise() - out.mean.row(j)).rowwise().norm().maxCoeff();
      out.range[j] = std::max(out.range[j], d);
    }
  }
  return out;
}

Eigen::VectorXd pose_limits(const PoseRange& range, double margin) {
  const double scale = range.mean.size() ? range.mean.cwiseAbs().maxCoeff() + range.range.maxCoeff() : 0.0;
  return (1.0 + margin) * range.range.array() + kRelativeTolerance * (1.0 + scale);
}

std::vector<unsigned char> in_range_frames(const Eigen::MatrixXd& positions, const PoseRange& range, double margin) {
  const Eigen::Index J = range.num_joints();
  if (positions.cols() != 3 * J) {
    throw DataError("realism: motion has " + std::to_string(positions.cols() / 3) + " joints, the pose range " +
                    std::to_string(J) + " (a different skeleton?)");
  }
  const Eigen::VectorXd limit = pose_limits(range, margin);
  std::vector<unsigned char> out(static_cast<std::size_t>(positions.rows()), 1);
  for (Eigen::Index f = 0; f < positions.rows(); ++f) {
    for (Eigen::Index j = 0; j < J; ++j) {
      const double d = (positions.block<1, 3>(f, 3 * j) - range.mean.row(j)).norm();
      // NaN positions are out of range.
      if (!(d <= limit[j])) {
        out[static_cast<std::size_t>(f)] = 0;
        break;
      }
    }
  }
  return out;
}

// ---- traces ----------------------------------------------------------------------------------

Eigen::VectorXd moving_average(const Eigen::VectorXd& values, int window) {
  const Eigen::Index n = values.size();
  if (window <= 1 || n == 0) return values;
  const Eigen::Index half = window / 2;
  // Prefix sums: out[i] = mean of values[max(0, i - half) .. min(n - 1, i + half)].
  Eigen::VectorXd prefix(n + 1);
  prefix[0] = 0;
  for (Eigen::Index i = 0; i < n; ++i) prefix[i + 1] = prefix[i] + values[i];
  Eigen::VectorXd out(n);
  for (Eigen::Index i = 0; i < n; ++i) {
    const Eigen::Index lo = std::max<Eigen::Index>(0, i - half), hi = std::min<Eigen::Index>(n - 1, i + half);
    out[i] = (prefix[hi + 1] - prefix[lo]) / static_cast<double>(hi - lo + 1);
  }
  return out;
}

MotionTrace trace_motion(const motion::FrameMatrix& frames, const motion::MotionRepresentation& representation,
                         double fps, const PoseRange* range, const RealismOptions& options) {
  return trace_positions(root_relative_positions(frames, representation, fps), fps, range, options);
}

MotionTrace trace_positions(Eigen::MatrixXd positions, double fps, const PoseRange* range,
                            const RealismOptions& options) {
  MotionTrace t;
  t.fps = fps;
  t.positions = std::move(positions);
  options.validate();
  if (range) t.in_range = in_range_frames(t.positions, *range, options.range_margin);
  t.speed = kinematic_series(t.positions, fps).speed;
  t.mean_speed = t.speed.cols() > 0 ? Eigen::VectorXd(t.speed.rowwise().mean()) : Eigen::VectorXd::Zero(t.speed.rows());
  // An odd window of about envelope_seconds.
  const int window = 2 * static_cast<int>(std::lround(options.envelope_seconds * fps / 2)) + 1;
  t.envelope = moving_average(t.mean_speed, window);
  return t;
}

int segment_frames(double segment_seconds, double fps) {
  return std::max(1, static_cast<int>(std::lround(segment_seconds * fps)));
}

std::vector<double> segment_rates(const std::vector<unsigned char>& in_range, int frames_per_segment) {
  const int n = static_cast<int>(in_range.size()), s = std::max(1, frames_per_segment);
  std::vector<int> bounds;  // segment starts, then n
  for (int start = 0; start < n; start += s) bounds.push_back(start);
  if (bounds.size() > 1 && n - bounds.back() < (s + 1) / 2) bounds.pop_back();  // short remainder joins
  bounds.push_back(n);
  std::vector<double> rates;
  for (std::size_t i = 0; i + 1 < bounds.size(); ++i) {
    int inside = 0;
    for (int f = bounds[i]; f < bounds[i + 1]; ++f) inside += in_range[static_cast<std::size_t>(f)];
    rates.push_back(static_cast<double>(inside) / (bounds[i + 1] - bounds[i]));
  }
  return rates;
}

LagCorrelation lag_correlation(const Eigen::VectorXd& energy, const Eigen::VectorXd& speed, int max_lag) {
  LagCorrelation out;
  const Eigen::Index n = std::min(energy.size(), speed.size());
  for (int lag = 0; lag <= max_lag && lag < n - 1; ++lag) {
    const Eigen::Index m = n - lag;
    const double r = pearson_correlation(energy.head(m), speed.segment(lag, m));
    if (lag == 0) out.at_zero = r;
    if (std::isfinite(r) && (!std::isfinite(out.best) || r > out.best)) {
      out.best = r;
      out.best_lag = lag;
    }
  }
  return out;
}

Eigen::VectorXd speech_energy(const audio::FeatureMatrix& features) {
  if (features.cols() == 0) return Eigen::VectorXd::Zero(features.rows());
  return features.cast<double>().rowwise().mean();
}

std::vector<double> histogram_edges(std::vector<double> reference, int bins, double quantile) {
  if (bins <= 0) throw ConfigError("histogram: expected a positive bin count, got " + std::to_string(bins));
  double top = 0;
  if (!reference.empty()) {
    std::sort(reference.begin(), reference.end());
    const double pos = quantile * static_cast<double>(reference.size() - 1);
    const auto lo = static_cast<std::size_t>(std::floor(pos));
    const std::size_t hi = std::min(lo + 1, reference.size() - 1);
    top = reference[lo] + (pos - static_cast<double>(lo)) * (reference[hi] - reference[lo]);
  }
  const double upper = top > 0 ? top : 1.0;
  std::vector<double> edges;
  for (int b = 0; b <= bins; ++b) edges.push_back(upper * b / bins);
  return edges;
}

SpeedHistograms speed_histograms(const std::vector<double>& truth_speeds, const std::vector<double>& speeds,
                                 const RealismOptions& options) {
  SpeedHistograms h;
  h.edges = histogram_edges(truth_speeds, options.histogram_bins, options.histogram_quantile);
  auto count = [&](const std::vector<double>& v) {
    return histogram_with_overflow(Eigen::Map<const Eigen::VectorXd>(v.data(), static_cast<Eigen::Index>(v.size())),
                                   h.edges);
  };
  h.truth = count(truth_speeds);
  h.motion = count(speeds);
  if (!truth_speeds.empty() && !speeds.empty()) h.hellinger = hellinger_distance(h.truth, h.motion);
  return h;
}

// ---- numbers ---------------------------------------------------------------------------------

RealismNumbers measure_realism(const MotionTrace& motion, const RealismOptions& options, const Eigen::VectorXd* energy,
                               const MotionTrace* truth) {
  return pool_realism({&motion}, options, {energy}, {truth});
}

RealismNumbers pool_realism(const std::vector<const MotionTrace*>& motions, const RealismOptions& options,
                            const std::vector<const Eigen::VectorXd*>& energies,
                            const std::vector<const MotionTrace*>& truths) {
  options.validate();
  for (const auto& [count, what] : {std::pair(energies.size(), "energies"), std::pair(truths.size(), "truths")}) {
    if (count != 0 && count != motions.size()) {
      throw RuntimeFailure("pool_realism: " + std::to_string(count) + " " + what + " for " +
                           std::to_string(motions.size()) + " takes");
    }
  }
  RealismNumbers out;
  const int max_lag = motions.empty() ? 0 : options.max_lag_frames(motions[0]->fps);
  long long inside = 0;
  bool ranged = !motions.empty();
  WeightedMean corr0, corr_best, lag_best, envelope;
  std::vector<const MotionTrace*> paired_motions, paired_truths;
  for (std::size_t i = 0; i < motions.size(); ++i) {
    const MotionTrace& m = *motions[i];
    out.fps = m.fps;
    out.frames += m.frames();
    if (m.in_range.empty() && m.frames() > 0) ranged = false;
    for (unsigned char v : m.in_range) inside += v;
    if (!m.in_range.empty()) {
      const std::vector<double> rates = segment_rates(m.in_range, segment_frames(options.segment_seconds, m.fps));
      if (motions.size() == 1) out.segment_rates = rates;
      for (std::size_t s = 0; s < rates.size(); ++s) {
        // Ties go to the later segment (drift grows with time); also taken while worst is NaN.
        if (!(rates[s] > out.worst_segment_rate)) {
          out.worst_segment_rate = rates[s];
          out.worst_segment = static_cast<int>(s);
          out.worst_segment_take = static_cast<int>(i);
          out.worst_segment_start_seconds = s * segment_frames(options.segment_seconds, m.fps) / m.fps;
        }
      }
    }
    const double w = static_cast<double>(m.frames());
    if (!energies.empty() && energies[i]) {
      const LagCorrelation c = lag_correlation(*energies[i], m.mean_speed, max_lag);
      corr0.add(c.at_zero, w);
      corr_best.add(c.best, w);
      if (std::isfinite(c.best)) lag_best.add(c.best_lag / m.fps, w);
    }
    if (!truths.empty() && truths[i]) {
      const MotionTrace& t = *truths[i];
      if (t.envelope.size() != m.envelope.size()) {
        throw DataError("realism: the motion has " + std::to_string(m.frames()) + " frames, the truth " +
                        std::to_string(t.frames()));
      }
      envelope.add(pearson_correlation(m.envelope, t.envelope), w);
      paired_motions.push_back(&m);
      paired_truths.push_back(&t);
    }
  }
  if (ranged && out.frames > 0) out.in_range_rate = static_cast<double>(inside) / static_cast<double>(out.frames);
  out.mean_speed = all_speeds_mean(motions);
  out.energy_speed_correlation = corr0.value();
  out.best_lag_correlation = corr_best.value();
  out.best_lag_seconds = lag_best.value();
  if (!paired_truths.empty()) {
    const double truth_speed = all_speeds_mean(paired_truths);
    out.speed_ratio = truth_speed > 0 ? all_speeds_mean(paired_motions) / truth_speed : kNaN;
    out.speed_hellinger = speed_histograms(all_speeds(paired_truths), all_speeds(paired_motions), options).hellinger;
    out.envelope_correlation = envelope.value();
  }
  return out;
}

json realism_json(const RealismNumbers& n, const RealismOptions& options, const std::vector<std::string>& take_names) {
  json worst = nullptr;
  if (n.worst_segment >= 0) {
    worst = {{key::kIndex, n.worst_segment},
             {key::kStartSeconds, n.worst_segment_start_seconds},
             {key::kSeconds, options.segment_seconds},
             {key::kInRangeRate, json_number(n.worst_segment_rate)}};
    if (!take_names.empty() && n.worst_segment_take >= 0 &&
        static_cast<std::size_t>(n.worst_segment_take) < take_names.size()) {
      worst[key::kTake] = take_names[static_cast<std::size_t>(n.worst_segment_take)];
    }
  }
  json out = {{key::kFrames, n.frames},
              {key::kInRangeRate, json_number(n.in_range_rate)},
              {key::kWorstSegment, worst},
              {key::kMeanSpeed, json_number(n.mean_speed)},
              {key::kSpeedRatio, json_number(n.speed_ratio)},
              {key::kSpeedHellinger, json_number(n.speed_hellinger)},
              {key::kEnergySpeedCorrelation, json_number(n.energy_speed_correlation)},
              {key::kBestLagCorrelation, json_number(n.best_lag_correlation)},
              {key::kBestLagSeconds, json_number(n.best_lag_seconds)},
              {key::kEnvelopeCorrelation, json_number(n.envelope_correlation)}};
  if (take_names.empty()) {
    json segments = json::array();
    for (double r : n.segment_rates) segments.push_back(json_number(r));
    out[key::kSegments] = segments;
  }
  return out;
}

}  // namespace gesturegru::metrics
