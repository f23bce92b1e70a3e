// The speech-to-motion pipeline cases: predict, logmel, bvh, render and stream, on synthetic
// inputs written to the run's temporary folder.
#include "cases.h"
#include "harness.h"

#include "gesturegru/audio/audio_file.h"
#include "gesturegru/audio/logmel.h"
#include "gesturegru/corpus/normalizer.h"
#include "gesturegru/corpus/synthetic.h"
#include "gesturegru/motion/bvh.h"
#include "gesturegru/motion/expmap_representation.h"
#include "gesturegru/nn/kernel_level.h"
#include "gesturegru/render/figure_loader.h"
#include "gesturegru/render/renderer.h"
#include "gesturegru/predict/motion_stream_writer.h"
#include "gesturegru/predict/predictor.h"
#include "gesturegru/predict/stream_predictor.h"
#include "gesturegru/model/trained_model.h"
#include "gesturegru/util/error.h"

#include <chrono>
#include <cmath>
#include <filesystem>
#include <iostream>
#include <numeric>
#include <sstream>
#include <streambuf>
#include <thread>

namespace gesturegru::bench {

namespace fs = std::filesystem;

namespace {

constexpr int kSampleRate = 44100;  // the Trinity recordings' rate

std::string wav_path(const BenchOptions& o) { return (fs::path(o.work_dir) / "speech.wav").string(); }
std::string long_bvh_path(const BenchOptions& o) { return (fs::path(o.work_dir) / "long.bvh").string(); }

// Options of one synthetic take of `seconds` (out_dir is required by validate(); synthesize_take
// writes nothing).
gesturegru::corpus::SyntheticCorpusOptions one_take(const BenchOptions& o, double seconds) {
  gesturegru::corpus::SyntheticCorpusOptions synthetic;
  synthetic.out_dir = o.work_dir;
  synthetic.takes = 1;
  synthetic.validation_takes = 0;
  synthetic.seconds = seconds;
  return synthetic;
}

// The synthetic upper-body skeleton has 14 joints (3 root position + 14 * 3 = 45 expmap dims); the
// paper's motion vector has 54. A finger chain below RightHand (the last joint, so that the
// depth-first order holds) with one rotating joint per missing 3 dims gives exactly `motion_dim`.
gesturegru::motion::BvhMotion with_motion_dims(gesturegru::motion::BvhMotion m, int motion_dim) {
  using gesturegru::motion::Channel;
  auto& joints = m.skeleton.joints;
  const int extra = (motion_dim - 3) / 3 - static_cast<int>(joints.size());
  if (joints.empty() || joints.back().name != "RightHand" || extra < 0 || (motion_dim - 3) % 3 != 0) {
    throw RuntimeFailure("the synthetic skeleton (" + std::to_string(joints.size()) + " joints, last '" +
                         (joints.empty() ? std::string() : joints.back().name) +
                         "', expected 'RightHand') cannot be extended to " + std::to_string(motion_dim) + " dims");
  }
  const Eigen::Index old_cols = m.frames.cols();
  m.frames.conservativeResize(Eigen::NoChange, old_cols + 3 * extra);
  for (int k = 0; k < extra; ++k) {
    gesturegru::motion::Joint finger;
    finger.name = "RightHandIndex" + std::to_string(k + 1);
    finger.parent = static_cast<int>(joints.size()) - 1;
    finger.offset = Eigen::Vector3d(-4, 0, 0);
    finger.channels = {Channel::kZrotation, Channel::kXrotation, Channel::kYrotation};
    finger.first_channel = m.skeleton.num_channels();
    finger.has_end_site = k + 1 == extra;
    finger.end_site = Eigen::Vector3d(-3, 0, 0);
    joints.back().has_end_site = false;
    joints.push_back(finger);
    for (Eigen::Index f = 0; f < m.frames.rows(); ++f) {
      const double t = static_cast<double>(f) * m.frame_time;
      for (int a = 0; a < 3; ++a) {
        m.frames(f, finger.first_channel + a) = 10.0 * std::sin(2.0 * M_PI * (0.3 + 0.1 * a + 0.05 * k) * t + a + k);
      }
    }
  }
  return m;
}

// A paper-size shallow speech-to-motion model (Seq2SeqConfig::paper, random weights) with what
// predict needs around it, built as load_trained_model would from a checkpoint: the default config
// (50 fps, 27 log-mel bands), an expmap representation of the synthetic skeleton (54 dims) and
// normalisers fitted on 20 s of synthetic motion and speech-like audio.
gesturegru::model::TrainedModel make_paper_model(const BenchOptions& o) {
  namespace corpus = gesturegru::corpus;
  gesturegru::model::TrainedModel tm;
  tm.path = "(bench: random-initialised paper-size model)";
  tm.model_config = nn::Seq2SeqConfig::paper(nn::Arrangement::kSpeechShallow);
  const std::string reference = (fs::path(o.work_dir) / "reference.bvh").string();
  gesturegru::motion::write_bvh(reference,
      with_motion_dims(corpus::synthesize_take(one_take(o, 20), 0).motion, tm.model_config.motion_dim));
  tm.representation = gesturegru::motion::create_representation(reference, tm.config.motion);
  tm.motion_normalizer = corpus::Normalizer::fit_matrix(tm.representation->load(reference, tm.config.corpus.fps));
  const gesturegru::audio::LogMelExtractor extractor(tm.config.audio, kSampleRate);
  tm.audio_normalizer =
      corpus::Normalizer::fit_matrix(extractor.compute(gesturegru::audio::make_test_signal(20.0, kSampleRate, 2)));
  if (tm.motion_normalizer.model_dim() != tm.model_config.motion_dim ||
      tm.audio_normalizer.model_dim() != tm.model_config.input_dim) {
    throw RuntimeFailure("the synthetic data give " + std::to_string(tm.motion_normalizer.model_dim()) +
                         " motion and " + std::to_string(tm.audio_normalizer.model_dim()) +
                         " audio dims, the paper-size model has " + std::to_string(tm.model_config.motion_dim) +
                         " and " + std::to_string(tm.model_config.input_dim));
  }
  tm.config.model = tm.model_config;
  tm.model = std::make_unique<nn::Seq2Seq<float>>(tm.model_config);
  Rng rng(1);
  tm.model->initialize(rng);
  return tm;
}

// Discards what is written (the stream case formats BVH lines as predict --stream does).
struct NullBuffer : std::streambuf {
  int overflow(int c) override { return c; }
  std::streamsize xsputn(const char*, std::streamsize n) override { return n; }
};

// "compute_ms_p50", "compute_ms_p99" and "compute_ms_mean" of the windows' compute seconds.
nlohmann::json compute_ms(const std::vector<double>& compute) {
  return {{"compute_ms_p50", 1e3 * quantile(compute, 0.5)},
          {"compute_ms_p99", 1e3 * quantile(compute, 0.99)},
          {"compute_ms_mean",
           compute.empty() ? 0.0 : 1e3 * std::accumulate(compute.begin(), compute.end(), 0.0) / compute.size()}};
}

constexpr std::size_t kPiece = 441;  // 10 ms of the stream case's 44.1 kHz signal

}  // namespace

// The speech-like WAV of the predict and logmel cases (16-bit PCM mono at 44.1 kHz): a harmonic
// series on a gliding pitch with a syllable-rate envelope, a chirp and noise (audio::make_test_signal).
nlohmann::json write_test_wav(const BenchOptions& o) {
  gesturegru::audio::write_wav(wav_path(o), gesturegru::audio::make_test_signal(o.predict_minutes * 60.0, kSampleRate),
                               kSampleRate);
  return nlohmann::json::object();
}

// The long BVH of the bvh case: a 60 s synthetic take (synthetic skeleton, 45 channels, 59.94 fps)
// repeated to `bvh_frames` frames (the values are what matters for parsing, not continuity).
nlohmann::json write_long_bvh(const BenchOptions& o) {
  namespace motion = gesturegru::motion;
  const motion::BvhMotion take = gesturegru::corpus::synthesize_take(one_take(o, 60), 0).motion;
  motion::BvhMotion long_take;
  long_take.skeleton = take.skeleton;
  long_take.frame_time = take.frame_time;
  long_take.frames.resize(o.bvh_frames, take.frames.cols());
  for (int f = 0; f < o.bvh_frames; ++f) long_take.frames.row(f) = take.frames.row(f % take.num_frames());
  motion::write_bvh(long_bvh_path(o), long_take);
  return nlohmann::json::object();
}

nlohmann::json run_predict_case(const BenchOptions& o) {
  const std::string wav = wav_path(o);
  model::TrainedModel tm = make_paper_model(o);
  const std::int64_t parameters = tm.model->parameter_count();
  const config::PredictOptions predict_options = tm.config.predict;  // defaults: BVH at 50 fps, hop = To
  predict::Predictor predictor(std::move(tm), predict_options, {}, nn::NumericsOptions{o.flush_denormals});

  // End to end, as the predict executable runs after loading the model: one run (a 10-minute file
  // is ~1500 windows, so first-call allocations do not matter and a warm-up would double the time).
  const std::string out_dir = (fs::path(o.work_dir) / "predicted").string();
  std::ostringstream log;
  predict::PredictReport report;
  const double end_to_end = time_once([&] { report = predictor.run({wav}, out_dir, log, /*quiet=*/true); });
  if (report.succeeded() != 1 || report.files.size() != 1) {
    throw RuntimeFailure("predict on '" + wav + "' failed: " +
                         (report.files.empty() ? log.str() : report.files[0].error));
  }
  const predict::PredictedFile& done = report.files[0];
  const double end_to_end_peak = peak_rss_mb();  // model set-up and run(), before the parts below

  // The parts, one run each, in the order run() does them.
  gesturegru::audio::AudioClip clip;
  const double read_s = time_once([&] { clip = gesturegru::audio::read_audio(wav); });
  gesturegru::audio::FeatureMatrix features;
  const double logmel_s = time_once([&] { features = predictor.features(clip); });
  gesturegru::motion::FrameMatrix frames;
  const double model_s = time_once([&] { frames = predictor.predict(features, wav); });
  const std::string bvh = (fs::path(o.work_dir) / "model-part.bvh").string();
  const double write_s = time_once([&] { predictor.write(frames, bvh, wav); });

  const double audio_s = clip.duration_seconds();
  nlohmann::json j = {
      {"audio_seconds", audio_s}, {"sample_rate", clip.sample_rate}, {"wav_mb", file_mb(wav)},
      {"parameters", parameters}, {"hop", predictor.hop()}, {"model_frames", done.model_frames},
      {"windows", done.windows}, {"bvh_mb", file_mb(done.output)}, {"end_to_end_s", end_to_end},
      {"end_to_end_rtf", audio_s / end_to_end}, {"end_to_end_peak_rss_mb", end_to_end_peak},
      {"read_audio_s", read_s}, {"logmel_s", logmel_s}, {"model_s", model_s}, {"model_rtf", audio_s / model_s},
      {"write_bvh_s", write_s}};
  j.update(gesturegru::model::model_section_json(predictor.model().model_config));
  std::cerr << "predict: " << audio_s << " s of audio end to end in " << end_to_end << " s ("
            << audio_s / end_to_end << "x real time); model part " << model_s << " s (" << audio_s / model_s
            << "x), read " << read_s << " s, log-mel " << logmel_s << " s, BVH write " << write_s << " s\n";

  // The same with predict.arithmetic = bfloat16 (the same random weights), where the CPU has it:
  // its times and how far its motion is from the float motion above.
  nlohmann::json bf = {{"available", nn::cpu_has_bfloat16_arithmetic()}};
  if (nn::cpu_has_bfloat16_arithmetic()) {
    config::PredictOptions bf_options = predict_options;
    bf_options.arithmetic = nn::GruArithmetic::kBfloat16;
    predict::Predictor bf_predictor(make_paper_model(o), bf_options, {}, nn::NumericsOptions{o.flush_denormals});
    predict::PredictReport bf_report;
    const double bf_end_to_end = time_once([&] { bf_report = bf_predictor.run({wav}, out_dir, log, /*quiet=*/true); });
    if (bf_report.succeeded() != 1) throw RuntimeFailure("bfloat16 predict on '" + wav + "' failed: " + log.str());
    gesturegru::motion::FrameMatrix bf_frames;
    const double bf_model_s = time_once([&] { bf_frames = bf_predictor.predict(features, wav); });
    // Largest difference per kind of column over the first window (from the same seed pose): the
    // random weights' chained windows drift without bound, so the whole take says nothing here
    // (docs/predict.md has the figures of a trained model over whole takes).
    const auto& columns = predictor.model().representation->column_names();
    const Eigen::Index first = std::min<Eigen::Index>(frames.rows(), predictor.model().model_config.decoder_steps);
    double rotation = 0, position = 0;
    for (Eigen::Index c = 0; c < frames.cols(); ++c) {
      const double d = (bf_frames.col(c).head(first) - frames.col(c).head(first)).cwiseAbs().maxCoeff();
      double& worst = columns[static_cast<std::size_t>(c)].find("position") != std::string::npos ? position : rotation;
      worst = std::max(worst, d);
    }
    bf.update({{"end_to_end_s", bf_end_to_end}, {"end_to_end_rtf", audio_s / bf_end_to_end},
               {"model_s", bf_model_s}, {"model_rtf", audio_s / bf_model_s},
               {"end_to_end_speedup", end_to_end / bf_end_to_end}, {"model_speedup", model_s / bf_model_s},
               {"first_window_max_rotation_difference_rad", rotation},
               {"first_window_max_position_difference", position}});
    std::cerr << "predict bfloat16: end to end " << bf_end_to_end << " s (" << end_to_end / bf_end_to_end
              << "x float), model part " << bf_model_s << " s (" << model_s / bf_model_s
              << "x); largest difference to float in the first window: rotation " << rotation << " rad, root position " << position << "\n";
  }
  j["bfloat16"] = bf;
  return j;
}

namespace {

using Clock = std::chrono::steady_clock;

// Compute per window over the long signal, fed as fast as the model takes it (hop 20).
nlohmann::json stream_throughput(const BenchOptions& o, gesturegru::predict::Predictor& predictor, std::ostream& null_out) {
  const double fps = predictor.model_fps();
  const std::vector<float> signal = gesturegru::audio::make_test_signal(o.predict_minutes * 60.0, kSampleRate);
  predict::StreamPredictor stream(predictor, kSampleRate);
  predict::MotionStreamWriter writer(null_out, "bench", "bvh", predictor.model());
  std::vector<double> compute;
  compute.reserve(static_cast<std::size_t>(o.predict_minutes * 60 * fps / predictor.hop()) + 2);
  stream.on_window = [&](const predict::StreamWindow& w) { compute.push_back(w.compute_seconds); };
  const auto start = Clock::now();
  for (std::size_t done = 0; done < signal.size(); done += kPiece) {
    stream.push(signal.data() + done, std::min(kPiece, signal.size() - done), writer);
  }
  stream.finish(writer);
  const double total = std::chrono::duration<double>(Clock::now() - start).count();
  const double hop_s = predictor.hop() / fps;
  nlohmann::json j = {{"latency_stream_seconds", static_cast<double>(signal.size()) / kSampleRate},
                      {"hop", predictor.hop()}, {"windows", stream.windows_run()}, {"frames", stream.frames_written()},
                      {"total_s", total}, {"rtf", static_cast<double>(signal.size()) / kSampleRate / total},
                      {"compute_ms_max", 1e3 * quantile(compute, 1.0)},
                      {"compute_share_of_hop_p50", quantile(compute, 0.5) / hop_s},
                      {"compute_share_of_hop_p99", quantile(compute, 0.99) / hop_s}};
  j.update(compute_ms(compute));
  std::cerr << "stream: " << stream.windows_run() << " windows, compute per window p50 "
            << j["compute_ms_p50"].get<double>() << " ms, p99 " << j["compute_ms_p99"].get<double>() << " ms\n";
  return j;
}

// Real-time pace at one join and hop: lag from a frame's time in the audio to the frame being written.
nlohmann::json paced_stream(const BenchOptions& o, const gesturegru::config::PredictOptions& options, const std::string& join,
                            int hop, const std::vector<float>& signal, std::ostream& null_out) {
  config::PredictOptions hop_options = options;
  hop_options.hop = hop;
  hop_options.join = config::parse_window_join(join);
  predict::Predictor hop_predictor(make_paper_model(o), hop_options, {}, nn::NumericsOptions{o.flush_denormals});
  const double fps = hop_predictor.model_fps();
  predict::StreamPredictor stream(hop_predictor, kSampleRate);
  predict::MotionStreamWriter writer(null_out, "bench", "bvh", hop_predictor.model());
  std::vector<double> lag, compute;
  lag.reserve(static_cast<std::size_t>(o.stream_seconds * fps) + 2);
  compute.reserve(static_cast<std::size_t>(o.stream_seconds * fps / hop) + 2);
  Clock::time_point t0;
  double first_frame = -1;
  stream.on_window = [&](const predict::StreamWindow& w) {
    compute.push_back(w.compute_seconds);
    const double written = std::chrono::duration<double>(w.written - t0).count();
    if (w.frames > 0 && w.first_frame == 0) first_frame = written;
    // A live source delivers the sample at time t at t0 + t.
    for (long long f = w.first_frame; f < w.first_frame + w.frames; ++f) lag.push_back(written - f / fps);
  };
  t0 = Clock::now();
  for (std::size_t done = 0, piece = 0; done < signal.size(); done += kPiece, ++piece) {
    // Piece p holds samples up to (p + 1) 10 ms: it is delivered then.
    std::this_thread::sleep_until(t0 + std::chrono::microseconds(static_cast<long long>(10000 * (piece + 1))));
    stream.push(signal.data() + done, std::min(kPiece, signal.size() - done), writer);
  }
  stream.finish(writer);
  // The target: every frame written within the hop plus 100 ms of its time.
  const double bound = hop / fps + 0.1;
  const double within =
      lag.empty() ? 0.0 : static_cast<double>(std::count_if(lag.begin(), lag.end(), [&](double l) { return l <= bound; })) /
                              static_cast<double>(lag.size());
  nlohmann::json h = {
      {"join", join}, {"join_blend", hop_options.join_blend}, {"hop", hop}, {"windows", stream.windows_run()},
      {"first_frame_delay_ms", 1e3 * first_frame}, {"lag_ms_min", 1e3 * quantile(lag, 0.0)},
      {"lag_ms_p50", 1e3 * quantile(lag, 0.5)}, {"lag_ms_p99", 1e3 * quantile(lag, 0.99)},
      {"lag_ms_max", 1e3 * quantile(lag, 1.0)}, {"lag_within_hop_plus_100ms", within},
      {"wall_s", std::chrono::duration<double>(Clock::now() - t0).count()}};
  h.update(compute_ms(compute));
  std::cerr << "stream: " << join << " hop " << hop << ": first frame after " << h["first_frame_delay_ms"].get<double>()
            << " ms, lag p50 " << h["lag_ms_p50"].get<double>() << " ms, max " << h["lag_ms_max"].get<double>()
            << " ms, compute p50 " << h["compute_ms_p50"].get<double>() << " ms\n";
  return h;
}

}  // namespace

nlohmann::json run_stream_case(const BenchOptions& o) {
  nlohmann::json j;
  j["load_average_before"] = load_average();
  model::TrainedModel tm = make_paper_model(o);
  config::PredictOptions options = tm.config.predict;
  predict::Predictor predictor(std::move(tm), options, {}, nn::NumericsOptions{o.flush_denormals});
  NullBuffer null_buffer;
  std::ostream null_out(&null_buffer);
  j.update(stream_throughput(o, predictor, null_out));

  const std::vector<float> signal = gesturegru::audio::make_test_signal(o.stream_seconds, kSampleRate, 3);
  j["paced_stream_seconds"] = o.stream_seconds;
  j["sample_rate"] = kSampleRate;
  nlohmann::json hops = nlohmann::json::array();
  for (const std::string join : {"crossfade", "newest"}) {
    for (int hop : {20, 10, 5}) hops.push_back(paced_stream(o, options, join, hop, signal, null_out));
  }
  j["paced"] = hops;
  j["load_average_after"] = load_average();
  j["peak_rss_mb"] = peak_rss_mb();
  return j;
}

nlohmann::json run_logmel_case(const BenchOptions& o) {
  const std::string wav = wav_path(o);
  gesturegru::audio::AudioClip clip;
  const Timing read = time_it(
      o.iterations, [&] { clip = gesturegru::audio::read_audio(wav); }, [&] { clip = {}; });
  const gesturegru::audio::LogMelExtractor extractor(gesturegru::audio::LogMelOptions{}, clip.sample_rate);
  gesturegru::audio::FeatureMatrix features;
  const Timing compute = time_it(o.iterations, [&] { features = extractor.compute(clip.samples); });
  const double audio_s = clip.duration_seconds();
  const nlohmann::json j = {
      {"audio_seconds", audio_s}, {"sample_rate", clip.sample_rate}, {"wav_mb", file_mb(wav)},
      {"frames", features.rows()}, {"bands", features.cols()}, {"read_audio_s", read.mean},
      {"read_audio_rtf", audio_s / read.mean}, {"compute_s", compute.mean}, {"compute_s_best", compute.best},
      {"compute_rtf", audio_s / compute.mean}};
  std::cerr << "logmel: " << audio_s << " s of audio: read " << read.mean << " s (" << audio_s / read.mean
            << "x), compute " << compute.mean << " s (" << audio_s / compute.mean << "x real time)\n";
  return j;
}

nlohmann::json run_bvh_case(const BenchOptions& o) {
  namespace motion = gesturegru::motion;
  const std::string path = long_bvh_path(o);
  const double mb = file_mb(path);
  motion::BvhMotion read;
  const Timing parse = time_it(o.iterations, [&] { read = motion::read_bvh(path); }, [&] { read = {}; });
  if (read.num_frames() != o.bvh_frames) {
    throw RuntimeFailure("'" + path + "' read back " + std::to_string(read.num_frames()) + " frames, wrote " +
                         std::to_string(o.bvh_frames));
  }
  // Every joint, absolute root position: the default representation; the file is its own reference.
  const motion::ExpmapRepresentation representation(read, motion::RepresentationOptions{}, path);
  motion::FrameMatrix encoded;
  const Timing encode = time_it(o.iterations, [&] { encoded = representation.encode(read, 50.0, path); });
  const nlohmann::json j = {
      {"frames", o.bvh_frames}, {"channels", read.frames.cols()}, {"fps", read.fps()}, {"mb", mb},
      {"read_s", parse.mean}, {"read_s_best", parse.best}, {"read_mb_per_s", mb / parse.mean},
      {"read_frames_per_s", o.bvh_frames / parse.mean}, {"encode_s", encode.mean},
      {"encode_frames_per_s", o.bvh_frames / encode.mean}, {"encoded_frames", encoded.rows()},
      {"encoded_dims", encoded.cols()}};
  std::cerr << "bvh: " << o.bvh_frames << " frames, " << mb << " MB: read_bvh " << parse.mean << " s ("
            << mb / parse.mean << " MB/s, " << o.bvh_frames / parse.mean << " frames/s), expmap encode "
            << encode.mean << " s\n";
  return j;
}

// render: a 60 s synthetic take at 50 fps and its speech WAV (written first, not timed) drawn as
// render-motion does (read the BVH, forward kinematics, Cairo, libx264 + AAC, mux) at 640x480.
nlohmann::json run_render_case(const BenchOptions& o) {
  gesturegru::corpus::SyntheticCorpusOptions synthetic = one_take(o, 60);
  synthetic.motion_fps = 50;
  const auto take = gesturegru::corpus::synthesize_take(synthetic, 0);
  const std::string dir = o.work_dir, bvh = dir + "/render.bvh", wav = dir + "/render.wav", mp4 = dir + "/render.mp4";
  gesturegru::motion::write_bvh(bvh, take.motion);
  gesturegru::audio::write_wav(wav, take.audio, synthetic.sample_rate);
  gesturegru::render::RenderOptions options;  // 640x480, the take's 50 fps
  options.audio = wav;
  std::ostringstream log;
  gesturegru::render::RenderResult r;
  const double seconds = time_once([&] {
    r = gesturegru::render::render({gesturegru::render::load_figure(bvh)}, options, mp4, log);
  });
  const nlohmann::json j = {
      {"frames", r.frames}, {"fps", r.fps}, {"size", std::to_string(r.width) + "x" + std::to_string(r.height)},
      {"video_s", r.seconds}, {"render_s", seconds}, {"real_time_factor", r.seconds / seconds},
      {"mp4_mb", file_mb(mp4)}};
  std::cerr << "render: " << r.seconds << " s of 50 fps motion + speech to a 640x480 MP4 in " << seconds << " s ("
            << r.seconds / seconds << "x real time)\n";
  return j;
}

}  // namespace gesturegru::bench
