#include "gesturegru/train/evaluation.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <iomanip>
#include <limits>
#include <map>
#include <ostream>
#include <set>
#include <sstream>

#include "gesturegru/corpus/corpus.h"
#include "gesturegru/motion/kinematics.h"
#include "gesturegru/motion/rotation.h"
#include "gesturegru/nn/loss.h"
#include "gesturegru/util/rng.h"
#include "gesturegru/nn/tensor.h"
#include "gesturegru/train/predictor.h"
#include "gesturegru/train/realism.h"
#include "gesturegru/train/trained_model.h"
#include "gesturegru/util/atomic_file.h"
#include "gesturegru/util/error.h"

namespace gesturegru::train {

using nlohmann::json;
using Mat = nn::Matrix<float>;

namespace {

constexpr double kPi = 3.14159265358979323846;

std::string lowercase(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

// JSON has no NaN: non-finite numbers become null.
json number(double x) { return std::isfinite(x) ? json(x) : json(nullptr); }

// Model-dim columns of the angle loss, as the trainer chooses them: every kept column except an
// expmap representation's root position channels.
std::vector<int> angle_columns(const motion::MotionRepresentation& representation, const corpus::Normalizer& norm) {
  std::vector<int> columns;
  const auto& names = representation.column_names();
  for (int m = 0; m < norm.model_dim(); ++m) {
    const int full = norm.kept()[static_cast<std::size_t>(m)];
    if (representation.kind() == "expmap" &&
        lowercase(names[static_cast<std::size_t>(full)]).find("position") != std::string::npos) {
      continue;
    }
    columns.push_back(m);
  }
  return columns;
}

// The trainer's angle loss: mean over rows of the Euclidean norm of the error over the angle
// columns, in the representation's own units (normalised error times the column's std).
double angle_loss(const Mat& prediction, const Mat& target, const std::vector<int>& columns,
                  const corpus::Normalizer& norm) {
  double total = 0;
  for (Eigen::Index r = 0; r < prediction.rows(); ++r) {
    double sum = 0;
    for (int c : columns) {
      const double scale = norm.std()[norm.kept()[static_cast<std::size_t>(c)]];
      const double e = (static_cast<double>(prediction(r, c)) - target(r, c)) * scale;
      sum += e * e;
    }
    total += std::sqrt(sum);
  }
  return prediction.rows() > 0 ? total / static_cast<double>(prediction.rows()) : 0.0;
}

// Nearest 2 pi multiple of `angle` to `previous` (plots only: keeps a track continuous).
double unwrap_near(double angle, double previous) {
  return angle - 2 * kPi * std::round((angle - previous) / (2 * kPi));
}

// Mean joint speed per frame transition (F-1 values).
Eigen::VectorXd mean_speed_per_frame(const KinematicSeries& k) {
  if (k.speed.cols() == 0) return Eigen::VectorXd::Zero(k.speed.rows());
  return k.speed.rowwise().mean();
}

struct MotionSummary {
  Eigen::VectorXd speed_sum, accel_sum, jerk_sum;  // per joint, summed over frames of every take
  double speed_n = 0, accel_n = 0, jerk_n = 0;
  std::vector<double> speeds;                      // every (frame, joint) speed, for the histogram
  WeightedMean correlation, best_correlation, best_lag;

  void add(const KinematicSeries& k) {
    if (speed_sum.size() == 0) {
      speed_sum = accel_sum = jerk_sum = Eigen::VectorXd::Zero(k.speed.cols());
    }
    speed_sum += k.speed.colwise().sum().transpose();
    accel_sum += k.acceleration.colwise().sum().transpose();
    jerk_sum += k.jerk.colwise().sum().transpose();
    speed_n += static_cast<double>(k.speed.rows());
    accel_n += static_cast<double>(k.acceleration.rows());
    jerk_n += static_cast<double>(k.jerk.rows());
    speeds.insert(speeds.end(), k.speed.data(), k.speed.data() + k.speed.size());
  }
  Eigen::VectorXd mean(const Eigen::VectorXd& sum, double n) const { return n > 0 ? Eigen::VectorXd(sum / n) : sum; }
};

json kinematics_json(const KinematicSeries& k) {
  return {{"mean_speed", number(k.speed.size() ? k.speed.mean() : 0.0)},
          {"mean_acceleration", number(k.acceleration.size() ? k.acceleration.mean() : 0.0)},
          {"mean_jerk", number(k.jerk.size() ? k.jerk.mean() : 0.0)}};
}

std::string format_number(const json& value, int precision = 4) {
  if (!value.is_number()) return "–";
  std::ostringstream s;
  s << std::setprecision(precision) << value.get<double>();
  return s.str();
}

const json& at_path(const json& j, std::initializer_list<const char*> keys) {
  static const json null_value;
  const json* cur = &j;
  for (const char* k : keys) {
    if (!cur->is_object() || !cur->contains(k)) return null_value;
    cur = &(*cur)[k];
  }
  return *cur;
}

// Whole-take realism of the model, the truth and the baselines, and speech dependence (fields:
// docs/evaluation.md). `predicted[i]` is takes[i] predicted from its own audio.
json realism_report(const std::vector<const corpus::Take*>& takes, const std::vector<motion::FrameMatrix>& predicted,
                    Predictor& predictor, const PoseRange* range, const EvaluationOptions& options, std::ostream& log) {
  const RealismOptions& ro = options.realism;
  const TrainedModel& model = predictor.model();
  const motion::MotionRepresentation& rep = *model.representation;
  const double fps = model.config.corpus.fps;
  const std::size_t n = takes.size();
  json out = {{"skipped", nullptr},
              {"options",
               {{"range_margin", ro.range_margin},
                {"segment_seconds", ro.segment_seconds},
                {"envelope_seconds", ro.envelope_seconds},
                {"max_lag_seconds", ro.max_lag_seconds}}},
              {"positions", "root-relative joint positions (forward kinematics, world minus root)"},
              {"energy", "mean of the log-mel bands per frame of the take's own speech"}};
  if (range) {
    out["pose_range"] = {{"joints", range->num_joints()}, {"frames", range->frames}};
    out["note"] = nullptr;
  } else {
    out["pose_range"] = nullptr;
    out["note"] = "the checkpoint holds no pose range (written before pose ranges were stored, or a model "
                  "without a skeleton): in-range rates are unavailable; retrain to get them";
    log << "evaluate: note: " << out["note"].get<std::string>() << "\n";
  }

  // Whole-take baselines: the take's first true frame held (zero velocity) and the training mean
  // pose held (the pose predict starts from).
  const corpus::Normalizer::Matrix mean_frame =
      model.motion_normalizer.denormalize(corpus::Normalizer::Matrix::Zero(1, model.motion_normalizer.model_dim()));
  std::vector<MotionTrace> truth(n), own(n), zero(n), mean(n);
  std::vector<Eigen::VectorXd> energy(n);
  std::vector<std::string> names;
  for (std::size_t i = 0; i < n; ++i) {
    const corpus::Take& take = *takes[i];
    const int F = take.num_frames();
    names.push_back(take.name);
    truth[i] = trace_motion(take.motion, rep, fps, range, ro);
    own[i] = trace_motion(predicted[i], rep, fps, range, ro);
    zero[i] = trace_motion(take.motion.topRows(1).replicate(F, 1), rep, fps, range, ro);
    mean[i] = trace_motion(mean_frame.replicate(F, 1), rep, fps, range, ro);
    energy[i] = speech_energy(take.audio);
  }
  auto pointers = [](const std::vector<MotionTrace>& v) {
    std::vector<const MotionTrace*> p;
    for (const auto& t : v) p.push_back(&t);
    return p;
  };
  std::vector<const Eigen::VectorXd*> energies;
  for (const auto& e : energy) energies.push_back(&e);
  const std::vector<const MotionTrace*> truths = pointers(truth);
  const std::vector<std::pair<const char*, const std::vector<MotionTrace>*>> sources = {
      {"truth", &truth}, {"model", &own}, {"zero_velocity", &zero}, {"mean_pose", &mean}};
  json overall = json::object();
  for (const auto& [who, traces] : sources) {
    overall[who] = realism_json(pool_realism(pointers(*traces), ro, energies, truths), ro, names);
  }
  json per_take = json::array();
  for (std::size_t i = 0; i < n; ++i) {
    json t = {{"name", names[i]}, {"frames", takes[i]->num_frames()}};
    for (const auto& [who, traces] : sources) {
      t[who] = realism_json(measure_realism((*traces)[i], ro, &energy[i], &truth[i]), ro);
    }
    per_take.push_back(t);
  }
  out["overall"] = overall;
  out["takes"] = per_take;
  const json& m = overall["model"];
  log << std::setprecision(3) << "evaluate: realism of the model on " << n << " whole take(s): in range "
      << format_number(m["in_range_rate"], 3) << " (worst " << ro.segment_seconds << " s segment "
      << format_number(at_path(m, {"worst_segment", "in_range_rate"}), 3) << "), speed ratio "
      << format_number(m["speed_ratio"], 3) << ", speed Hellinger " << format_number(m["speed_hellinger"], 3)
      << ", best-lag energy-speed r " << format_number(m["best_lag_correlation"], 3) << " (truth "
      << format_number(overall["truth"]["best_lag_correlation"], 3) << "), envelope r "
      << format_number(m["envelope_correlation"], 3) << "\n";

  // ---- speech dependence: own audio, another take's audio (cyclic pairing), silence ----------
  if (!options.speech_dependence) {
    out["speech_dependence"] = {{"skipped", "disabled (--no-speech-dependence)"}};
    return out;
  }
  const bool has_other = n >= 2;
  const int bands = model.audio_normalizer.full_dim();
  const float floor_value = static_cast<float>(std::log(model.config.audio.log_floor));
  std::vector<audio::FeatureMatrix> inputs;  // other audio of every take (when n >= 2), then silence
  std::vector<std::string> input_names;
  for (std::size_t i = 0; has_other && i < n; ++i) {
    const audio::FeatureMatrix& source = takes[(i + 1) % n]->audio;
    const Eigen::Index F = takes[i]->audio.rows(), copy = std::min<Eigen::Index>(F, source.rows());
    audio::FeatureMatrix f = audio::FeatureMatrix::Constant(F, bands, floor_value);  // padded with silence
    f.topRows(copy) = source.topRows(copy);
    inputs.push_back(std::move(f));
    input_names.push_back(names[i] + " with the audio of " + names[(i + 1) % n]);
  }
  for (std::size_t i = 0; i < n; ++i) {
    inputs.push_back(audio::FeatureMatrix::Constant(takes[i]->audio.rows(), bands, floor_value));
    input_names.push_back(names[i] + " with silence");
  }
  std::vector<const audio::FeatureMatrix*> input_ptrs;
  for (const auto& f : inputs) input_ptrs.push_back(&f);
  log << "evaluate: speech dependence: predicting " << inputs.size() << " whole take(s) from other audio and silence\n";
  const std::vector<motion::FrameMatrix> other_pred = predictor.predict(input_ptrs, input_names);
  std::vector<MotionTrace> other(has_other ? n : 0), silence(n);
  for (std::size_t i = 0; i < n; ++i) {
    if (has_other) other[i] = trace_motion(other_pred[i], rep, fps, range, ro);
    silence[i] = trace_motion(other_pred[(has_other ? n : 0) + i], rep, fps, range, ro);
  }
  const int max_lag = static_cast<int>(std::lround(ro.max_lag_seconds * fps));
  // One variant of one take: realism against the take's own speech and truth, plus the best-lag
  // correlation with the energy of the audio the model heard.
  auto variant = [&](const MotionTrace& trace, std::size_t i, const Eigen::VectorXd* heard) {
    json v = realism_json(measure_realism(trace, ro, &energy[i], &truth[i]), ro);
    v.erase("segments");
    v["heard_best_lag_correlation"] = heard ? number(lag_correlation(*heard, trace.mean_speed, max_lag).best) : json(nullptr);
    return v;
  };
  json dep_takes = json::array();
  bool every = has_other;
  for (std::size_t i = 0; i < n; ++i) {
    json t = {{"name", names[i]}};
    t["own"] = variant(own[i], i, &energy[i]);
    if (has_other) {
      const Eigen::VectorXd heard = speech_energy(inputs[i]);
      t["other_audio"] = names[(i + 1) % n];
      t["other"] = variant(other[i], i, &heard);
      const json &a = t["own"]["envelope_correlation"], &b = t["other"]["envelope_correlation"];
      const bool better = a.is_number() && b.is_number() && a.get<double>() > b.get<double>();
      t["own_follows_truth_better"] = better;
      every = every && better;
    } else {
      t["other_audio"] = nullptr;
      t["other"] = nullptr;
      t["own_follows_truth_better"] = nullptr;
    }
    t["silence"] = variant(silence[i], i, nullptr);
    dep_takes.push_back(t);
  }
  json dep_overall = json::object();
  auto pooled = [&](const std::vector<MotionTrace>& traces) {
    json v = realism_json(pool_realism(pointers(traces), ro, energies, truths), ro, names);
    return v;
  };
  dep_overall["own"] = pooled(own);
  dep_overall["other"] = has_other ? pooled(other) : json(nullptr);
  dep_overall["silence"] = pooled(silence);
  out["speech_dependence"] = {
      {"skipped", nullptr},
      {"pairing", has_other ? "take i with the audio of take i+1 (cyclic), trimmed or padded with silence to take i's length"
                            : "one take only: no other audio to pair with"},
      {"envelope", "joint-mean root-relative speed per frame, moving average over envelope_seconds"},
      {"overall", dep_overall},
      {"takes", dep_takes},
      {"own_follows_truth_better_on_every_take", has_other ? json(every) : json(nullptr)}};
  log << "evaluate: speech dependence: envelope r with the truth own " << format_number(dep_overall["own"]["envelope_correlation"], 3)
      << ", other " << format_number(at_path(dep_overall, {"other", "envelope_correlation"}), 3) << ", silence "
      << format_number(dep_overall["silence"]["envelope_correlation"], 3) << "; best-lag energy-speed r own "
      << format_number(dep_overall["own"]["best_lag_correlation"], 3) << ", other "
      << format_number(at_path(dep_overall, {"other", "best_lag_correlation"}), 3) << ", silence "
      << format_number(dep_overall["silence"]["best_lag_correlation"], 3) << "\n";
  return out;
}

std::string percent(const json& rate) {
  if (!rate.is_number()) return "–";
  std::ostringstream s;
  s << std::fixed << std::setprecision(1) << 100.0 * rate.get<double>() << " %";
  return s.str();
}

std::string worst_segment_text(const json& r) {
  const json& w = at_path(r, {"worst_segment"});
  if (!w.is_object()) return "–";
  std::ostringstream s;
  s << percent(w.at("in_range_rate")) << " (";
  if (w.contains("take")) s << w.at("take").get<std::string>() << " ";
  s << "from " << format_number(w.at("start_seconds"), 3) << " s)";
  return s.str();
}

// The realism and speech-dependence tables of one report ("" when the report has none).
std::string realism_markdown(const json& report) {
  const json& r = at_path(report, {"realism"});
  std::ostringstream md;
  if (!r.is_object()) return "";
  if (!r.at("skipped").is_null()) {
    md << "\nWhole-take realism skipped: " << r.at("skipped").get<std::string>() << "\n";
    return md.str();
  }
  const json& o = r.at("options");
  md << "\n## Whole-take realism (root-relative joint positions)\n\n";
  if (!r.at("note").is_null()) md << "Note: " << r.at("note").get<std::string>() << "\n\n";
  md << "In range: every joint within its training range widened by " << percent(o.at("range_margin"))
     << "; segments of " << format_number(o.at("segment_seconds")) << " s; envelope over "
     << format_number(o.at("envelope_seconds")) << " s.\n\n";
  md << "| | in range | worst segment | mean speed | speed ratio | speed Hellinger | best-lag energy-speed r (lag s) | "
        "envelope r with truth |\n|---|---|---|---|---|---|---|---|\n";
  for (const char* who : {"truth", "model", "zero_velocity", "mean_pose"}) {
    const json& x = r.at("overall").at(who);
    md << "| " << who << " | " << percent(x.at("in_range_rate")) << " | " << worst_segment_text(x) << " | "
       << format_number(x.at("mean_speed")) << " | " << format_number(x.at("speed_ratio"), 3) << " | "
       << format_number(x.at("speed_hellinger"), 3) << " | " << format_number(x.at("best_lag_correlation"), 3) << " ("
       << format_number(x.at("best_lag_seconds"), 3) << ") | " << format_number(x.at("envelope_correlation"), 3)
       << " |\n";
  }
  md << "\n| take | model in range | model worst segment | model speed ratio | truth in range |\n|---|---|---|---|---|\n";
  for (const auto& t : r.at("takes")) {
    md << "| " << t.at("name").get<std::string>() << " | " << percent(t.at("model").at("in_range_rate")) << " | "
       << worst_segment_text(t.at("model")) << " | " << format_number(t.at("model").at("speed_ratio"), 3) << " | "
       << percent(t.at("truth").at("in_range_rate")) << " |\n";
  }
  const json& d = r.at("speech_dependence");
  if (!d.at("skipped").is_null()) {
    md << "\nSpeech dependence skipped: " << d.at("skipped").get<std::string>() << "\n";
    return md.str();
  }
  md << "\n## Speech dependence\n\nEach take predicted from its own audio, from another take's audio ("
     << d.at("pairing").get<std::string>() << ") and from silence; correlations with the take's own speech "
     << "energy and with the truth's speed envelope.\n\n"
        "| audio | best-lag energy-speed r | envelope r with truth | r with the energy heard | in range | speed ratio |\n"
        "|---|---|---|---|---|---|\n";
  for (const char* who : {"own", "other", "silence"}) {
    const json& x = d.at("overall").at(who);
    if (!x.is_object()) {
      md << "| " << who << " | – | – | – | – | – |\n";
      continue;
    }
    // The pooled block has no heard correlation: the frame-weighted mean of the takes' values.
    double sum = 0, weight = 0;
    for (const auto& t : d.at("takes")) {
      const json& v = at_path(t, {who, "heard_best_lag_correlation"});
      if (v.is_number()) {
        const double w = t.at("own").at("frames").get<double>();
        sum += v.get<double>() * w;
        weight += w;
      }
    }
    md << "| " << who << " | " << format_number(x.at("best_lag_correlation"), 3) << " | "
       << format_number(x.at("envelope_correlation"), 3) << " | "
       << (weight > 0 ? format_number(json(sum / weight), 3) : std::string("–")) << " | "
       << percent(x.at("in_range_rate")) << " | " << format_number(x.at("speed_ratio"), 3) << " |\n";
  }
  md << "\n| take | other audio | envelope r own | envelope r other | envelope r silence | own better |\n"
        "|---|---|---|---|---|---|\n";
  for (const auto& t : d.at("takes")) {
    const json& better = t.at("own_follows_truth_better");
    md << "| " << t.at("name").get<std::string>() << " | "
       << (t.at("other_audio").is_string() ? t.at("other_audio").get<std::string>() : std::string("–")) << " | "
       << format_number(at_path(t, {"own", "envelope_correlation"}), 3) << " | "
       << format_number(at_path(t, {"other", "envelope_correlation"}), 3) << " | "
       << format_number(at_path(t, {"silence", "envelope_correlation"}), 3) << " | "
       << (better.is_boolean() ? (better.get<bool>() ? "yes" : "no") : "–") << " |\n";
  }
  return md.str();
}

}  // namespace

// ---- building blocks -------------------------------------------------------------------------

std::vector<corpus::Window> evaluation_windows(const std::vector<int>& take_lengths,
                                               const std::vector<std::string>& take_names,
                                               const corpus::WindowShape& shape, int count, int seed,
                                               std::ostream& log) {
  if (count <= 0) throw ConfigError("evaluate --windows: expected a positive window count, got " + std::to_string(count));
  const corpus::WindowSampler sampler(take_lengths, take_names, shape, log, "evaluated takes");
  nn::Rng rng(static_cast<std::uint64_t>(seed));
  return sampler.draw(rng, count);
}

EulerAngles::EulerAngles(const motion::ExpmapRepresentation& representation) {
  const motion::Skeleton& skeleton = representation.skeleton();
  const auto& columns = representation.column_names();
  for (int j : representation.selected_joints()) {
    const motion::Joint& joint = skeleton.joints[static_cast<std::size_t>(j)];
    if (joint.parent < 0) continue;  // global rotation is excluded (Martinez)
    const auto it = std::find(columns.begin(), columns.end(), joint.name + ":expmap_x");
    if (it == columns.end()) {
      throw DataError("expmap representation: no column '" + joint.name + ":expmap_x' for a selected joint");
    }
    JointColumns jc;
    jc.column = static_cast<int>(it - columns.begin());
    jc.order = motion::AxisOrder::of_joint(joint);
    const char* axis_names[3] = {"X", "Y", "Z"};
    for (int i = 0; i < jc.order.size; ++i) {
      names_.push_back(joint.name + ":" + axis_names[jc.order.axes[static_cast<std::size_t>(i)]] + "rotation");
    }
    joints_.push_back(jc);
  }
}

Eigen::MatrixXd EulerAngles::convert(const motion::FrameMatrix& frames) const {
  Eigen::MatrixXd out(frames.rows(), dims());
  for (Eigen::Index f = 0; f < frames.rows(); ++f) {
    int d = 0;
    for (const JointColumns& jc : joints_) {
      const motion::Vector3<double> r(frames(f, jc.column), frames(f, jc.column + 1), frames(f, jc.column + 2));
      double angles[3];
      motion::matrix_to_euler(jc.order, motion::expmap_to_matrix(r), angles);
      for (int i = 0; i < jc.order.size; ++i) out(f, d++) = angles[i];
    }
  }
  return out;
}

std::vector<double> euler_error_per_frame(const Eigen::MatrixXd& truth, const Eigen::MatrixXd& prediction,
                                          int frames_per_window) {
  if (truth.rows() != prediction.rows() || truth.cols() != prediction.cols()) {
    throw DataError("Euler error: truth is " + std::to_string(truth.rows()) + " x " + std::to_string(truth.cols()) +
                    ", prediction " + std::to_string(prediction.rows()) + " x " + std::to_string(prediction.cols()));
  }
  if (frames_per_window <= 0 || truth.rows() % frames_per_window != 0) {
    throw DataError("Euler error: " + std::to_string(truth.rows()) + " rows are not whole windows of " +
                    std::to_string(frames_per_window) + " frames");
  }
  const Eigen::Index windows = truth.rows() / frames_per_window;
  std::vector<double> error(static_cast<std::size_t>(frames_per_window), 0.0);
  for (Eigen::Index w = 0; w < windows; ++w) {
    for (int t = 0; t < frames_per_window; ++t) {
      const Eigen::Index row = w * frames_per_window + t;
      error[static_cast<std::size_t>(t)] += (truth.row(row) - prediction.row(row)).norm();
    }
  }
  for (double& e : error) e /= static_cast<double>(std::max<Eigen::Index>(windows, 1));
  return error;
}

int horizon_frames(double ms, double fps) { return static_cast<int>(std::lround(ms * fps / 1000.0)); }

motion::FrameMatrix repeat_known_pose(const motion::FrameMatrix& known_poses, int frames_per_window) {
  motion::FrameMatrix out(known_poses.rows() * frames_per_window, known_poses.cols());
  for (Eigen::Index w = 0; w < known_poses.rows(); ++w) {
    out.middleRows(w * frames_per_window, frames_per_window).rowwise() = known_poses.row(w);
  }
  return out;
}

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

// ---- the evaluation --------------------------------------------------------------------------

json evaluate_model(const EvaluationOptions& options, std::ostream& log) {
  if (options.windows <= 0) {
    throw ConfigError("evaluate --windows: expected a positive window count, got " + std::to_string(options.windows));
  }
  if (options.realism.histogram_bins <= 0 ||
      !(options.realism.histogram_quantile > 0 && options.realism.histogram_quantile <= 1)) {
    throw ConfigError("evaluate: histogram needs bins > 0 and a quantile in (0, 1]");
  }
  nn::set_num_threads(options.threads);
  const nn::ScopedFloatMode float_mode(options.numerics.flush_denormals);  // nn/float_mode.h
  TrainedModel model = load_trained_model(options.model);
  const nn::Seq2SeqConfig& mc = model.model_config;
  const bool speech = mc.arrangement != nn::Arrangement::kMotionPretrain;
  const double fps = model.config.corpus.fps;

  corpus::CorpusOptions co = model.config.corpus;
  if (!options.corpus.empty() && options.corpus != co.folder) {
    co.folder = options.corpus;
    co.manifest.clear();   // the training corpus's manifest and cache belong to that folder
    co.cache_dir.clear();
  }
  if (co.folder.empty()) throw ConfigError("evaluate --corpus: the model's config names no corpus folder; give one");
  if (!options.takes.empty()) co.validation_takes = options.takes;
  co.audio = speech;
  log << "evaluate: model " << model.path << " (" << nn::to_string(mc.arrangement) << ", iteration "
      << model.iteration << "), corpus " << co.folder << "\n";
  const corpus::Corpus corpus = corpus::Corpus::load(co, model.config.audio, model.representation, log);
  const std::vector<const corpus::Take*> takes = corpus.validation_takes();
  if (takes.empty()) throw DataError("corpus '" + co.folder + "': no takes to evaluate (no validation split)");

  json report;
  report["format"] = "gesturegru-evaluation";
  report["version"] = 1;
  report["model"] = {{"path", model.path},
                     {"task", speech ? "speech" : "motion"},
                     {"arrangement", nn::to_string(mc.arrangement)},
                     {"iteration", model.iteration},
                     {"fps", fps},
                     {"hidden", mc.hidden},
                     {"encoder_steps", mc.encoder_steps},
                     {"decoder_steps", mc.decoder_steps},
                     {"representation", model.representation->kind()},
                     {"frozen", model.config.train.freeze},
                     {"init_decoder", model.config.train.init_decoder}};
  json take_list = json::array();
  for (const auto* t : takes) take_list.push_back({{"name", t->name}, {"frames", t->num_frames()}});
  report["corpus"] = {{"folder", co.folder}, {"takes", take_list}};

  // ---- fixed window set -------------------------------------------------------------------
  const corpus::WindowShape shape = speech ? corpus::speech_window(mc.encoder_steps, mc.decoder_steps)
                                           : corpus::motion_window(mc.encoder_steps, mc.decoder_steps);
  std::vector<int> lengths;
  std::vector<std::string> names;
  for (const auto* t : takes) {
    lengths.push_back(t->num_frames());
    names.push_back(t->name);
  }
  const std::vector<corpus::Window> windows = evaluation_windows(lengths, names, shape, options.windows, options.seed, log);
  json window_list = json::array();
  for (const auto& w : windows) window_list.push_back({{"take", names[static_cast<std::size_t>(w.take)]}, {"start", w.start}});
  report["windows"] = {{"count", options.windows},
                       {"seed", options.seed},
                       {"context_frames", shape.context_frames},
                       {"predicted_frames", shape.predicted_frames},
                       {"predicted_inside_context", shape.predicted_inside_context},
                       {"list", window_list}};

  const corpus::Normalizer& mnorm = model.motion_normalizer;
  std::vector<corpus::Normalizer::Matrix> norm_motion(takes.size()), norm_audio(takes.size());
  for (std::size_t i = 0; i < takes.size(); ++i) {
    norm_motion[i] = mnorm.normalize(takes[i]->motion);
    if (speech) norm_audio[i] = model.audio_normalizer.normalize(takes[i]->audio);
  }
  const int W = options.windows, Te = mc.encoder_steps, To = mc.decoder_steps;
  Mat enc_in(static_cast<Eigen::Index>(W) * Te, mc.input_dim);  // W*Te x Din
  Mat known(W, mc.motion_dim);                                  // W x Dm
  Mat target(static_cast<Eigen::Index>(W) * To, mc.motion_dim); // W*To x Dm
  for (int b = 0; b < W; ++b) {
    const corpus::Window& w = windows[static_cast<std::size_t>(b)];
    const auto k = static_cast<std::size_t>(w.take);
    const Mat& source = speech ? norm_audio[k] : norm_motion[k];
    enc_in.middleRows(static_cast<Eigen::Index>(b) * Te, Te) = source.middleRows(w.context_begin(), Te);
    known.row(b) = norm_motion[k].row(w.known_pose(shape));
    target.middleRows(static_cast<Eigen::Index>(b) * To, To) = norm_motion[k].middleRows(w.predicted_begin(shape), To);
  }
  const Mat prediction = model.model->forward(enc_in, known);  // W*To x Dm
  const Mat zero_velocity = repeat_known_pose(known, To);
  const Mat mean_pose = Mat::Zero(target.rows(), target.cols());  // training mean = 0 normalised
  const std::vector<int> angle_cols = angle_columns(*model.representation, mnorm);
  auto losses = [&](const Mat& p) {
    return json{{"mse", number(nn::mse_loss<float>(p, target, nullptr))},
                {"angle_loss", number(angle_loss(p, target, angle_cols, mnorm))}};
  };
  report["losses"] = {{"model", losses(prediction)},
                      {"zero_velocity", losses(zero_velocity)},
                      {"mean_pose", losses(mean_pose)}};

  // ---- Martinez Euler-angle error -----------------------------------------------------------
  const auto* expmap = dynamic_cast<const motion::ExpmapRepresentation*>(model.representation.get());
  if (expmap) {
    const EulerAngles euler(*expmap);
    const Eigen::MatrixXd truth_e = euler.convert(mnorm.denormalize(target));
    const std::vector<double> model_err = euler_error_per_frame(truth_e, euler.convert(mnorm.denormalize(prediction)), To);
    const std::vector<double> zero_err = euler_error_per_frame(truth_e, euler.convert(mnorm.denormalize(zero_velocity)), To);
    const std::vector<double> mean_err = euler_error_per_frame(truth_e, euler.convert(mnorm.denormalize(mean_pose)), To);
    json frames = json::array();
    for (int t = 0; t < To; ++t) {
      const auto i = static_cast<std::size_t>(t);
      frames.push_back({{"frame", t + 1},
                        {"ms", 1000.0 * (t + 1) / fps},
                        {"model", number(model_err[i])},
                        {"zero_velocity", number(zero_err[i])},
                        {"mean_pose", number(mean_err[i])}});
    }
    json horizons = json::array();
    for (double ms : options.horizons_ms) {
      const int n = horizon_frames(ms, fps);
      if (n < 1 || n > To) continue;
      const auto i = static_cast<std::size_t>(n - 1);
      horizons.push_back({{"ms", ms},
                          {"frame", n},
                          {"model", number(model_err[i])},
                          {"zero_velocity", number(zero_err[i])},
                          {"mean_pose", number(mean_err[i])}});
    }
    auto average = [](const std::vector<double>& v) {
      double s = 0;
      for (double x : v) s += x;
      return v.empty() ? 0.0 : s / static_cast<double>(v.size());
    };
    report["euler_error"] = {{"units", "radians"},
                             {"dims", euler.dims()},
                             {"channels", euler.names()},
                             {"horizons", horizons},
                             {"frames", frames},
                             {"mean_over_frames",
                              {{"model", number(average(model_err))},
                               {"zero_velocity", number(average(zero_err))},
                               {"mean_pose", number(average(mean_err))}}}};

    // ---- one window's joint angles, for a Figure 5 style plot --------------------------------
    if (!options.dump_window.empty()) {
      int idx = options.dump_window_index;
      if (idx == -1) {
        // The window whose true motion moves most over the predicted frames (summed Euler variance).
        double most = -1;
        for (int b = 0; b < W; ++b) {
          const Eigen::MatrixXd a = truth_e.middleRows(static_cast<Eigen::Index>(b) * To, To);
          const double v = (a.rowwise() - a.colwise().mean()).squaredNorm();
          if (v > most) {
            most = v;
            idx = b;
          }
        }
      }
      if (idx < 0 || idx >= W) {
        throw ConfigError("evaluate --dump-window-index: " + std::to_string(idx) + " is outside the " +
                          std::to_string(W) + " windows");
      }
      const corpus::Window& w = windows[static_cast<std::size_t>(idx)];
      const corpus::Take& take = *takes[static_cast<std::size_t>(w.take)];
      const int total = shape.total_frames(), first_pred = shape.predicted_offset();
      const motion::FrameMatrix truth_frames = take.motion.middleRows(w.start, total);
      const Eigen::MatrixXd truth_angles = euler.convert(truth_frames);
      const Eigen::MatrixXd pred_angles =
          euler.convert(mnorm.denormalize(prediction.middleRows(static_cast<Eigen::Index>(idx) * To, To)));
      // The channels that move most over the window.
      std::vector<int> order(static_cast<std::size_t>(euler.dims()));
      for (int d = 0; d < euler.dims(); ++d) order[static_cast<std::size_t>(d)] = d;
      Eigen::VectorXd var(euler.dims());
      for (int d = 0; d < euler.dims(); ++d) {
        const Eigen::ArrayXd c = truth_angles.col(d).array() - truth_angles.col(d).mean();
        var[d] = (c * c).mean();
      }
      std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return var[a] > var[b]; });
      order.resize(static_cast<std::size_t>(std::min(options.dump_channels, euler.dims())));
      std::ostringstream tsv;
      tsv << "# window " << idx << " of take '" << take.name << "' starting at frame " << w.start << "; fps " << fps
          << "; prediction starts at frame " << first_pred << "; angles in degrees\n";
      tsv << "frame\tseconds";
      for (int d : order) tsv << "\t" << euler.names()[static_cast<std::size_t>(d)] << " true\t"
                              << euler.names()[static_cast<std::size_t>(d)] << " predicted";
      tsv << "\n";
      std::vector<double> prev_true(order.size()), prev_pred(order.size());
      for (int f = 0; f < total; ++f) {
        tsv << f << "\t" << f / fps;
        for (std::size_t c = 0; c < order.size(); ++c) {
          const int d = order[c];
          double t = truth_angles(f, d);
          if (f > 0) t = unwrap_near(t, prev_true[c]);
          prev_true[c] = t;
          tsv << "\t" << t * 180 / kPi << "\t";
          if (f >= first_pred && f < first_pred + To) {
            double p = pred_angles(f - first_pred, d);
            // Continue from the true angle at the known pose, then from the previous prediction.
            p = unwrap_near(p, f == first_pred ? (f > 0 ? prev_true[c] : t) : prev_pred[c]);
            prev_pred[c] = p;
            tsv << p * 180 / kPi;
          } else {
            tsv << "NaN";
          }
        }
        tsv << "\n";
      }
      write_file_atomically(options.dump_window, tsv.str());
      log << "evaluate: window " << idx << " angles written to " << options.dump_window << "\n";
    }
  } else {
    report["euler_error"] = nullptr;
    report["euler_error_skipped"] = "the " + model.representation->kind() +
                                    " representation has no joint angles (Euler error needs expmap)";
    if (!options.dump_window.empty()) log << "warning: --dump-window needs joint angles; nothing written\n";
  }

