// export_model: the graph of seq2seq_graph.cpp and its sidecar (docs/export.md, "The sidecar").
#include "gesturegru/onnx/export.h"

#include <filesystem>
#include <ostream>

#include "gesturegru/motion/bvh.h"
#include "gesturegru/motion/expmap_representation.h"
#include "gesturegru/onnx/seq2seq_graph.h"
#include "gesturegru/predict/predictor.h"
#include "gesturegru/util/atomic_file.h"
#include "gesturegru/util/error.h"

#ifndef GESTUREGRU_VERSION
#define GESTUREGRU_VERSION "unknown"
#endif

namespace gesturegru::onnx {

namespace {

using json = nlohmann::json;

template <class V>
json numbers(const V& v) {
  std::vector<double> out(static_cast<std::size_t>(v.size()));
  for (Eigen::Index i = 0; i < v.size(); ++i) out[static_cast<std::size_t>(i)] = static_cast<double>(v(i));
  return out;
}

json float_row(const nn::Matrix<float>& m) {
  return std::vector<double>(m.data(), m.data() + m.size());
}

// mean and std over every column of the file's (or the extractor's) frames; the model reads the
// kept columns, (x[kept[i]] - mean[kept[i]]) / std[kept[i]].
json normalisation_json(const corpus::Normalizer& n) {
  return {{"mean", numbers(n.mean())}, {"std", numbers(n.std())}, {"kept", n.kept()},
          {"rule", "model column i = (x[kept[i]] - mean[kept[i]]) / std[kept[i]]; back: x[kept[i]] = "
                   "y[i] * std[kept[i]] + mean[kept[i]], every other column = its mean"}};
}

json bounds_json(const Eigen::RowVectorXf& low, const Eigen::RowVectorXf& high) {
  if (low.size() == 0) return nullptr;
  return {{"low", numbers(low)}, {"high", numbers(high)}};
}

// The log-mel extractor of audio/logmel.cpp, step by step, with the run's options.
json logmel_json(const audio::LogMelOptions& o) {
  json j = o.to_json();
  j["definition"] = {
      "samples: the file's channels averaged to mono, as floats in [-1, 1] (16-bit PCM: value / 32768); any sample rate R",
      "pre-emphasis (pre_emphasis k > 0): y[0] = x[0], y[n] = x[n] - k x[n-1], in float",
      "W = round(frame_ms * R / 1000) samples; N = fft_size, or the next power of two >= W when 0",
      "frames: T = ceil(samples * fps / R); frame i is centred on sample c = round(i * R / fps) (halves up) and its "
      "window is samples [c - floor(W/2), c - floor(W/2) + W); samples outside the signal are 0 (padding zero) or "
      "mirrored without repeating the edge sample (padding reflect: x[-j] = x[j], x[n-1+j] = x[n-1-j])",
      "window: w[n] = a - (1 - a) cos(2 pi n / (W - 1)), n = 0..W-1, a = 0.54 (hamming) or 0.5 (hann); the W "
      "windowed samples are followed by N - W zeros",
      "spectrum: |X[k]|^power of the N-point real DFT, bins k = 0..N/2",
      "filters: HTK mel m(f) = 2595 log10(1 + f / 700); num_bands + 2 points p_0..p_{num_bands+1} evenly spaced in "
      "mel from low_hz to min(high_hz, R / 2), back in Hz; bin k at f = k R / N; filter b weighs bin k by "
      "max(0, min((f - p_b) / (p_{b+1} - p_b), (p_{b+2} - f) / (p_{b+2} - p_{b+1}))) "
      "(torchaudio melscale_fbanks, norm None, mel_scale htk)",
      "feature[i][b] = ln(max(sum_k weight_b(k) |X[k]|^power, log_floor))"};
  return j;
}

json window_json(const nn::Seq2SeqConfig& mc, bool speech) {
  json j = {{"encoder_steps", mc.encoder_steps}, {"decoder_steps", mc.decoder_steps}};
  if (!speech) {
    j["rule"] = "one window: the encoder reads encoder_steps normalised motion frames, known_pose is the last of them";
    return j;
  }
  j["hop"] = mc.decoder_steps;
  j["rule"] = {
      "T feature frames give windows = max(1, ceil((T - decoder_steps) / hop) + 1)",
      "padded rows: (windows - 1) * hop + encoder_steps rows of input.silence_frame, then rows "
      "[encoder_steps - decoder_steps, encoder_steps - decoder_steps + T) replaced by the T normalised, clamped "
      "feature frames",
      "window k reads padded rows [k * hop, k * hop + encoder_steps) and predicts motion frames [k * hop, k * hop + "
      "decoder_steps); frames past T are dropped",
      "known_pose of window 0 is seed_pose; of window k + 1, window k's pose of frame (k + 1) * hop - 1 after the "
      "safeguards (its last pose)",
      "each window's poses go through safeguards in order: step_clamp, motion_clamp, pose_guarantee, rest_gate"};
  return j;
}

// The reference skeleton's BVH header, "Frames: FRAMES" to be replaced by the frame count.
json bvh_header_json(const model::TrainedModel& m) {
  const auto* expmap = dynamic_cast<const motion::ExpmapRepresentation*>(m.representation.get());
  if (!expmap) return nullptr;
  const double fps = m.config.corpus.fps;
  const motion::BvhMotion rest = expmap->decode(m.motion_normalizer.denormalize(nn::Matrix<float>::Zero(1, m.motion_normalizer.model_dim())), fps);
  return motion::format_bvh_header(rest.skeleton, 1.0 / fps, "FRAMES");
}

json output_json(const model::TrainedModel& m) {
  const std::vector<std::string>& columns = m.representation->column_names();
  std::vector<std::string> model_columns;
  for (int c : m.motion_normalizer.kept()) model_columns.push_back(columns[static_cast<std::size_t>(c)]);
  return {{"representation", m.representation->to_json()},
          {"columns", columns},
          {"model_columns", model_columns},
          {"normalisation", normalisation_json(m.motion_normalizer)},
          {"units", "root positions in the reference BVH's length unit, exponential maps (axis * angle) in radians; "
                    "root_position 'velocity': per-frame displacement, summed from the reference pose's position "
                    "(docs/motion.md)"},
          {"bvh_header", bvh_header_json(m)}};
}

json model_json(const model::TrainedModel& m, std::int64_t parameters) {
  return {{"checkpoint", m.path},
          {"iteration", m.iteration},
          {"sizes", model::model_section_json(m.model_config)},
          {"parameters", parameters},
          {"fps", m.config.corpus.fps}};
}

json graph_json(const nn::Seq2SeqConfig& mc, const std::string& onnx_file) {
  const std::string input = encoder_input_name(mc.arrangement);
  return {{"file", onnx_file},
          {"opset", 13},
          {"ir_version", 7},
          {"inputs",
           {{{"name", input}, {"shape", {"batch", mc.encoder_steps, mc.input_dim}}, {"type", "float32"}},
            {{"name", kKnownPoseInput}, {"shape", {"batch", mc.motion_dim}}, {"type", "float32"}}}},
          {"outputs", {{{"name", kPosesOutput}, {"shape", {"batch", mc.decoder_steps, mc.motion_dim}}, {"type", "float32"}}}},
          {"structure", "one window: ONNX GRU encoder (deep: + middle GRU, z = e + m), decoder unrolled as "
                        "decoder_steps one-step GRU nodes with y_t = x_t + h_t W_o^T + b_o feeding step t+1; no Loop"}};
}

// The sidecar of a speech-to-motion model, its numbers from the predictor that `predict` would run.
json speech_sidecar(const predict::Predictor& p, const config::PredictOptions& options, const json& graph,
                    std::int64_t parameters) {
  const model::TrainedModel& m = p.model();
  json input = {{"kind", "logmel"},
                {"logmel", logmel_json(m.config.audio)},
                {"normalisation", normalisation_json(m.audio_normalizer)},
                {"clamp", bounds_json(p.feature_low(), p.feature_high())},
                {"silence_frame", float_row(p.silence_frame())},
                {"silence_rule", "every band at ln(log_floor), normalised and clamped: the rows before the audio"}};
  json rest = nullptr;
  if (p.rest_frames() > 0) {
    rest = {{"frames", p.rest_frames()},
            {"quiet_below", p.quiet_energy()},
            {"steady_frames", p.steady_frames()},
            {"steady_below", p.steady_spread()},
            {"rule", "with e = k * hop + encoder_steps and m(r) the mean over the bands of padded row r: window k "
                     "rests when e >= frames and m(r) < quiet_below for every r in [e - frames, e), or when "
                     "steady_frames > 0, e >= steady_frames and the population standard deviation of m(r) over "
                     "[e - steady_frames, e) (in double) is below steady_below; a resting window's poses are all "
                     "its known_pose"}};
  }
  json guarantee = {{"margin", options.pose_margin}, {"in_force", p.pose_guard()}};
  if (p.pose_guard()) {
    const metrics::PoseRange& r = *m.pose_range;
    guarantee["pose_range"] = {{"joints", r.joints},
                               {"range", numbers(r.range)},
                               {"limit", numbers(metrics::pose_limits(r, options.pose_margin))},
                               {"frames", r.frames}};
    json mean = json::array();
    for (Eigen::Index j = 0; j < r.mean.rows(); ++j) mean.push_back({r.mean(j, 0), r.mean(j, 1), r.mean(j, 2)});
    guarantee["pose_range"]["mean"] = mean;
    guarantee["rule"] =
        "a pose p (normalised) is in range when every joint j of the denormalised pose, by forward kinematics "
        "(BVH offsets; local rotation = the exp map's rotation for joints with expmap columns, the reference "
        "pose's Euler channels for the others), minus the root joint's position, lies within limit[j] of mean[j]; "
        "a pose out of range is replaced by f p, f the lower end after 8 bisection steps on [0, 1] (start keep = 0, "
        "out = 1; mid = (keep + out) / 2 in range ? keep = mid : out = mid)";
  }
  return {{"format", kSidecarFormat},
          {"version", kSidecarVersion},
          {"arrangement", nn::to_string(m.model_config.arrangement)},
          {"model", model_json(m, parameters)},
          {"onnx", graph},
          {"input", input},
          {"output", output_json(m)},
          {"window", window_json(m.model_config, true)},
          {"seed_pose", float_row(p.seed_pose())},
          {"seed_pose_source", options.seed_pose},
          {"safeguards",
           {{"step_clamp", bounds_json(p.step_low(), p.step_high())},
            {"step_clamp_rule", "a window's poses p_0..p_{To-1} in order, every normalised model column i, with "
                                "d = p_t[i] - b[i] in float, b = p_{t-1} as this clamp left it (the window's "
                                "known_pose for t = 0): p_t[i] = b[i] + low[i] where d < low[i], b[i] + high[i] "
                                "where d > high[i], else p_t[i] unchanged: each pose's change from the one before "
                                "bounded"},
            {"motion_clamp", bounds_json(p.motion_low(), p.motion_high())},
            {"motion_clamp_rule", "every normalised model column of every pose clamped to [low, high]"},
            {"pose_guarantee", guarantee},
            {"rest_gate", rest}}},
          {"predict_options", util::options_to_json(options)}};
}

json pretraining_sidecar(const model::TrainedModel& m, const json& graph, std::int64_t parameters) {
  return {{"format", kSidecarFormat},
          {"version", kSidecarVersion},
          {"arrangement", nn::to_string(m.model_config.arrangement)},
          {"model", model_json(m, parameters)},
          {"onnx", graph},
          {"input", {{"kind", "motion"}, {"normalisation", normalisation_json(m.motion_normalizer)},
                     {"rule", "seed_motion: encoder_steps motion frames normalised as output.normalisation; "
                              "known_pose: the last of them"}}},
          {"output", output_json(m)},
          {"window", window_json(m.model_config, false)},
          {"safeguards", nullptr}};
}

}  // namespace

std::string sidecar_path_for(const std::string& out) {
  std::filesystem::path p(out);
  if (p.extension() == ".onnx") return p.replace_extension(".json").string();
  return out + ".json";
}

ExportResult export_model(const std::string& run_or_checkpoint, const std::string& out,
                          const config::PredictOptions& predict, std::ostream& log) {
  ExportResult result;
  result.onnx_path = out;
  result.sidecar_path = sidecar_path_for(out);
  if (out.empty() || std::filesystem::path(out).filename().empty()) {
    throw ConfigError("export-model: OUT '" + out + "' is not a file name");
  }
  model::TrainedModel loaded = model::load_trained_model(run_or_checkpoint);
  const nn::Seq2SeqConfig mc = loaded.model_config;
  const bool speech = mc.arrangement != nn::Arrangement::kMotionPretrain;
  if (speech && predict.hop != 0 && predict.hop != mc.decoder_steps) {
    throw ConfigError("config key 'predict.hop' is " + std::to_string(predict.hop) +
                      ": the exported sidecar describes windows chained without overlap (0 or the model's " +
                      std::to_string(mc.decoder_steps) + " decoder steps)");
  }
  const std::string onnx_file = std::filesystem::path(out).filename().string();
  const json graph = graph_json(mc, onnx_file);
  std::string bytes;
  json sidecar;
  if (speech) {
    config::PredictOptions options = predict;
    options.format = "npy";  // any representation writes npy; the format plays no part in export
    options.arithmetic = nn::GruArithmetic::kFloat;  // the graph holds float weights whatever predict would run
    predict::Predictor predictor(std::move(loaded), options);
    nn::Seq2Seq<float>& network = predictor.network();
    result.parameters = network.parameter_count();
    bytes = encode_model(seq2seq_graph(network, GESTUREGRU_VERSION));
    sidecar = speech_sidecar(predictor, predict, graph, result.parameters);
  } else {
    result.parameters = loaded.model->parameter_count();
    bytes = encode_model(seq2seq_graph(*loaded.model, GESTUREGRU_VERSION));
    sidecar = pretraining_sidecar(loaded, graph, result.parameters);
  }
  result.onnx_bytes = static_cast<std::int64_t>(bytes.size());
  // The sidecar first: a graph that exists always has its description beside it.
  write_file_atomically(result.sidecar_path, sidecar.dump(1) + "\n");
  try {
    write_file_atomically(result.onnx_path, bytes);
  } catch (...) {  // no sidecar of a graph that was not written
    std::error_code ignored;
    std::filesystem::remove(result.sidecar_path, ignored);
    throw;
  }
  log << "export-model: wrote " << result.onnx_path << " (" << result.onnx_bytes << " bytes, " << result.parameters
      << " parameters, " << nn::to_string(mc.arrangement) << ") and " << result.sidecar_path << "\n";
  return result;
}

}  // namespace gesturegru::onnx
