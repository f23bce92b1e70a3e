#include "gesturegru/metrics/gesture_metrics.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "gesturegru/metrics/gesture_statistics.h"
#include "gesturegru/metrics/keys.h"
#include "gesturegru/metrics/statistics.h"
#include "gesturegru/util/error.h"

namespace gesturegru::metrics {

using nlohmann::json;

void GestureMetricsOptions::register_options(util::OptionRegistry<GestureMetricsOptions>& r) {
  using util::above_to;
  using util::between;
  using O = GestureMetricsOptions;
  r.field(key::kFgdClipFrames, &O::fgd_clip_frames, "raw-pose FGD on clips of these frame counts (whole numbers >= 2)");
  r.field("clip_stride_share", &O::clip_stride_share, "FGD and diversity clips start every this share of their length",
          above_to(0, 1));
  r.field("max_clips", &O::max_clips, "at most this many clips per side (the stride grows beyond)", between(2, 1000000));
  r.field("beat_sigma_seconds", &O::beat_sigma_seconds, "beat consistency: sigma of exp(-d^2 / (2 sigma^2))",
          above_to(0, 10));
  r.field("beat_window_seconds", &O::beat_window_seconds,
          "motion beat: a joint speed below every speed within this long on either side", above_to(0, 10));
  r.field("beat_speed_threshold", &O::beat_speed_threshold,
          "motion beat: ... and at least this share of the joint's mean speed in the reference takes", between(0, 100));
  r.field("diversity_pairs", &O::diversity_pairs, "diversity: random clip pairs averaged", between(1, 10000000));
  r.field("diversity_seed", &O::diversity_seed, "diversity: seed of the pairs", util::at_least(0));
  r.field("diversity_clip_frames", &O::diversity_clip_frames, "diversity: clip length in frames", between(1, 100000));
}

void GestureMetricsOptions::validate() const {
  util::check_options(*this);
  (void)clip_frames();
}

std::vector<int> GestureMetricsOptions::clip_frames() const {
  std::vector<int> out;
  for (const auto& s : fgd_clip_frames) {
    std::size_t used = 0;
    long value = -1;
    try {
      value = std::stol(s, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used != s.size() || value < 2 || value > 100000) {
      throw ConfigError("config key 'evaluate.fgd_clip_frames': expected whole numbers in [2, 100000], got \"" + s +
                        "\"");
    }
    out.push_back(static_cast<int>(value));
  }
  if (out.empty()) throw ConfigError("config key 'evaluate.fgd_clip_frames': expected at least one clip length");
  return out;
}

Eigen::MatrixXd metric_clips(const TakePositions& takes, int frames, const GestureMetricsOptions& o, bool hold) {
  long long available = 0;
  for (const auto* t : takes) available += std::max<long long>(0, t->rows() - frames + 1);
  int stride = std::max(1, static_cast<int>(std::lround(o.clip_stride_share * frames)));
  if (available > 0) stride = static_cast<int>(std::max<long long>(stride, (available + o.max_clips - 1) / o.max_clips));
  Eigen::MatrixXd c = clip_features(takes, frames, stride);
  const Eigen::Index C = c.cols() / frames;
  for (Eigen::Index f = 1; hold && f < frames; ++f) c.middleCols(f * C, C) = c.leftCols(C);
  return c;
}

namespace {

double fgd(const Eigen::MatrixXd& truth, const Eigen::MatrixXd& other) {
  if (truth.rows() < 2 || other.rows() < 2) return kNaN;
  return frechet_distance_of_samples(truth, other);
}

// Mean central-difference speed of each joint over every frame of `takes` (J; zeros without frames).
Eigen::VectorXd mean_joint_speeds(const TakePositions& takes, Eigen::Index joints, double fps) {
  Eigen::VectorXd sum = Eigen::VectorXd::Zero(joints);
  double frames = 0;
  for (const auto* t : takes) {
    const Eigen::MatrixXd s = central_joint_speeds(*t, fps);  // F x J
    if (s.rows() == 0) continue;
    sum += s.colwise().sum().transpose();
    frames += static_cast<double>(s.rows());
  }
  return frames > 0 ? Eigen::VectorXd(sum / frames) : sum;
}

struct BeatScore {
  double onset_to_beat = kNaN, beat_to_onset = kNaN, beats = 0;  // beats: mean per scored joint
};

// Onsets (seconds) within the motion's span against the motion beats of each joint that moves in
// the reference (mean_speed > 0): onset -> beat averaged over those joints (0 for a joint without
// beats, as EMAGE), beat -> onset over the joints with beats.
BeatScore beat_score(const Eigen::MatrixXd& positions, const std::vector<double>& onsets, double fps,
                     const Eigen::VectorXd& mean_speed, const GestureMetricsOptions& o) {
  BeatScore s;
  if (positions.rows() < 3) return s;
  const Eigen::MatrixXd speed = central_joint_speeds(positions, fps);  // F x J
  const double end = (positions.rows() - 1) / fps;
  std::vector<double> heard;
  for (double t : onsets) {
    if (t <= end) heard.push_back(t);
  }
  const int order = std::max(1, static_cast<int>(std::lround(o.beat_window_seconds * fps)));
  double ob = 0, bo = 0;
  int scored = 0, with_beats = 0;
  std::vector<double> beats;
  for (Eigen::Index j = 0; j < speed.cols(); ++j) {
    if (!(mean_speed[j] > 0)) continue;
    ++scored;
    const double threshold = o.beat_speed_threshold * mean_speed[j];
    beats.clear();
    for (int t : speed_minima(speed.col(j), order, threshold)) beats.push_back(t / fps);
    s.beats += static_cast<double>(beats.size());
    if (beats.empty()) continue;
    ++with_beats;
    if (!heard.empty()) ob += beat_alignment(heard, beats, o.beat_sigma_seconds);
    bo += beat_alignment(beats, heard, o.beat_sigma_seconds);  // 0 without onsets
  }
  if (scored == 0) return s;
  s.beats /= scored;
  if (!heard.empty()) s.onset_to_beat = ob / scored;  // joints without beats add 0
  if (with_beats > 0) s.beat_to_onset = bo / with_beats;
  return s;
}

// GENEA's average acceleration and jerk: per take and joint the mean over frames of the second
// and third differences' magnitudes (times fps^2, fps^3), per joint the mean over takes.
json kinematics_of(const TakePositions& takes, const std::vector<std::string>& names, double fps) {
  const Eigen::Index J = takes.empty() ? 0 : takes.front()->cols() / 3;
  Eigen::VectorXd acc = Eigen::VectorXd::Zero(J), jerk = Eigen::VectorXd::Zero(J);
  int counted = 0;
  for (const auto* t : takes) {
    if (t->rows() < 4) continue;
    const KinematicSeries k = kinematic_series(*t, fps);
    acc += k.acceleration.colwise().mean().transpose();
    jerk += k.jerk.colwise().mean().transpose();
    ++counted;
  }
  json joints = json::array();
  for (Eigen::Index j = 0; j < J; ++j) {
    const std::string name = static_cast<std::size_t>(j) < names.size() ? names[static_cast<std::size_t>(j)]
                                                                         : "joint " + std::to_string(j);
    joints.push_back({{key::kName, name},
                      {key::kAcceleration, json_number(counted ? acc[j] / counted : kNaN)},
                      {key::kJerk, json_number(counted ? jerk[j] / counted : kNaN)}});
  }
  const bool any = counted > 0 && J > 0;
  return {{key::kMeanAcceleration, json_number(any ? acc.mean() / counted : kNaN)},
          {key::kMeanJerk, json_number(any ? jerk.mean() / counted : kNaN)},
          {key::kJoints, joints}};
}

json cca_json(const std::vector<std::pair<const Eigen::MatrixXd*, const Eigen::MatrixXd*>>& pairs,
              const std::vector<std::string>& names) {
  auto summary = [](const std::vector<double>& r) {
    double mean = 0;
    for (double x : r) mean += x;
    return json{{key::kFirst, json_number(r.empty() ? kNaN : r[0])},
                {key::kMean, json_number(r.empty() ? kNaN : mean / static_cast<double>(r.size()))},
                {key::kCount, r.size()}};
  };
  Eigen::Index rows = 0, cols = 0;
  for (const auto& [a, b] : pairs) {
    rows += std::min(a->rows(), b->rows());
    cols = a->cols();
  }
  // Each take centred on its own mean, so that the pooled correlations are those within takes
  // (the differences between takes' mean poses would otherwise correlate any two sources).
  // Centred via the first row, so that a constant column becomes exactly zero.
  auto centred = [](const Eigen::MatrixXd& m) -> Eigen::MatrixXd {
    if (m.rows() == 0) return m;
    const Eigen::MatrixXd d = m.rowwise() - m.row(0);
    return d.rowwise() - d.colwise().mean();
  };
  Eigen::MatrixXd x(rows, cols), y(rows, cols);  // all takes' paired frames, each take centred, N x 3J
  json takes = json::array();
  Eigen::Index r = 0;
  for (std::size_t i = 0; i < pairs.size(); ++i) {
    const Eigen::Index n = std::min(pairs[i].first->rows(), pairs[i].second->rows());
    x.middleRows(r, n) = centred(pairs[i].first->topRows(n));
    y.middleRows(r, n) = centred(pairs[i].second->topRows(n));
    r += n;
    json t = summary(canonical_correlations(pairs[i].first->topRows(n), pairs[i].second->topRows(n)));
    t[key::kName] = names[i];
    takes.push_back(t);
  }
  json out = summary(canonical_correlations(x, y));
  out[key::kTakes] = takes;
  return out;
}

void check_inputs(const GestureInputs& in) {
  const std::size_t n = in.truth.size();
  if (in.names.size() != n || in.onsets.size() != n) {
    throw DataError("gesture metrics: " + std::to_string(n) + " true takes but " + std::to_string(in.names.size()) +
                    " names and " + std::to_string(in.onsets.size()) + " onset lists");
  }
  for (const auto& [name, takes] : in.sources) {
    if (takes.size() != n) throw DataError("gesture metrics: source '" + name + "' has the wrong take count");
    for (std::size_t i = 0; i < n; ++i) {
      if (takes[i]->rows() != in.truth[i]->rows() || takes[i]->cols() != in.truth[i]->cols()) {
        throw DataError("gesture metrics: source '" + name + "', take '" + in.names[i] + "': " +
                        std::to_string(takes[i]->rows()) + " x " + std::to_string(takes[i]->cols()) +
                        " positions, the truth has " + std::to_string(in.truth[i]->rows()) + " x " +
                        std::to_string(in.truth[i]->cols()));
      }
    }
  }
  for (const auto* r : in.reference) {
    if (n > 0 && r->cols() != in.truth.front()->cols()) {
      throw DataError("gesture metrics: a reference take has " + std::to_string(r->cols()) +
                      " position columns, the truth " + std::to_string(in.truth.front()->cols()));
    }
  }
}

// What every source is measured against: the truth's FGD clips of each length and the mean joint
// speeds the beat threshold is relative to (the reference takes', EMAGE: the training data's).
class SourceScorer {
 public:
  SourceScorer(const GestureInputs& in, const GestureMetricsOptions& options)
      : in_(in), options_(options), lengths_(options.clip_frames()) {
    for (int L : lengths_) truth_clips_.push_back(metric_clips(in.truth, L, options));
    const Eigen::Index joints = in.truth.empty() ? 0 : in.truth.front()->cols() / 3;
    mean_speed_ = mean_joint_speeds(in.reference.empty() ? in.truth : in.reference, joints, in.fps);
  }
  const std::vector<int>& lengths() const { return lengths_; }

  // One source: `paired` (per take, the truth's frame count or the mismatched common length),
  // `pooled` for FGD, diversity and kinematics, `against` the truth paired with it (CCA); truth
  // itself has none. `hold`: clips of `pooled` with their first frame held (the zero-velocity source).
  json source_json(const TakePositions& paired, const TakePositions& pooled, const TakePositions* against,
                   bool hold) const {
    json s;
    json f = json::object();
    for (std::size_t k = 0; k < lengths_.size(); ++k) {
      f[std::to_string(lengths_[k])] =
          against ? json_number(fgd(truth_clips_[k], metric_clips(pooled, lengths_[k], options_, hold))) : json(nullptr);
    }
    s[key::kFgd] = f;
    s["beat_consistency"] = beat_consistency_json(paired);
    s[key::kDiversity] = json_number(pairwise_l1_diversity(metric_clips(pooled, options_.diversity_clip_frames, options_, hold),
                                                       options_.diversity_pairs,
                                                       static_cast<std::uint64_t>(options_.diversity_seed)));
    s[key::kL1Deviation] = json_number(l1_deviation(pooled));
    s[key::kKinematics] = kinematics_of(hold ? paired : pooled, in_.joint_names, in_.fps);
    if (against) {
      std::vector<std::pair<const Eigen::MatrixXd*, const Eigen::MatrixXd*>> pairs;
      for (std::size_t i = 0; i < paired.size(); ++i) pairs.emplace_back(paired[i], (*against)[i]);
      s[key::kCca] = cca_json(pairs, in_.names);
    } else {
      s[key::kCca] = nullptr;
    }
    return s;
  }

 private:
  // Beat consistency of each take with its own speech onsets: the directions frame-weighted,
  // beats per second over the takes' spans.
  json beat_consistency_json(const TakePositions& paired) const {
    WeightedMean ob, bo, beats;
    double seconds = 0;
    for (std::size_t i = 0; i < paired.size(); ++i) {
      const BeatScore b = beat_score(*paired[i], in_.onsets[i], in_.fps, mean_speed_, options_);
      const double w = static_cast<double>(paired[i]->rows());
      ob.add(b.onset_to_beat, w);
      bo.add(b.beat_to_onset, w);
      beats.add(b.beats, 1.0);
      seconds += std::max<double>(0, paired[i]->rows() - 1) / in_.fps;
    }
    return {{key::kOnsetToBeat, json_number(ob.value())},
            {key::kBeatToOnset, json_number(bo.value())},
            {key::kBeatsPerSecond, json_number(seconds > 0 ? beats.sum / seconds : kNaN)},
            {key::kJoints, (mean_speed_.array() > 0).count()}};
  }

  const GestureInputs& in_;
  const GestureMetricsOptions& options_;
  std::vector<int> lengths_;
  std::vector<Eigen::MatrixXd> truth_clips_;  // per clip length
  Eigen::VectorXd mean_speed_;                // J
};

// Zero velocity: each take's first true frame held over the take.
std::vector<Eigen::MatrixXd> held_first_frames(const TakePositions& truth) {
  std::vector<Eigen::MatrixXd> held;
  for (const auto* t : truth) held.push_back(t->topRows(std::min<Eigen::Index>(1, t->rows())).replicate(t->rows() ? t->rows() : 0, 1));
  return held;
}

// Mismatched: take i's speech and truth with the truth of its cyclic partner, over the common
// length; null for fewer than two takes.
json mismatched_json(const SourceScorer& scorer, const GestureInputs& in) {
  const std::size_t n = in.truth.size();
  if (n < 2) return nullptr;
  std::vector<Eigen::MatrixXd> shifted_truth, shifted_other;
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::MatrixXd& other = *in.truth[cyclic_partner(i, n)];
    const Eigen::Index common = std::min(other.rows(), in.truth[i]->rows());
    shifted_other.push_back(other.topRows(common));
    shifted_truth.push_back(in.truth[i]->topRows(common));
  }
  TakePositions other, truth_common;
  for (std::size_t i = 0; i < n; ++i) {
    other.push_back(&shifted_other[i]);
    truth_common.push_back(&shifted_truth[i]);
  }
  json m = scorer.source_json(other, in.reference.empty() ? other : in.reference, &truth_common, false);
  if (in.reference.empty()) {
    // The cyclic takes are the truth's own clips: FGD and diversity would only repeat the truth.
    for (auto& [k, v] : m[key::kFgd].items()) v = nullptr;
    m[key::kDiversity] = nullptr;
    m[key::kL1Deviation] = nullptr;
    m[key::kKinematics] = nullptr;
  }
  return m;
}

}  // namespace

json gesture_metrics_json(const GestureInputs& in, const GestureMetricsOptions& options) {
  options.validate();
  check_inputs(in);
  const std::size_t n = in.truth.size();
  const SourceScorer scorer(in, options);

  // Zero velocity: each take's first true frame held (beats, CCA, L1div); FGD and diversity hold
  // each clip's first true frame, the windowed baseline (a take-long hold is one point per take).
  const std::vector<Eigen::MatrixXd> held = held_first_frames(in.truth);
  TakePositions held_takes;
  for (const auto& h : held) held_takes.push_back(&h);

  json sources = json::object();
  sources[key::kTruth] = scorer.source_json(in.truth, in.truth, nullptr, false);
  for (const auto& [name, takes] : in.sources) sources[name] = scorer.source_json(takes, takes, &in.truth, false);
  sources[key::kZeroVelocity] = scorer.source_json(held_takes, in.truth, &in.truth, true);
  sources[key::kZeroVelocity][key::kL1Deviation] = json_number(l1_deviation(held_takes));
  sources[key::kMismatched] = mismatched_json(scorer, in);

  std::size_t onset_count = 0;
  double seconds = 0;
  for (std::size_t i = 0; i < n; ++i) {
    onset_count += in.onsets[i].size();
    seconds += static_cast<double>(in.truth[i]->rows()) / in.fps;
  }
  json options_used = util::options_to_json(options);
  options_used[key::kFgdClipFrames] = scorer.lengths();
  return {{key::kSkipped, nullptr},
          {key::kPositions, "root-relative joint positions (forward kinematics, world minus root)"},
          {key::kOptions, options_used},
          {key::kMismatchedPairing, n >= 2 ? json("beat consistency and CCA: take i with the truth of take i+1 (cyclic, common "
                                       "length); FGD, diversity and kinematics: the truth of the " +
                                       std::string(in.reference.empty() ? "other takes (none given)" : "training takes"))
                                : json(nullptr)},
          {key::kReferenceTakes, in.reference.size()},
          {key::kOnsets, {{key::kCount, onset_count}, {key::kPerSecond, json_number(seconds > 0 ? onset_count / seconds : kNaN)}}},
          {key::kSources, sources}};
}

}  // namespace gesturegru::metrics