  // ---- whole takes ------------------------------------------------------------------------
  std::string skipped;
  if (!speech) skipped = "motion pretraining model (no audio input)";
  else if (!expmap) skipped = "the " + model.representation->kind() + " representation has no skeleton for kinematics";
  else if (!options.whole_takes) skipped = "disabled (--no-whole-takes)";
  if (!skipped.empty()) {
    report["whole_takes"] = {{"skipped", skipped}};
    report["realism"] = {{"skipped", skipped}};
    return report;
  }
  const std::optional<PoseRange> pose_range = model.pose_range;
  log << "evaluate: predicting " << takes.size() << " whole take(s)\n";
  const std::shared_ptr<const motion::MotionRepresentation> representation = model.representation;
  Predictor predictor(std::move(model), PredictOptions{}, options.realism, options.numerics);
  std::vector<const audio::FeatureMatrix*> features;
  std::vector<std::string> take_names;
  for (const auto* t : takes) {
    features.push_back(&t->audio);
    take_names.push_back(t->name);
  }
  const std::vector<motion::FrameMatrix> predicted = predictor.predict(features, take_names);
  const int max_lag = static_cast<int>(std::lround(options.realism.max_lag_seconds * fps));
  MotionSummary truth_sum, pred_sum;
  json per_take = json::array();
  std::vector<KinematicSeries> pred_series, truth_series;
  for (std::size_t i = 0; i < takes.size(); ++i) {
    const corpus::Take& take = *takes[i];
    const motion::BvhMotion truth_bvh = expmap->decode(take.motion, fps), pred_bvh = expmap->decode(predicted[i], fps);
    const Eigen::MatrixXd truth_pos = motion::world_joint_positions(truth_bvh);
    const Eigen::MatrixXd pred_pos = motion::world_joint_positions(pred_bvh);
    if (options.on_whole_take) options.on_whole_take(take, truth_bvh, pred_bvh);
    const KinematicSeries tk = kinematic_series(truth_pos, fps), pk = kinematic_series(pred_pos, fps);
    const Eigen::VectorXd energy = speech_energy(take.audio);
    const LagCorrelation tc = lag_correlation(energy, mean_speed_per_frame(tk), max_lag);
    const LagCorrelation pc = lag_correlation(energy, mean_speed_per_frame(pk), max_lag);
    const double w = static_cast<double>(take.num_frames());
    truth_sum.add(tk);
    pred_sum.add(pk);
    truth_sum.correlation.add(tc.at_zero, w);
    truth_sum.best_correlation.add(tc.best, w);
    truth_sum.best_lag.add(tc.best_lag / fps, w);
    pred_sum.correlation.add(pc.at_zero, w);
    pred_sum.best_correlation.add(pc.best, w);
    pred_sum.best_lag.add(pc.best_lag / fps, w);
    json tj = kinematics_json(tk), pj = kinematics_json(pk);
    tj["energy_speed_correlation"] = number(tc.at_zero);
    tj["best_lag_correlation"] = number(tc.best);
    tj["best_lag_seconds"] = tc.best_lag / fps;
    pj["energy_speed_correlation"] = number(pc.at_zero);
    pj["best_lag_correlation"] = number(pc.best);
    pj["best_lag_seconds"] = pc.best_lag / fps;
    per_take.push_back({{"name", take.name}, {"frames", take.num_frames()}, {"truth", tj}, {"prediction", pj}});
  }
  // Bins from the true speeds so that every model is binned alike on the same takes.
  const std::vector<double> edges =
      histogram_edges(truth_sum.speeds, options.realism.histogram_bins, options.realism.histogram_quantile);
  const double upper = edges.back();
  const Eigen::Map<const Eigen::VectorXd> true_speeds(truth_sum.speeds.data(), static_cast<Eigen::Index>(truth_sum.speeds.size()));
  const Eigen::Map<const Eigen::VectorXd> pred_speeds(pred_sum.speeds.data(), static_cast<Eigen::Index>(pred_sum.speeds.size()));
  const std::vector<double> true_hist = histogram_with_overflow(true_speeds, edges);
  const std::vector<double> pred_hist = histogram_with_overflow(pred_speeds, edges);

