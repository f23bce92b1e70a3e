#include "gesturegru/evaluate/evaluation.h"

#include <algorithm>
#include <cmath>
#include <iomanip>
#include <numeric>
#include <ostream>
#include <sstream>

#include "gesturegru/audio/onset.h"
#include "gesturegru/corpus/corpus.h"
#include "gesturegru/metrics/gesture_metrics.h"
#include "gesturegru/metrics/keys.h"
#include "gesturegru/metrics/realism.h"
#include "gesturegru/metrics/report.h"
#include "gesturegru/metrics/statistics.h"
#include "gesturegru/metrics/window_metrics.h"
#include "gesturegru/motion/kinematics.h"
#include "gesturegru/evaluate/feature_encoder.h"
#include "gesturegru/predict/predictor.h"
#include "gesturegru/model/trained_model.h"
#include "gesturegru/util/atomic_file.h"
#include "gesturegru/util/error.h"

namespace gesturegru::evaluate {

using nlohmann::json;
using metrics::at_path;
using metrics::format_number;
using metrics::json_number;
using metrics::Mat;
namespace key = metrics::key;

namespace {

// ---- window metrics ----------------------------------------------------------------------------

// The fixed window set predicted by the model: W windows of To predicted frames.
struct WindowPredictions {
  corpus::WindowShape shape;
  std::vector<corpus::Window> windows;
  Mat known, target, prediction;  // W x Dm, W*To x Dm, W*To x Dm (normalised)
};

WindowPredictions predict_windows(const model::TrainedModel& model, const std::vector<const corpus::Take*>& takes,
                                  const EvaluationOptions& options, std::ostream& log) {
  const nn::Seq2SeqConfig& mc = model.model_config;
  const bool speech = mc.arrangement != nn::Arrangement::kMotionPretrain;
  WindowPredictions out;
  out.shape = speech ? corpus::speech_window(mc.encoder_steps, mc.decoder_steps)
                     : corpus::motion_window(mc.encoder_steps, mc.decoder_steps);
  std::vector<int> lengths;
  std::vector<std::string> names;
  std::vector<metrics::NormalisedTake> normalised;
  for (const auto* t : takes) {
    lengths.push_back(t->num_frames());
    names.push_back(t->name);
    normalised.push_back({t->name, model.motion_normalizer.normalize(t->motion),
                          speech ? model.audio_normalizer.normalize(t->audio) : Mat()});
  }
  out.windows = metrics::evaluation_windows(lengths, names, out.shape, options.windows, options.seed, log);
  const int W = options.windows, Te = mc.encoder_steps, To = mc.decoder_steps;
  Mat enc_in(static_cast<Eigen::Index>(W) * Te, mc.input_dim);  // W*Te x Din
  out.known.resize(W, mc.motion_dim);                            // W x Dm
  out.target.resize(static_cast<Eigen::Index>(W) * To, mc.motion_dim);  // W*To x Dm
  metrics::fill_batch(out.windows, normalised, out.shape, speech, enc_in, out.known, out.target);
  out.prediction = model.model->forward(enc_in, out.known);
  return out;
}

json window_set_json(const WindowPredictions& w, const std::vector<const corpus::Take*>& takes,
                     const EvaluationOptions& options) {
  json list = json::array();
  for (const auto& x : w.windows) list.push_back({{key::kTake, takes[static_cast<std::size_t>(x.take)]->name}, {"start", x.start}});
  return {{key::kCount, options.windows},
          {key::kSeed, options.seed},
          {"context_frames", w.shape.context_frames},
          {"predicted_frames", w.shape.predicted_frames},
          {"predicted_inside_context", w.shape.predicted_inside_context},
          {"list", list}};
}

json losses_json(const metrics::WindowLosses& l) {
  auto one = [](const metrics::WindowLoss& x) {
    return json{{key::kMse, json_number(x.mse)}, {key::kAngleLoss, json_number(x.angle)}};
  };
  return {{key::kModelSource, one(l.model)}, {key::kZeroVelocity, one(l.zero_velocity)}, {key::kMeanPose, one(l.mean_pose)}};
}

// Martinez's Euler-angle error of the model and the baselines per predicted frame and at the
// horizons. `truth_angles` receives the true Euler angles (W*To x dims) for dump_window_angles.
json euler_error_json(const metrics::EulerAngles& euler, const corpus::Normalizer& norm, const WindowPredictions& w,
                      const EvaluationOptions& options, double fps, Eigen::MatrixXd& truth_angles) {
  const int To = w.shape.predicted_frames;
  truth_angles = euler.convert(norm.denormalize(w.target));
  auto error = [&](const Mat& p) { return metrics::euler_error_per_frame(truth_angles, euler.convert(norm.denormalize(p)), To); };
  const std::vector<double> model_err = error(w.prediction);
  const std::vector<double> zero_err = error(metrics::repeat_known_pose(w.known, To));
  const std::vector<double> mean_err = error(Mat::Zero(w.target.rows(), w.target.cols()));  // training mean
  // The model, zero velocity and mean pose: of_errors of each one's errors.
  auto three = [&](auto of_errors) {
    return json{{key::kModelSource, json_number(of_errors(model_err))},
                {key::kZeroVelocity, json_number(of_errors(zero_err))},
                {key::kMeanPose, json_number(of_errors(mean_err))}};
  };
  auto entry = [&](std::size_t i) { return three([i](const std::vector<double>& e) { return e[i]; }); };
  json frames = json::array();
  for (int t = 0; t < To; ++t) {
    json f = {{"frame", t + 1}, {key::kMs, 1000.0 * (t + 1) / fps}};
    f.update(entry(static_cast<std::size_t>(t)));
    frames.push_back(f);
  }
  json horizons = json::array();
  for (double ms : options.horizons_ms) {
    const int n = metrics::horizon_frames(ms, fps);
    if (n < 1 || n > To) continue;
    json h = {{key::kMs, ms}, {"frame", n}};
    h.update(entry(static_cast<std::size_t>(n - 1)));
    horizons.push_back(h);
  }
  auto average = [](const std::vector<double>& v) {
    return v.empty() ? 0.0 : std::accumulate(v.begin(), v.end(), 0.0) / static_cast<double>(v.size());
  };
  return {{"units", "radians"},
          {"dims", euler.dims()},
          {"channels", euler.names()},
          {key::kHorizons, horizons},
          {key::kFrames, frames},
          {key::kMeanOverFrames, three(average)}};
}

// One window's true and predicted joint angles (degrees, unwrapped) as TSV, for a Figure 5 style plot.
void dump_window_angles(const metrics::EulerAngles& euler, const corpus::Normalizer& norm, const WindowPredictions& w,
                        const Eigen::MatrixXd& truth_angles_all, const std::vector<const corpus::Take*>& takes,
                        const EvaluationOptions& options, double fps, std::ostream& log) {
  const int W = static_cast<int>(w.windows.size()), To = w.shape.predicted_frames;
  int idx = options.dump_window_index;
  if (idx == -1) {
    // The window whose true motion moves most over the predicted frames (summed Euler variance).
    double most = -1;
    for (int b = 0; b < W; ++b) {
      const Eigen::MatrixXd a = truth_angles_all.middleRows(static_cast<Eigen::Index>(b) * To, To);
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
  const corpus::Window& window = w.windows[static_cast<std::size_t>(idx)];
  const corpus::Take& take = *takes[static_cast<std::size_t>(window.take)];
  const int total = w.shape.total_frames(), first_pred = w.shape.predicted_offset();
  const Eigen::MatrixXd pred_angles =
      euler.convert(norm.denormalize(w.prediction.middleRows(static_cast<Eigen::Index>(idx) * To, To)));
  std::ostringstream title;
  title << "window " << idx << " of take '" << take.name << "' starting at frame " << window.start << "; fps " << fps
        << "; prediction starts at frame " << first_pred << "; angles in degrees";
  const std::string tsv = metrics::window_angles_tsv(euler.convert(take.motion.middleRows(window.start, total)),
                                                     pred_angles, euler.names(), first_pred, options.dump_channels,
                                                     fps, title.str());
  write_file_atomically(options.dump_window, tsv);
  log << "evaluate: window " << idx << " angles written to " << options.dump_window << "\n";
}

// ---- whole takes -----------------------------------------------------------------------------

// Kinematics of world joint positions of the whole predicted and true takes (fields:
// docs/evaluation.md, "whole_takes").
json whole_take_kinematics(const std::vector<const corpus::Take*>& takes, const std::vector<motion::FrameMatrix>& predicted,
                           const motion::ExpmapRepresentation& expmap, double fps, const EvaluationOptions& options) {
  const int max_lag = options.realism.max_lag_frames(fps);
  metrics::KinematicsPool truth_pool, pred_pool;
  json per_take = json::array();
  for (std::size_t i = 0; i < takes.size(); ++i) {
    const corpus::Take& take = *takes[i];
    const motion::BvhMotion truth_bvh = expmap.decode(take.motion, fps), pred_bvh = expmap.decode(predicted[i], fps);
    if (options.on_whole_take) options.on_whole_take(take, truth_bvh, pred_bvh);
    const Eigen::VectorXd energy = metrics::speech_energy(take.audio);
    const double w = static_cast<double>(take.num_frames());
    auto one = [&](const motion::BvhMotion& bvh, metrics::KinematicsPool& pool) {
      const metrics::KinematicSeries k = metrics::kinematic_series(motion::world_joint_positions(bvh), fps);
      const metrics::LagCorrelation c = metrics::lag_correlation(energy, metrics::mean_speed_per_frame(k), max_lag);
      pool.add(k);
      pool.correlation.add(c.at_zero, w);
      pool.best_correlation.add(c.best, w);
      pool.best_lag.add(c.best_lag / fps, w);
      json j = metrics::kinematics_json(k);
      j[key::kEnergySpeedCorrelation] = json_number(c.at_zero);
      j[key::kBestLagCorrelation] = json_number(c.best);
      j[key::kBestLagSeconds] = c.best_lag / fps;
      return j;
    };
    const json tj = one(truth_bvh, truth_pool), pj = one(pred_bvh, pred_pool);
    per_take.push_back({{key::kName, take.name}, {key::kFrames, take.num_frames()}, {key::kTruth, tj}, {key::kPrediction, pj}});
  }
  const metrics::SpeedHistograms hist = metrics::speed_histograms(truth_pool.speeds, pred_pool.speeds, options.realism);
  const Eigen::VectorXd ts = truth_pool.mean_speed(), ta = truth_pool.mean_acceleration(), tj = truth_pool.mean_jerk(),
                        ps = pred_pool.mean_speed(), pa = pred_pool.mean_acceleration(), pj = pred_pool.mean_jerk();
  const motion::Skeleton& skeleton = expmap.skeleton();
  json joints = json::array();
  for (std::size_t j = 0; j < skeleton.joints.size(); ++j) {
    const auto e = static_cast<Eigen::Index>(j);
    joints.push_back({{key::kName, skeleton.joints[j].name},
                      {key::kTruth, {{key::kSpeed, ts[e]}, {key::kAcceleration, ta[e]}, {key::kJerk, tj[e]}}},
                      {key::kPrediction, {{key::kSpeed, ps[e]}, {key::kAcceleration, pa[e]}, {key::kJerk, pj[e]}}}});
  }
  return {{key::kSkipped, nullptr},
          {key::kFps, fps},
          {"units", {{key::kSpeed, "length units / s"}, {key::kAcceleration, "length units / s^2"}, {key::kJerk, "length units / s^3"}}},
          {"energy", "mean of the log-mel bands per frame"},
          {key::kTruth, truth_pool.to_json()},
          {key::kPrediction, pred_pool.to_json()},
          {key::kHellingerDistance, json_number(hist.hellinger)},
          {key::kHistogram,
           {{key::kEdges, hist.edges}, {key::kOverflowFrom, hist.edges.back()}, {"quantile", options.realism.histogram_quantile},
            {key::kTruth, hist.truth}, {key::kPrediction, hist.motion}}},
          {key::kJoints, joints},
          {key::kTakes, per_take}};
}

using metrics::MotionTrace;
using metrics::PoseRange;
using metrics::RealismOptions;

template <class T>
std::vector<const T*> pointers(const std::vector<T>& v) {
  std::vector<const T*> p;
  for (const auto& t : v) p.push_back(&t);
  return p;
}

// What whole-take realism and speech dependence share: each take's name, true and predicted
// traces and speech energy.
struct TakeTraces {
  std::vector<std::string> names;
  std::vector<MotionTrace> truth, own, mean;  // truth, model and the mean-pose baseline
  std::vector<Eigen::VectorXd> energy;
  // Realism of `traces` pooled over the takes, against the takes' own speech and truth.
  json pooled(const std::vector<MotionTrace>& traces, const RealismOptions& ro) const {
    const metrics::RealismNumbers all = metrics::pool_realism(pointers(traces), ro, pointers(energy), pointers(truth));
    return metrics::realism_json(all, ro, names);
  }
};

// Whole-take realism of the model, the truth and the whole-take baselines (fields:
// docs/evaluation.md). `predicted[i]` is takes[i] predicted from its own audio; fills `traces`.
json realism_report(const std::vector<const corpus::Take*>& takes, const std::vector<motion::FrameMatrix>& predicted,
                    const model::TrainedModel& model, const PoseRange* range, const EvaluationOptions& options,
                    TakeTraces& traces, std::ostream& log) {
  const RealismOptions& ro = options.realism;
  const motion::MotionRepresentation& rep = *model.representation;
  const double fps = model.config.corpus.fps;
  const std::size_t n = takes.size();
  json out = {{key::kSkipped, nullptr},
              {key::kOptions,
               {{key::kRangeMargin, ro.range_margin},
                {key::kSegmentSeconds, ro.segment_seconds},
                {key::kEnvelopeSeconds, ro.envelope_seconds},
                {key::kMaxLagSeconds, ro.max_lag_seconds}}},
              {key::kPositions, "root-relative joint positions (forward kinematics, world minus root)"},
              {"energy", "mean of the log-mel bands per frame of the take's own speech"}};
  if (range) {
    out["pose_range"] = {{key::kJoints, range->num_joints()}, {key::kFrames, range->frames}};
    out[key::kNote] = nullptr;
  } else {
    out["pose_range"] = nullptr;
    out[key::kNote] = "the checkpoint holds no pose range (written before pose ranges were stored, or a model "
                  "without a skeleton): in-range rates are unavailable; retrain to get them";
    log << "evaluate: note: " << out[key::kNote].get<std::string>() << "\n";
  }

  // Whole-take baselines: the take's first true frame held (zero velocity) and the training mean
  // pose held (the pose predict starts from).
  const corpus::Normalizer::Matrix mean_frame =
      model.motion_normalizer.denormalize(corpus::Normalizer::Matrix::Zero(1, model.motion_normalizer.model_dim()));
  std::vector<MotionTrace> zero;
  for (std::size_t i = 0; i < n; ++i) {
    const corpus::Take& take = *takes[i];
    const int F = take.num_frames();
    traces.names.push_back(take.name);
    traces.truth.push_back(metrics::trace_motion(take.motion, rep, fps, range, ro));
    traces.own.push_back(metrics::trace_motion(predicted[i], rep, fps, range, ro));
    zero.push_back(metrics::trace_motion(take.motion.topRows(1).replicate(F, 1), rep, fps, range, ro));
    traces.mean.push_back(metrics::trace_motion(mean_frame.replicate(F, 1), rep, fps, range, ro));
    traces.energy.push_back(metrics::speech_energy(take.audio));
  }
  const std::vector<std::pair<const char*, const std::vector<MotionTrace>*>> sources = {
      {key::kTruth, &traces.truth}, {key::kModelSource, &traces.own}, {key::kZeroVelocity, &zero}, {key::kMeanPose, &traces.mean}};
  json overall = json::object();
  for (const auto& [who, t] : sources) overall[who] = traces.pooled(*t, ro);
  json per_take = json::array();
  for (std::size_t i = 0; i < n; ++i) {
    json t = {{key::kName, traces.names[i]}, {key::kFrames, takes[i]->num_frames()}};
    for (const auto& [who, v] : sources) {
      t[who] = metrics::realism_json(metrics::measure_realism((*v)[i], ro, &traces.energy[i], &traces.truth[i]), ro);
    }
    per_take.push_back(t);
  }
  out[key::kOverall] = overall;
  out[key::kTakes] = per_take;
  const json& m = overall[key::kModelSource];
  log << std::setprecision(3) << "evaluate: realism of the model on " << n << " whole take(s): in range "
      << format_number(m[key::kInRangeRate], 3) << " (worst " << ro.segment_seconds << " s segment "
      << format_number(at_path(m, {key::kWorstSegment, key::kInRangeRate}), 3) << "), speed ratio "
      << format_number(m[key::kSpeedRatio], 3) << ", speed Hellinger " << format_number(m[key::kSpeedHellinger], 3)
      << ", best-lag energy-speed r " << format_number(m[key::kBestLagCorrelation], 3) << " (truth "
      << format_number(overall[key::kTruth][key::kBestLagCorrelation], 3) << "), envelope r "
      << format_number(m[key::kEnvelopeCorrelation], 3) << "\n";
  return out;
}

// Speech dependence: each take predicted from another take's audio (cyclic pairing) and from
// silence, against its own-audio prediction (fields: docs/evaluation.md).
json speech_dependence_report(const std::vector<const corpus::Take*>& takes, predict::Predictor& predictor, const PoseRange* range,
                              const EvaluationOptions& options, const TakeTraces& traces, std::ostream& log) {
  const RealismOptions& ro = options.realism;
  const model::TrainedModel& model = predictor.model();
  const motion::MotionRepresentation& rep = *model.representation;
  const double fps = model.config.corpus.fps;
  const std::size_t n = takes.size();
  const std::vector<std::string>& names = traces.names;
  const bool has_other = n >= 2;
  const int bands = model.audio_normalizer.full_dim();
  const float floor_value = static_cast<float>(std::log(model.config.audio.log_floor));
  std::vector<audio::FeatureMatrix> inputs;  // other audio of every take (when n >= 2), then silence
  std::vector<std::string> input_names;
  for (std::size_t i = 0; has_other && i < n; ++i) {
    const audio::FeatureMatrix& source = takes[metrics::cyclic_partner(i, n)]->audio;
    const Eigen::Index F = takes[i]->audio.rows(), copy = std::min<Eigen::Index>(F, source.rows());
    audio::FeatureMatrix f = audio::FeatureMatrix::Constant(F, bands, floor_value);  // padded with silence
    f.topRows(copy) = source.topRows(copy);
    inputs.push_back(std::move(f));
    input_names.push_back(names[i] + " with the audio of " + names[metrics::cyclic_partner(i, n)]);
  }
  for (std::size_t i = 0; i < n; ++i) {
    inputs.push_back(audio::FeatureMatrix::Constant(takes[i]->audio.rows(), bands, floor_value));
    input_names.push_back(names[i] + " with silence");
  }
  log << "evaluate: speech dependence: predicting " << inputs.size() << " whole take(s) from other audio and silence\n";
  const std::vector<motion::FrameMatrix> other_pred = predictor.predict(pointers(inputs), input_names);
  std::vector<MotionTrace> other(has_other ? n : 0), silence(n);
  for (std::size_t i = 0; i < n; ++i) {
    if (has_other) other[i] = metrics::trace_motion(other_pred[i], rep, fps, range, ro);
    silence[i] = metrics::trace_motion(other_pred[(has_other ? n : 0) + i], rep, fps, range, ro);
  }
  const int max_lag = ro.max_lag_frames(fps);
  // One variant of one take: realism against the take's own speech and truth, plus the best-lag
  // correlation with the energy of the audio the model heard.
  auto variant = [&](const MotionTrace& trace, std::size_t i, const Eigen::VectorXd* heard) {
    json v = metrics::realism_json(metrics::measure_realism(trace, ro, &traces.energy[i], &traces.truth[i]), ro);
    v.erase(key::kSegments);
    v[key::kHeardBestLagCorrelation] =
        heard ? json_number(metrics::lag_correlation(*heard, trace.mean_speed, max_lag).best) : json(nullptr);
    return v;
  };
  json dep_takes = json::array();
  bool every = has_other;
  for (std::size_t i = 0; i < n; ++i) {
    json t = {{key::kName, names[i]},
              {key::kOwn, variant(traces.own[i], i, &traces.energy[i])},
              {key::kOtherAudio, nullptr},
              {key::kOther, nullptr},
              {key::kOwnFollowsTruthBetter, nullptr},
              {key::kSilence, variant(silence[i], i, nullptr)}};
    if (has_other) {
      const Eigen::VectorXd heard = metrics::speech_energy(inputs[i]);
      t[key::kOtherAudio] = names[metrics::cyclic_partner(i, n)];
      t[key::kOther] = variant(other[i], i, &heard);
      const json &a = t[key::kOwn][key::kEnvelopeCorrelation], &b = t[key::kOther][key::kEnvelopeCorrelation];
      const bool better = a.is_number() && b.is_number() && a.get<double>() > b.get<double>();
      t[key::kOwnFollowsTruthBetter] = better;
      every = every && better;
    }
    dep_takes.push_back(t);
  }
  json dep_overall = {{key::kOwn, traces.pooled(traces.own, ro)},
                      {key::kOther, has_other ? traces.pooled(other, ro) : json(nullptr)},
                      {key::kSilence, traces.pooled(silence, ro)}};
  log << "evaluate: speech dependence: envelope r with the truth own " << format_number(dep_overall[key::kOwn][key::kEnvelopeCorrelation], 3)
      << ", other " << format_number(at_path(dep_overall, {key::kOther, key::kEnvelopeCorrelation}), 3) << ", silence "
      << format_number(dep_overall[key::kSilence][key::kEnvelopeCorrelation], 3) << "; best-lag energy-speed r own "
      << format_number(dep_overall[key::kOwn][key::kBestLagCorrelation], 3) << ", other "
      << format_number(at_path(dep_overall, {key::kOther, key::kBestLagCorrelation}), 3) << ", silence "
      << format_number(dep_overall[key::kSilence][key::kBestLagCorrelation], 3) << "\n";
  return {{key::kSkipped, nullptr},
          {key::kPairing, has_other ? "take i with the audio of take i+1 (cyclic), trimmed or padded with silence to take i's length"
                                : "one take only: no other audio to pair with"},
          {"envelope", "joint-mean root-relative speed per frame, moving average over envelope_seconds"},
          {key::kOverall, dep_overall},
          {key::kTakes, dep_takes},
          {key::kOwnFollowsTruthBetterOnEveryTake, has_other ? json(every) : json(nullptr)}};
}

// The field's gesture metrics (metrics/gesture_metrics.h) of the truth, the model and the
// baselines, with speech onsets of the takes' own log-mel features (audio/onset.h) and the
// training takes' truth as the mismatched reference of FGD and diversity.
json gesture_report(const std::vector<const corpus::Take*>& takes, const corpus::Corpus& corpus,
                    const model::TrainedModel& model, const std::vector<motion::FrameMatrix>& predicted,
                    const EvaluationOptions& options, const TakeTraces& traces, std::ostream& log) {
  const double fps = model.config.corpus.fps;
  metrics::GestureInputs in;
  in.fps = fps;
  in.names = traces.names;
  auto positions = [](const std::vector<MotionTrace>& v) {
    metrics::TakePositions p;
    for (const auto& t : v) p.push_back(&t.positions);
    return p;
  };
  in.truth = positions(traces.truth);
  in.sources = {{key::kModelSource, positions(traces.own)}, {key::kMeanPose, positions(traces.mean)}};
  for (const auto* t : takes) in.onsets.push_back(audio::onset_times(t->audio, fps, model.config.audio.power, options.onset));
  std::vector<Eigen::MatrixXd> reference;
  std::vector<const motion::FrameMatrix*> other_frames;  // the training takes, for the learned FGD
  for (const auto* t : corpus.training_takes()) {
    if (std::find(takes.begin(), takes.end(), t) == takes.end()) {
      reference.push_back(metrics::root_relative_positions(t->motion, *model.representation, fps));
      other_frames.push_back(&t->motion);
    }
  }
  in.reference = pointers(reference);
  if (const auto* expmap = dynamic_cast<const motion::ExpmapRepresentation*>(model.representation.get())) {
    for (const auto& j : expmap->skeleton().joints) in.joint_names.push_back(j.name);
  }
  json out = metrics::gesture_metrics_json(in, options.gesture);
  const auto onset_keys = util::registered_options<audio::OnsetOptions>();
  for (const auto& spec : onset_keys.specs()) out["onset_options"][spec.key] = spec.get(options.onset);
  out[key::kLearnedFgd] = learned_fgd_report(options.feature_encoder, takes, other_frames, model, predicted,
                                          options.gesture, log);
  const json& s = out[key::kSources];
  const std::string L = std::to_string(options.gesture.clip_frames().front());
  auto fgd = [&](const char* who) { return format_number(at_path(s, {who, key::kFgd, L.c_str()}), 3); };
  auto bc = [&](const char* who) { return format_number(at_path(s, {who, key::kBeatConsistency, key::kOnsetToBeat}), 3); };
  auto jerk = [&](const char* who) { return format_number(at_path(s, {who, key::kKinematics, key::kMeanJerk}), 3); };
  log << "evaluate: gesture metrics: FGD(" << L << " frames) model " << fgd(key::kModelSource) << ", mismatched "
      << fgd(key::kMismatched) << ", zero velocity " << fgd(key::kZeroVelocity) << ", mean pose " << fgd(key::kMeanPose)
      << "; beat consistency (onset -> beat) truth " << bc(key::kTruth) << ", model " << bc(key::kModelSource) << ", mismatched "
      << bc(key::kMismatched) << "; mean jerk truth " << jerk(key::kTruth) << ", model " << jerk(key::kModelSource) << "\n";
  return out;
}

}  // namespace

void EvaluationOptions::validate() const {
  if (windows <= 0) {
    throw ConfigError("evaluate --windows: expected a positive window count, got " + std::to_string(windows));
  }
  realism.validate();
  gesture.validate();
  onset.validate();
}

namespace {

// The corpus evaluated: the model's own, or options.corpus (without the training corpus's
// manifest and cache, which belong to that folder); options.takes as the validation takes.
corpus::CorpusOptions evaluation_corpus(const model::TrainedModel& model, const EvaluationOptions& options) {
  corpus::CorpusOptions co = model.config.corpus;
  if (!options.corpus.empty() && options.corpus != co.folder) {
    co.folder = options.corpus;
    co.manifest.clear();   // the training corpus's manifest and cache belong to that folder
    co.cache_dir.clear();
  }
  if (co.folder.empty()) throw ConfigError("evaluate --corpus: the model's config names no corpus folder; give one");
  if (!options.takes.empty()) co.validation_takes = options.takes;
  co.audio = model.model_config.arrangement != nn::Arrangement::kMotionPretrain;
  return co;
}

// report["windows"], ["losses"], ["euler_error"]: the window losses and Martinez's Euler-angle
// error on the fixed window set (and --dump-window).
void add_window_metrics(json& report, const model::TrainedModel& model, const std::vector<const corpus::Take*>& takes,
                        const EvaluationOptions& options, std::ostream& log) {
  const double fps = model.config.corpus.fps;
  const WindowPredictions w = predict_windows(model, takes, options, log);
  report[key::kWindows] = window_set_json(w, takes, options);
  const corpus::Normalizer& mnorm = model.motion_normalizer;
  Mat baseline(w.target.rows(), w.target.cols());
  report[key::kLosses] = losses_json(metrics::window_losses(w.prediction, w.known, w.target, w.shape.predicted_frames,
                                                        metrics::AngleLoss(*model.representation, mnorm), baseline));
  const auto* expmap = dynamic_cast<const motion::ExpmapRepresentation*>(model.representation.get());
  if (expmap) {
    const metrics::EulerAngles euler(*expmap);
    Eigen::MatrixXd truth_angles;
    report[key::kEulerError] = euler_error_json(euler, mnorm, w, options, fps, truth_angles);
    if (!options.dump_window.empty()) dump_window_angles(euler, mnorm, w, truth_angles, takes, options, fps, log);
  } else {
    report[key::kEulerError] = nullptr;
    report[key::kEulerErrorSkipped] = "the " + model.representation->kind() +
                                    " representation has no joint angles (Euler error needs expmap)";
    if (!options.dump_window.empty()) log << "warning: --dump-window needs joint angles; nothing written\n";
  }
}

// report["whole_takes"], ["realism"], ["gesture_metrics"]: each take predicted whole, or why not.
void add_whole_takes(json& report, model::TrainedModel model, const corpus::Corpus& corpus,
                     const std::vector<const corpus::Take*>& takes, const EvaluationOptions& options,
                     std::ostream& log) {
  const double fps = model.config.corpus.fps;
  const bool speech = model.model_config.arrangement != nn::Arrangement::kMotionPretrain;
  const auto* expmap = dynamic_cast<const motion::ExpmapRepresentation*>(model.representation.get());
  std::string skipped;
  if (!speech) skipped = "motion pretraining model (no audio input)";
  else if (!expmap) skipped = "the " + model.representation->kind() + " representation has no skeleton for kinematics";
  else if (!options.whole_takes) skipped = "disabled (--no-whole-takes)";
  if (!skipped.empty()) {
    for (const char* part : {key::kWholeTakes, key::kRealism, key::kGestureMetrics}) report[part] = {{key::kSkipped, skipped}};
    return;
  }
  const std::optional<PoseRange> pose_range = model.pose_range;
  const PoseRange* range = pose_range ? &*pose_range : nullptr;
  log << "evaluate: predicting " << takes.size() << " whole take(s)\n";
  const std::shared_ptr<const motion::MotionRepresentation> representation = model.representation;  // keeps expmap
  // Whole takes as the run predicts them: its predict.* keys (the clamps, the pose guarantee and
  // the rest gate as trained with; one prediction per file, so the output keys do not matter).
  const config::PredictOptions predict_options = model.config.predict;
  predict::Predictor predictor(std::move(model), predict_options, options.realism, options.numerics, options.threads);
  std::vector<const audio::FeatureMatrix*> features;
  std::vector<std::string> take_names;
  for (const auto* t : takes) {
    features.push_back(&t->audio);
    take_names.push_back(t->name);
  }
  const std::vector<motion::FrameMatrix> predicted = predictor.predict(features, take_names);
  report[key::kWholeTakes] = whole_take_kinematics(takes, predicted, *expmap, fps, options);
  TakeTraces traces;
  json realism = realism_report(takes, predicted, predictor.model(), range, options, traces, log);
  realism[key::kSpeechDependence] = options.speech_dependence
                                     ? speech_dependence_report(takes, predictor, range, options, traces, log)
                                     : json{{key::kSkipped, "disabled (--no-speech-dependence)"}};
  report[key::kRealism] = realism;
  report[key::kGestureMetrics] = gesture_report(takes, corpus, predictor.model(), predicted, options, traces, log);
}

}  // namespace

json evaluate_model(const EvaluationOptions& options, std::ostream& log) {
  options.validate();
  const nn::ScopedFloatMode float_mode(options.numerics.flush_denormals, options.threads);  // nn/float_mode.h
  model::TrainedModel model = model::load_trained_model(options.model);
  model.model->set_threads(options.threads);
  const nn::Seq2SeqConfig& mc = model.model_config;
  const bool speech = mc.arrangement != nn::Arrangement::kMotionPretrain;
  const corpus::CorpusOptions co = evaluation_corpus(model, options);
  log << "evaluate: model " << model.path << " (" << nn::to_string(mc.arrangement) << ", iteration "
      << model.iteration << "), corpus " << co.folder << "\n";
  const corpus::Corpus corpus = corpus::Corpus::load(co, model.config.audio, model.representation, log);
  const std::vector<const corpus::Take*> takes = corpus.validation_takes();
  if (takes.empty()) throw DataError("corpus '" + co.folder + "': no takes to evaluate (no validation split)");

  json report;
  report["format"] = "gesturegru-evaluation";
  report["version"] = 1;
  report[key::kModel] = model::model_keys_json(mc);  // arrangement, hidden, encoder_steps, decoder_steps
  report[key::kModel].update({{key::kPath, model.path},
                          {"task", speech ? "speech" : "motion"},
                          {key::kIteration, model.iteration},
                          {key::kFps, model.config.corpus.fps},
                          {"representation", model.representation->kind()},
                          {"frozen", model.config.train.freeze},
                          {"init_decoder", model.config.train.init_decoder}});
  json take_list = json::array();
  for (const auto* t : takes) take_list.push_back({{key::kName, t->name}, {key::kFrames, t->num_frames()}});
  report[key::kCorpus] = {{key::kFolder, co.folder}, {key::kTakes, take_list}};
  add_window_metrics(report, model, takes, options, log);
  add_whole_takes(report, std::move(model), corpus, takes, options, log);
  return report;
}

}  // namespace gesturegru::evaluate