  const motion::Skeleton& skeleton = expmap->skeleton();
  const Eigen::VectorXd ts = truth_sum.mean(truth_sum.speed_sum, truth_sum.speed_n),
                        ta = truth_sum.mean(truth_sum.accel_sum, truth_sum.accel_n),
                        tj = truth_sum.mean(truth_sum.jerk_sum, truth_sum.jerk_n),
                        ps = pred_sum.mean(pred_sum.speed_sum, pred_sum.speed_n),
                        pa = pred_sum.mean(pred_sum.accel_sum, pred_sum.accel_n),
                        pj = pred_sum.mean(pred_sum.jerk_sum, pred_sum.jerk_n);
  json joints = json::array();
  for (std::size_t j = 0; j < skeleton.joints.size(); ++j) {
    const auto e = static_cast<Eigen::Index>(j);
    joints.push_back({{"name", skeleton.joints[j].name},
                      {"truth", {{"speed", ts[e]}, {"acceleration", ta[e]}, {"jerk", tj[e]}}},
                      {"prediction", {{"speed", ps[e]}, {"acceleration", pa[e]}, {"jerk", pj[e]}}}});
  }
  auto summary = [](const MotionSummary& s, const Eigen::VectorXd& sp, const Eigen::VectorXd& ac,
                    const Eigen::VectorXd& jk) {
    return json{{"mean_speed", number(sp.size() ? sp.mean() : 0.0)},
                {"mean_acceleration", number(ac.size() ? ac.mean() : 0.0)},
                {"mean_jerk", number(jk.size() ? jk.mean() : 0.0)},
                {"energy_speed_correlation", number(s.correlation.value())},
                {"best_lag_correlation", number(s.best_correlation.value())},
                {"best_lag_seconds", number(s.best_lag.value())}};
  };
  report["whole_takes"] = {
      {"skipped", nullptr},
      {"fps", fps},
      {"units", {{"speed", "length units / s"}, {"acceleration", "length units / s^2"}, {"jerk", "length units / s^3"}}},
      {"energy", "mean of the log-mel bands per frame"},
      {"truth", summary(truth_sum, ts, ta, tj)},
      {"prediction", summary(pred_sum, ps, pa, pj)},
      {"hellinger_distance", number(hellinger_distance(true_hist, pred_hist))},
      {"histogram",
       {{"edges", edges}, {"overflow_from", upper}, {"quantile", options.realism.histogram_quantile},
        {"truth", true_hist}, {"prediction", pred_hist}}},
      {"joints", joints},
      {"takes", per_take}};
  report["realism"] = realism_report(takes, predicted, predictor, pose_range ? &*pose_range : nullptr, options, log);
  return report;
}

// ---- Markdown -------------------------------------------------------------------------------

std::string report_markdown(const json& report) {
  std::ostringstream md;
  const json& m = report.at("model");
  md << "# Evaluation of `" << m.value("path", "") << "`\n\n";
  md << "- " << m.value("arrangement", "") << ", " << m.value("hidden", 0) << " GRU units, "
     << m.value("encoder_steps", 0) << " -> " << m.value("decoder_steps", 0) << " frames at "
     << format_number(m.at("fps")) << " fps, iteration " << m.value("iteration", 0LL) << "\n";
  md << "- corpus `" << at_path(report, {"corpus", "folder"}).get<std::string>() << "`, takes:";
  for (const auto& t : report.at("corpus").at("takes")) md << " " << t.at("name").get<std::string>();
  md << "\n- " << at_path(report, {"windows", "count"}) << " windows, seed " << at_path(report, {"windows", "seed"})
     << "\n\n";

  md << "## Window losses\n\n| | MSE (normalised) | angle loss |\n|---|---|---|\n";
  for (const char* who : {"model", "zero_velocity", "mean_pose"}) {
    md << "| " << who << " | " << format_number(at_path(report, {"losses", who, "mse"})) << " | "
       << format_number(at_path(report, {"losses", who, "angle_loss"})) << " |\n";
  }
  md << "\n";
  const json& euler = report.at("euler_error");
  if (euler.is_object()) {
    md << "## Euler-angle error (Martinez; radians; root excluded)\n\n| | ";
    for (const auto& h : euler.at("horizons")) md << format_number(h.at("ms")) << " ms | ";
    md << "mean over " << report.at("model").at("decoder_steps") << " frames |\n|---|";
    for (std::size_t i = 0; i <= euler.at("horizons").size(); ++i) md << "---|";
    md << "\n";
    for (const char* who : {"model", "zero_velocity", "mean_pose"}) {
      md << "| " << who << " | ";
      for (const auto& h : euler.at("horizons")) md << format_number(h.at(who)) << " | ";
      md << format_number(euler.at("mean_over_frames").at(who)) << " |\n";
    }
    md << "\n";
  } else {
    md << "Euler-angle error skipped: " << report.value("euler_error_skipped", "") << "\n\n";
  }
  const json& wt = report.at("whole_takes");
  if (wt.at("skipped").is_null()) {
    md << "## Whole takes\n\n| | mean speed | mean acceleration | mean jerk | energy-speed r | best r (lag s) |\n"
          "|---|---|---|---|---|---|\n";
    for (const char* who : {"truth", "prediction"}) {
      const json& s = wt.at(who);
      md << "| " << who << " | " << format_number(s.at("mean_speed")) << " | "
         << format_number(s.at("mean_acceleration")) << " | " << format_number(s.at("mean_jerk")) << " | "
         << format_number(s.at("energy_speed_correlation"), 3) << " | " << format_number(s.at("best_lag_correlation"), 3)
         << " (" << format_number(s.at("best_lag_seconds"), 3) << ") |\n";
    }
    md << "\nHellinger distance between the speed histograms: " << format_number(wt.at("hellinger_distance"), 3)
       << " (" << wt.at("histogram").at("edges").size() - 1 << " bins up to "
       << format_number(wt.at("histogram").at("overflow_from")) << " plus overflow)\n\n";
    md << "| joint | speed true | speed pred | accel true | accel pred | jerk true | jerk pred |\n"
          "|---|---|---|---|---|---|---|\n";
    for (const auto& j : wt.at("joints")) {
      md << "| " << j.at("name").get<std::string>();
      for (const char* q : {"speed", "acceleration", "jerk"}) {
        md << " | " << format_number(j.at("truth").at(q)) << " | " << format_number(j.at("prediction").at(q));
      }
      md << " |\n";
    }
  } else {
    md << "Whole-take metrics skipped: " << wt.at("skipped").get<std::string>() << "\n";
  }
  md << realism_markdown(report);
  return md.str();
}

std::string summary_markdown(const std::vector<json>& reports, const std::vector<std::string>& names) {
  std::vector<double> horizons;
  for (const auto& r : reports) {
    const json& e = r.at("euler_error");
    if (!e.is_object()) continue;
    for (const auto& h : e.at("horizons")) {
      const double ms = h.at("ms").get<double>();
      if (std::find(horizons.begin(), horizons.end(), ms) == horizons.end()) horizons.push_back(ms);
    }
  }
  std::sort(horizons.begin(), horizons.end());
  auto label = [&](std::size_t i) { return i < names.size() && !names[i].empty() ? names[i] : reports[i].at("model").value("path", ""); };
  std::ostringstream md;
  md << "### Window metrics (fixed window set; model / zero-velocity / mean-pose)\n\n";
  md << "| model | iter | MSE | angle loss |";
  for (double ms : horizons) md << " Euler " << format_number(ms) << " ms |";
  md << "\n|---|---|---|---|";
  for (std::size_t i = 0; i < horizons.size(); ++i) md << "---|";
  md << "\n";
  auto triple = [](const json& a, const json& b, const json& c, int p) {
    return format_number(a, p) + " / " + format_number(b, p) + " / " + format_number(c, p);
  };
  for (std::size_t i = 0; i < reports.size(); ++i) {
    const json& r = reports[i];
    md << "| " << label(i) << " | " << r.at("model").value("iteration", 0LL) << " | "
       << triple(at_path(r, {"losses", "model", "mse"}), at_path(r, {"losses", "zero_velocity", "mse"}),
                 at_path(r, {"losses", "mean_pose", "mse"}), 3)
       << " | "
       << triple(at_path(r, {"losses", "model", "angle_loss"}), at_path(r, {"losses", "zero_velocity", "angle_loss"}),
                 at_path(r, {"losses", "mean_pose", "angle_loss"}), 3)
       << " |";
    for (double ms : horizons) {
      const json* found = nullptr;
      const json& e = r.at("euler_error");
      if (e.is_object()) {
        for (const auto& h : e.at("horizons")) {
          if (h.at("ms").get<double>() == ms) found = &h;
        }
      }
      md << " " << (found ? triple((*found)["model"], (*found)["zero_velocity"], (*found)["mean_pose"], 3) : "–") << " |";
    }
    md << "\n";
  }
  md << "\n### Whole validation takes (prediction / truth)\n\n"
        "| model | mean speed | mean accel | mean jerk | speed Hellinger | energy-speed r | best-lag r |\n"
        "|---|---|---|---|---|---|---|\n";
  for (std::size_t i = 0; i < reports.size(); ++i) {
    const json& wt = reports[i].at("whole_takes");
    md << "| " << label(i) << " | ";
    if (!wt.at("skipped").is_null()) {
      md << "skipped: " << wt.at("skipped").get<std::string>() << " | | | | | |\n";
      continue;
    }
    const json &p = wt.at("prediction"), &t = wt.at("truth");
    md << format_number(p.at("mean_speed"), 3) << " / " << format_number(t.at("mean_speed"), 3) << " | "
       << format_number(p.at("mean_acceleration"), 3) << " / " << format_number(t.at("mean_acceleration"), 3) << " | "
       << format_number(p.at("mean_jerk"), 3) << " / " << format_number(t.at("mean_jerk"), 3) << " | "
       << format_number(wt.at("hellinger_distance"), 3) << " | " << format_number(p.at("energy_speed_correlation"), 3)
       << " / " << format_number(t.at("energy_speed_correlation"), 3) << " | "
       << format_number(p.at("best_lag_correlation"), 3) << " / " << format_number(t.at("best_lag_correlation"), 3)
       << " |\n";
  }
  md << "\n### Whole-take realism (model; root-relative joint positions)\n\n"
        "| model | in range | worst segment | speed ratio | speed Hellinger | best-lag r (truth) | "
        "envelope r own / other / silence | own better on every take |\n|---|---|---|---|---|---|---|---|\n";
  for (std::size_t i = 0; i < reports.size(); ++i) {
    const json& r = at_path(reports[i], {"realism"});
    md << "| " << label(i) << " | ";
    if (!r.is_object() || !r.at("skipped").is_null()) {
      md << "skipped" << (r.is_object() ? ": " + r.at("skipped").get<std::string>() : std::string()) << " | | | | | | |\n";
      continue;
    }
    const json& m = r.at("overall").at("model");
    const json& d = r.at("speech_dependence");
    auto env = [&](const char* who) { return format_number(at_path(d, {"overall", who, "envelope_correlation"}), 3); };
    const json& every = at_path(d, {"own_follows_truth_better_on_every_take"});
    md << percent(m.at("in_range_rate")) << " | " << worst_segment_text(m) << " | " << format_number(m.at("speed_ratio"), 3)
       << " | " << format_number(m.at("speed_hellinger"), 3) << " | " << format_number(m.at("best_lag_correlation"), 3)
       << " (" << format_number(at_path(r, {"overall", "truth", "best_lag_correlation"}), 3) << ") | " << env("own")
       << " / " << env("other") << " / " << env("silence") << " | "
       << (every.is_boolean() ? (every.get<bool>() ? "yes" : "no") : "–") << " |\n";
  }
  return md.str();
}

}  // namespace gesturegru::train
