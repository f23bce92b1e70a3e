// export-model end to end: tiny trained models (shallow, deep with a frozen pretrained decoder,
// motion pretraining) exported, the files checked by ONNX's own checker (Debian's python3-onnx),
// run in ONNX Runtime (onnxruntime-node) by the reference host tests/onnx/host.js and compared with
// the toolkit: one window against Seq2Seq::forward, a whole chained take against `predict`.
// Hostile inputs: truncated and foreign checkpoints exit 2 and write nothing.
#include <gtest/gtest.h>

#include <cstring>
#include <filesystem>
#include <fstream>

#include "common/process.h"
#include "common/test_util.h"
#include "common/tiny_model.h"
#include "gesturegru/audio/audio_file.h"
#include "gesturegru/motion/bvh.h"
#include "gesturegru/onnx/export.h"
#include "gesturegru/onnx/seq2seq_graph.h"
#include "gesturegru/model/checkpoint.h"
#include "gesturegru/predict/predictor.h"
#include "gesturegru/util/npy.h"
#include "gesturegru/util/rng.h"

namespace gesturegru::onnx {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using Mat = nn::Matrix<float>;
using train::Task;

std::string quoted(const std::string& s) { return "'" + s + "'"; }

// The onnxruntime-node package folder tools/setup.sh installs (or GESTUREGRU_ONNXRUNTIME_NODE).
std::string onnxruntime_package() {
  if (const char* env = std::getenv("GESTUREGRU_ONNXRUNTIME_NODE"); env && *env) return env;
  return testing::source_dir() + "/.node/node_modules/onnxruntime-node";
}

// Why ONNX Runtime cannot be used here, or "" when it can.
std::string onnxruntime_missing() {
  if (!testing::have_program("node")) return "Node.js (node) is not installed: run tools/setup.sh";
  if (!fs::exists(onnxruntime_package() + "/package.json")) {
    return "onnxruntime-node is not installed at " + onnxruntime_package() + ": run tools/setup.sh";
  }
  return "";
}

#define REQUIRE_ONNXRUNTIME()                                                  \
  do {                                                                         \
    const std::string why = onnxruntime_missing();                             \
    if (!why.empty()) GTEST_SKIP() << "ONNX Runtime check skipped: " << why;   \
  } while (0)

// node host.js ARGS with the package; the exit code and the output (stdout + stderr).
testing::ProcessResult run_host(const std::string& args, const testing::TempDir& dir) {
  return testing::run_shell("GESTUREGRU_ONNXRUNTIME_NODE=" + quoted(onnxruntime_package()) + " node " +
                                quoted(testing::source_dir() + "/tests/onnx/host.js") + " " + args,
                            dir.file("host.log"));
}

std::vector<float> read_floats(const std::string& path) {
  const std::string bytes = testing::slurp(path);
  std::vector<float> v(bytes.size() / sizeof(float));
  std::memcpy(v.data(), bytes.data(), v.size() * sizeof(float));
  return v;
}

void write_floats(const std::string& path, const float* data, std::size_t n) {
  std::ofstream out(path, std::ios::binary);
  out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(n * sizeof(float)));
}

// A copy of `run_dir`'s checkpoint at `path` whose motion statistics `edit` has changed (the step
// range narrowed or removed): a model whose safeguards differ, the weights the same.
template <class Edit>
void write_edited_checkpoint(const std::string& run_dir, const std::string& path, Edit edit) {
  model::Checkpoint checkpoint = model::read_checkpoint(model::resolve_checkpoint(run_dir));
  edit(checkpoint.header["normalisation"]["motion"]);
  model::write_checkpoint(path, checkpoint);
}

testing::ProcessResult export_model_process(const std::vector<std::string>& args, const std::string& log) {
  std::vector<std::string> argv = {testing::executable("export-model")};
  argv.insert(argv.end(), args.begin(), args.end());
  return testing::run_process(argv, log);
}

class OnnxExport : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = new std::string((fs::temp_directory_path() / ("gesturegru-onnx-suite-" + std::to_string(::getpid()))).string());
    testing::write_tiny_corpus(*root_ + "/corpus");
    testing::train_tiny_model(Task::kSpeech, *root_ + "/corpus", run("shallow"), 120);
    testing::train_tiny_model(Task::kMotion, *root_ + "/corpus", run("motion"), 20);
    testing::train_tiny_model(Task::kSpeech, *root_ + "/corpus", run("deep"), 40,
                              {{"model.arrangement", "speech_deep"},
                               {"train.init_decoder", run("motion")},
                               {"train.freeze", json::array({"decoder"})}});
  }
  static void TearDownTestSuite() {
    std::error_code ec;
    fs::remove_all(*root_, ec);
    delete root_;
  }
  static std::string run(const std::string& name) { return *root_ + "/" + name; }

  // export-model RUN DIR/NAME.onnx [--set ...]: asserts exit 0 and both files.
  static std::string exported(const std::string& run_dir, const testing::TempDir& dir, const std::string& name,
                              const std::vector<std::string>& sets = {}) {
    const std::string out = dir.file(name + ".onnx");
    std::vector<std::string> args = {run_dir, out};
    for (const std::string& s : sets) args.insert(args.end(), {"--set", s});
    const testing::ProcessResult r = export_model_process(args, dir.file(name + ".log"));
    EXPECT_EQ(r.exit_code, 0) << r.output;
    EXPECT_TRUE(fs::exists(out));
    EXPECT_TRUE(fs::exists(dir.file(name + ".json")));
    return out;
  }

  static std::string* root_;
};
std::string* OnnxExport::root_ = nullptr;

TEST_F(OnnxExport, FilesPassTheOnnxChecker) {
  if (testing::run_shell("/usr/bin/python3 -c 'import onnx'").exit_code != 0) {
    GTEST_SKIP() << "ONNX checker skipped: Debian's python3-onnx is not installed (tools/setup.sh installs it)";
  }
  testing::TempDir dir;
  for (const std::string name : {"shallow", "deep", "motion"}) {
    const std::string out = exported(run(name), dir, name);
    const testing::ProcessResult r = testing::run_shell(
        "/usr/bin/python3 -c 'import onnx, sys; m = onnx.load(sys.argv[1]); onnx.checker.check_model(m, full_check=True); "
        "print(m.opset_import[0].version, len(m.graph.node))' " + quoted(out), dir.file("checker.log"));
    EXPECT_EQ(r.exit_code, 0) << name << ": " << r.output;
    const model::TrainedModel model = model::load_trained_model(run(name));
    // Transpose, encoder GRU, (deep: Reshape, middle GRU, Add), Reshape, To x (GRU, MatMul, Add, Add), Concat, Transpose.
    const int nodes = 5 + (name == "deep" ? 3 : 0) + 4 * model.model_config.decoder_steps;
    EXPECT_NE(r.output.find("13 " + std::to_string(nodes)), std::string::npos) << name << ": " << r.output;
  }
}

// One window of every arrangement in ONNX Runtime against Seq2Seq::forward, on random
// normalised inputs, three windows as one batch.
TEST_F(OnnxExport, WindowGraphMatchesTheNetworkInOnnxRuntime) {
  REQUIRE_ONNXRUNTIME();
  testing::TempDir dir;
  for (const std::string name : {"shallow", "deep", "motion"}) {
    const std::string out = exported(run(name), dir, name);
    model::TrainedModel model = model::load_trained_model(run(name));
    const nn::Seq2SeqConfig& c = model.model_config;
    const int B = 3;
    Rng rng(7);
    Mat x(B * c.encoder_steps, c.input_dim), known(B, c.motion_dim);  // batch-major
    for (Eigen::Index i = 0; i < x.size(); ++i) x.data()[i] = static_cast<float>(rng.uniform(-2, 2));
    for (Eigen::Index i = 0; i < known.size(); ++i) known.data()[i] = static_cast<float>(rng.uniform(-2, 2));
    const Mat expected = model.model->forward(x, known);  // B*To x D
    write_floats(dir.file("x.f32"), x.data(), static_cast<std::size_t>(x.size()));
    write_floats(dir.file("known.f32"), known.data(), static_cast<std::size_t>(known.size()));
    const testing::ProcessResult r =
        run_host("window --model " + quoted(out) + " --input " + quoted(dir.file("x.f32")) + " --known " +
                     quoted(dir.file("known.f32")) + " --batch 3 --din " + std::to_string(c.input_dim) + " --out " +
                     quoted(dir.file("y.f32")),
                 dir);
    ASSERT_EQ(r.exit_code, 0) << r.output;
    const std::vector<float> got = read_floats(dir.file("y.f32"));
    ASSERT_EQ(got.size(), static_cast<std::size_t>(expected.size())) << name;
    double worst = 0, spread = 0;
    for (Eigen::Index i = 0; i < expected.size(); ++i) {
      worst = std::max(worst, std::abs(static_cast<double>(got[static_cast<std::size_t>(i)]) - expected.data()[i]));
      spread = std::max(spread, std::abs(static_cast<double>(expected.data()[i]) - known.data()[i % c.motion_dim]));
    }
    EXPECT_LT(worst, 1e-5) << name << ": largest difference of a normalised pose value";
    EXPECT_GT(spread, 1e-3) << name << ": the decoder should move away from the known pose";
  }
}

// What host.js gave against `predict --format npy` over one chained take.
struct TakeComparison {
  std::int64_t frames = 0;
  double rotation = 0;     // largest joint rotation difference (radians)
  double position = 0;     // largest root position difference
  double features = 0;     // largest log-mel difference, host.js against the toolkit
  double moved = 0;        // largest frame-to-frame change of a rotation in predict's take
  int still_frames = 0;    // predict's frames equal to the one before (the rest gate)
  int still_tail = 0;      // the same among the last 50 frames
  int guarded = -1;        // poses the host's pose guarantee pulled back into range
  int stepped = -1;        // poses the host's step clamp changed
  double unstepped = -1;   // with `without_step_clamp`: the largest joint rotation difference of the
                           // host run on the sidecar with its step_clamp removed (else -1)
  std::vector<float> predicted;
};

// Exports `run_dir` (a run or a checkpoint) with predict.pose_margin = `margin` as DIR/NAME.onnx,
// predicts `wav` with the same key and runs host.js on it; with `without_step_clamp` also host.js
// on a copy of the sidecar whose step_clamp is null (the host without the step clamp, a negative
// control). Fails the test on any step that fails.
void compare_take(const std::string& run_dir, const std::string& wav, const std::string& margin,
                  const testing::TempDir& dir, const std::string& name, TakeComparison& c,
                  bool without_step_clamp = false);

// A whole take (speech, two seconds of digital silence for the rest gate, speech again, steady
// noise for the rest gate's steady rule) through
// host.js (its own WAV reading and log-mel, the sidecar's chaining and safeguards) against
// `predict --format npy`, with the pose guarantee at its default (it acts on this take) and off.
TEST_F(OnnxExport, ChainedTakeMatchesPredictInOnnxRuntime) {
  REQUIRE_ONNXRUNTIME();
  testing::TempDir dir;
  std::vector<float> speech = audio::make_test_signal(6, testing::kTinyCorpusRate, 3);
  speech.resize(speech.size() + 2 * testing::kTinyCorpusRate, 0.0f);
  const std::vector<float> more = audio::make_test_signal(4, testing::kTinyCorpusRate, 4);
  speech.insert(speech.end(), more.begin(), more.end());
  Rng noise(11);  // then 4.5 s of steady white noise, which rests once 3 s of it have been heard
  for (int i = 0; i < 9 * testing::kTinyCorpusRate / 2; ++i) speech.push_back(static_cast<float>(noise.uniform(-0.05, 0.05)));
  const std::string wav = dir.file("talk.wav");
  audio::write_wav(wav, speech, testing::kTinyCorpusRate);

  TakeComparison with, without;
  {
    SCOPED_TRACE("pose guarantee at its default");
    compare_take(run("shallow"), wav, "0.2", dir, "default", with);
  }
  {
    SCOPED_TRACE("pose guarantee off");
    compare_take(run("shallow"), wav, "-1", dir, "off", without);
  }
  for (const TakeComparison* c : {&with, &without}) {
    EXPECT_EQ(c->frames, 825);
    EXPECT_LT(c->rotation, 1e-4) << "largest joint rotation difference (radians) over the take";
    EXPECT_LT(c->position, 1e-3) << "largest root position difference over the take";
    EXPECT_LT(c->features, 1e-3) << "largest log-mel difference, host.js against the toolkit";
    EXPECT_GT(c->moved, 1e-3) << "the take should move";
    EXPECT_GT(c->still_frames, 20) << "the rest gate should hold the pose in the silence";
    EXPECT_GE(c->still_tail, 40) << "the steady rule should hold the pose in the last second of noise";
  }
  EXPECT_GT(with.guarded, 0) << "the pose guarantee should act on this take";
  EXPECT_EQ(without.guarded, 0);
  // The guarantee changed the take (else the comparison at the default would not test it).
  ASSERT_EQ(with.predicted.size(), without.predicted.size());
  double changed = 0;
  for (std::size_t i = 0; i < with.predicted.size(); ++i) {
    changed = std::max(changed, static_cast<double>(std::abs(with.predicted[i] - without.predicted[i])));
  }
  EXPECT_GT(changed, 1e-2);
}

// The step clamps on a take where they act: the shallow model with its step range narrowed to a
// tenth (its weights unchanged; the clamp then changes every pose of this take, where at the
// model's own range it changes none), 6 s of the speech of ChainedTakeMatchesPredictInOnnxRuntime.
// host.js with the sidecar's step_clamp matches predict; the same host on the sidecar without it
// departs (so the comparison sees a step clamp the host gets wrong).
TEST_F(OnnxExport, NarrowedStepClampsMatchPredictInOnnxRuntime) {
  REQUIRE_ONNXRUNTIME();
  testing::TempDir dir;
  const std::string wav = dir.file("talk.wav");
  audio::write_wav(wav, audio::make_test_signal(6, testing::kTinyCorpusRate, 3), testing::kTinyCorpusRate);
  const std::string narrow = dir.file("narrow.ckpt");
  write_edited_checkpoint(run("shallow"), narrow, [](json& motion) {
    ASSERT_TRUE(motion.contains("step_min") && motion.contains("step_max"));
    for (const char* key : {"step_min", "step_max"}) {
      for (json& v : motion[key]) v = v.get<double>() / 10;
    }
  });
  TakeComparison c;
  compare_take(narrow, wav, "0.2", dir, "narrow", c, true);
  EXPECT_EQ(c.frames, 300);
  EXPECT_GT(c.stepped, 0) << "the step clamp should act on this take";
  EXPECT_LT(c.rotation, 1e-4) << "largest joint rotation difference (radians) over the take";
  EXPECT_LT(c.position, 1e-3) << "largest root position difference over the take";
  EXPECT_GT(c.moved, 1e-3) << "the take should move";
  EXPECT_GT(c.unstepped, 1e-2) << "the host without the step clamp should depart from predict";
}

// Files the toolkit did not write: a 48 kHz 16-bit recording (W = 1200, a 2048-point FFT), whole
// take compared; and real conversational speech in a 32-bit float WAV (64 s, 535 windows), whose
// log-mel is compared. Its chained take is not held to 1e-4: over 535 windows this tiny model
// amplifies float rounding (predict with another thread layout departs from itself by 2e-2 rad),
// docs/export.md, "Chained takes amplify rounding".
TEST_F(OnnxExport, RecordedSpeechMatchesPredictInOnnxRuntime) {
  REQUIRE_ONNXRUNTIME();
  testing::TempDir dir;
  const std::string alsa = "/usr/share/sounds/alsa/Front_Center.wav";  // alsa-utils (tools/setup.sh)
  if (!fs::exists(alsa)) GTEST_SKIP() << alsa << " missing (alsa-utils, tools/setup.sh): skipping";
  TakeComparison recorded;
  compare_take(run("shallow"), alsa, "0.2", dir, "alsa", recorded);
  EXPECT_GT(recorded.frames, 50);
  EXPECT_LT(recorded.rotation, 1e-4);
  EXPECT_LT(recorded.position, 1e-3);
  EXPECT_LT(recorded.features, 1e-3);
  GESTUREGRU_REALDATA_FILE(speech, "speech/2_scott_0_1_1.wav");
  TakeComparison real;
  compare_take(run("shallow"), speech, "0.2", dir, "real", real);
  EXPECT_EQ(real.frames, 3205);
  EXPECT_LT(real.features, 1e-3) << "largest log-mel difference, host.js against the toolkit";
  EXPECT_GT(real.moved, 1e-3);
}

void compare_take(const std::string& run_dir, const std::string& wav, const std::string& margin,
                  const testing::TempDir& dir, const std::string& name, TakeComparison& c,
                  bool without_step_clamp) {
  const std::string set = "predict.pose_margin=" + margin;
  const std::string out = dir.file(name + ".onnx");
  const testing::ProcessResult e = export_model_process({run_dir, out, "--set", set}, dir.file(name + ".log"));
  ASSERT_EQ(e.exit_code, 0) << e.output;
  const json sidecar = json::parse(testing::slurp(dir.file(name + ".json")));
  ASSERT_FALSE(sidecar["safeguards"]["step_clamp"].is_null());
  ASSERT_FALSE(sidecar["safeguards"]["motion_clamp"].is_null());
  ASSERT_FALSE(sidecar["safeguards"]["rest_gate"].is_null());
  ASSERT_FALSE(sidecar["input"]["clamp"].is_null());
  EXPECT_EQ(sidecar["safeguards"]["pose_guarantee"]["in_force"], margin != "-1");

  const std::string pred = dir.file("pred-" + name);
  const testing::ProcessResult p = testing::run_process(
      {testing::executable("predict"), "--model", run_dir, "--out-dir", pred, "--format", "npy", "--set", set, "--quiet", wav},
      dir.file("predict.log"));
  ASSERT_EQ(p.exit_code, 0) << p.output;
  const NpyArray expected = read_npy(pred + "/" + fs::path(wav).stem().string() + ".npy");
  const auto [frames, cols] = npy_matrix_shape(expected, "predicted npy");
  c.frames = frames;
  c.predicted = expected.data;

  const std::string features_file = dir.file("features-" + name + ".f32"), host_file = dir.file("host-" + name + ".f32");
  const testing::ProcessResult r =
      run_host("take --model " + quoted(out) + " --sidecar " + quoted(dir.file(name + ".json")) + " --wav " +
                   quoted(wav) + " --out " + quoted(host_file) + " --features " + quoted(features_file),
               dir);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const json summary = json::parse(r.output.substr(0, r.output.find('\n')));
  c.guarded = summary.value("pose_guarded", -1);
  c.stepped = summary.value("step_clamped", -1);
  const std::vector<float> got = read_floats(host_file);
  ASSERT_EQ(got.size(), static_cast<std::size_t>(frames * cols));
  std::vector<float> unstepped;
  if (without_step_clamp) {
    json stripped = sidecar;
    stripped["safeguards"]["step_clamp"] = nullptr;
    const std::string stripped_file = dir.file(name + "-no-step-clamp.json");
    std::ofstream(stripped_file) << stripped.dump();
    const std::string unstepped_file = dir.file("host-" + name + "-no-step-clamp.f32");
    const testing::ProcessResult u = run_host("take --model " + quoted(out) + " --sidecar " + quoted(stripped_file) +
                                                  " --wav " + quoted(wav) + " --out " + quoted(unstepped_file),
                                              dir);
    ASSERT_EQ(u.exit_code, 0) << u.output;
    EXPECT_EQ(json::parse(u.output.substr(0, u.output.find('\n'))).value("step_clamped", -1), 0);
    unstepped = read_floats(unstepped_file);
    ASSERT_EQ(unstepped.size(), got.size());
    c.unstepped = 0;
  }

  predict::Predictor predictor(model::load_trained_model(run_dir), {});
  const audio::FeatureMatrix features = predictor.features(audio::read_audio(wav));
  const std::vector<float> host_features = read_floats(features_file);
  ASSERT_EQ(host_features.size(), static_cast<std::size_t>(features.size()));
  for (Eigen::Index i = 0; i < features.size(); ++i) {
    c.features = std::max(c.features, std::abs(static_cast<double>(host_features[static_cast<std::size_t>(i)]) - features.data()[i]));
  }

  const std::vector<std::string> columns = sidecar["output"]["columns"];
  ASSERT_EQ(columns.size(), static_cast<std::size_t>(cols));
  int rotations = 0;
  auto at = [&](std::int64_t f, std::int64_t col) { return static_cast<double>(expected.data[static_cast<std::size_t>(f * cols + col)]); };
  for (std::int64_t col = 0; col < cols; ++col) {
    const bool rotation = columns[static_cast<std::size_t>(col)].find("expmap") != std::string::npos;
    rotations += rotation;
    for (std::int64_t f = 0; f < frames; ++f) {
      double& largest = rotation ? c.rotation : c.position;
      largest = std::max(largest, std::abs(at(f, col) - got[static_cast<std::size_t>(f * cols + col)]));
      if (rotation && !unstepped.empty()) {
        c.unstepped = std::max(c.unstepped, std::abs(at(f, col) - unstepped[static_cast<std::size_t>(f * cols + col)]));
      }
      if (rotation && f > 0) c.moved = std::max(c.moved, std::abs(at(f, col) - at(f - 1, col)));
    }
  }
  EXPECT_GT(rotations, 0);
  for (std::int64_t f = 1; f < frames; ++f) {
    bool same = true;
    for (std::int64_t col = 0; col < cols && same; ++col) same = at(f, col) == at(f - 1, col);
    c.still_frames += same;
    c.still_tail += same && f >= frames - 50;
  }
  std::cout << "[ measure  ] " << fs::path(wav).filename().string() << ", pose_margin " << margin << ": " << frames
            << " frames, rotations within " << c.rotation << " rad, positions within " << c.position
            << ", log-mel within " << c.features << ", " << c.still_frames << " resting frames, " << c.stepped
            << " poses step-clamped and " << c.guarded << " pulled into range by the host";
  if (without_step_clamp) std::cout << "; without the step clamp the host departs by " << c.unstepped << " rad";
  std::cout << "\n";
}

TEST_F(OnnxExport, SidecarDescribesTheModel) {
  testing::TempDir dir;
  exported(run("shallow"), dir, "shallow");
  const json s = json::parse(testing::slurp(dir.file("shallow.json")));
  const model::TrainedModel m = model::load_trained_model(run("shallow"));
  EXPECT_EQ(s["format"], kSidecarFormat);
  EXPECT_EQ(s["version"], kSidecarVersion);
  EXPECT_EQ(s["window"]["encoder_steps"], m.model_config.encoder_steps);
  EXPECT_EQ(s["window"]["hop"], m.model_config.decoder_steps);
  EXPECT_EQ(s["input"]["logmel"]["num_bands"], m.config.audio.num_bands);
  EXPECT_EQ(s["input"]["normalisation"]["kept"].size(), static_cast<std::size_t>(m.model_config.input_dim));
  EXPECT_EQ(s["output"]["model_columns"].size(), static_cast<std::size_t>(m.model_config.motion_dim));
  EXPECT_EQ(s["seed_pose"].size(), static_cast<std::size_t>(m.model_config.motion_dim));
  EXPECT_EQ(s["output"]["representation"]["kind"], "expmap");
  const std::string header = s["output"]["bvh_header"];
  EXPECT_EQ(header.rfind("HIERARCHY", 0), 0u);
  EXPECT_NE(header.find("Frames: FRAMES"), std::string::npos);
  // The header with one frame of the reference pose is a BVH file of the model's skeleton.
  std::string bvh = header;
  bvh.replace(bvh.find("FRAMES"), 6, "1");
  for (const double v : s["output"]["representation"]["reference_pose"]) bvh += std::to_string(v) + " ";
  const motion::BvhMotion parsed = motion::parse_bvh(bvh + "\n", "sidecar bvh_header");
  EXPECT_EQ(parsed.num_frames(), 1);
  EXPECT_EQ(parsed.skeleton.joints.size(), s["output"]["representation"]["skeleton"].size());
  EXPECT_NEAR(parsed.fps(), m.config.corpus.fps, 1e-6);
  EXPECT_TRUE(s["safeguards"]["pose_guarantee"].contains("in_force"));
  // The step clamp: the predictor's bounds (the training step range widened by predict.step_margin,
  // in normalised units); null with predict.step_margin = -1 or a checkpoint without a step range.
  ASSERT_TRUE(m.motion_normalizer.has_step_range());
  Eigen::VectorXf step_low, step_high;
  m.motion_normalizer.model_step_range(config::PredictOptions{}.step_margin, &step_low, &step_high);
  const json& step = s["safeguards"]["step_clamp"];
  ASSERT_EQ(step["low"].size(), static_cast<std::size_t>(m.model_config.motion_dim));
  ASSERT_EQ(step["high"].size(), static_cast<std::size_t>(m.model_config.motion_dim));
  for (int i = 0; i < m.model_config.motion_dim; ++i) {
    EXPECT_EQ(step["low"][static_cast<std::size_t>(i)].get<float>(), step_low(i)) << i;
    EXPECT_EQ(step["high"][static_cast<std::size_t>(i)].get<float>(), step_high(i)) << i;
    EXPECT_LT(step_low(i), step_high(i)) << i;
  }
  EXPECT_NE(s["window"]["rule"].dump().find("step_clamp, motion_clamp, pose_guarantee, rest_gate"), std::string::npos);
  exported(run("shallow"), dir, "unstepped", {"predict.step_margin=-1"});
  EXPECT_TRUE(json::parse(testing::slurp(dir.file("unstepped.json")))["safeguards"]["step_clamp"].is_null());
  write_edited_checkpoint(run("shallow"), dir.file("no-steps.ckpt"), [](json& motion) {
    motion.erase("step_min");
    motion.erase("step_max");
  });
  exported(dir.file("no-steps.ckpt"), dir, "no-steps");
  const json no_steps = json::parse(testing::slurp(dir.file("no-steps.json")));
  EXPECT_TRUE(no_steps["safeguards"]["step_clamp"].is_null());
  EXPECT_FALSE(no_steps["safeguards"]["motion_clamp"].is_null());
  exported(run("motion"), dir, "motion");
  const json p = json::parse(testing::slurp(dir.file("motion.json")));
  EXPECT_EQ(p["input"]["kind"], "motion");
  EXPECT_TRUE(p["safeguards"].is_null());
}

// Truncated and foreign checkpoints: exit 2, the file named, nothing written (no temporary left).
TEST_F(OnnxExport, HostileCheckpointsExitTwoAndWriteNothing) {
  testing::TempDir dir;
  const std::string good = testing::slurp(run("shallow") + "/checkpoint-best.ckpt");
  std::ofstream(dir.file("truncated.ckpt"), std::ios::binary).write(good.data(), static_cast<std::streamsize>(good.size() / 2));
  std::ofstream(dir.file("foreign.ckpt"), std::ios::binary) << testing::slurp(*root_ + "/corpus/take_000.bvh");
  std::ofstream(dir.file("empty.ckpt"), std::ios::binary);
  for (const std::string name : {"truncated.ckpt", "foreign.ckpt", "empty.ckpt"}) {
    fs::create_directories(dir.file("out"));
    const testing::ProcessResult r = export_model_process({dir.file(name), dir.file("out/m.onnx")}, dir.file("log"));
    EXPECT_EQ(r.exit_code, 2) << name << ": " << r.output;
    EXPECT_NE(r.output.find(name), std::string::npos) << r.output;
    EXPECT_TRUE(fs::is_empty(dir.file("out"))) << name << ": something was written";
  }
  // A hop the sidecar cannot describe is a config error (exit 1), also before anything is written.
  const testing::ProcessResult r =
      export_model_process({run("shallow"), dir.file("out/m.onnx"), "--set", "predict.hop=2"}, dir.file("log"));
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("predict.hop"), std::string::npos) << r.output;
  EXPECT_TRUE(fs::is_empty(dir.file("out")));
  // A missing run folder: exit 2 naming it.
  const testing::ProcessResult missing = export_model_process({dir.file("no-run"), dir.file("out/m.onnx")}, dir.file("log"));
  EXPECT_EQ(missing.exit_code, 2) << missing.output;
  EXPECT_NE(missing.output.find("no-run"), std::string::npos) << missing.output;
}

TEST_F(OnnxExport, CommandLineHasDumpConfigAndVersion) {
  testing::TempDir dir;
  const testing::ProcessResult dump = export_model_process({"--dump-config", "--set", "predict.clamp_margin=0.3"}, dir.file("d"));
  EXPECT_EQ(dump.exit_code, 0) << dump.output;
  EXPECT_NE(dump.output.find("\"clamp_margin\": 0.3"), std::string::npos) << dump.output;
  const testing::ProcessResult version = export_model_process({"--version"}, dir.file("v"));
  EXPECT_EQ(version.exit_code, 0);
  EXPECT_NE(version.output.find("export-model (gesturegru"), std::string::npos) << version.output;
}

// The wire format of one small model, byte for byte where protobuf fixes it.
TEST(OnnxWireFormat, EncodesFieldsAsOnnxProtoNumbersThem) {
  Model m;
  m.graph.name = "g";
  Tensor t;
  t.name = "w";
  t.dims = {2};
  t.floats = {1.0f, -2.0f};
  m.graph.initializers.push_back(t);
  const std::string bytes = encode_model(m);
  // ModelProto.ir_version (field 1, varint) = 7 first.
  ASSERT_GE(bytes.size(), 2u);
  EXPECT_EQ(static_cast<unsigned char>(bytes[0]), 0x08);
  EXPECT_EQ(static_cast<unsigned char>(bytes[1]), 7);
  // The tensor's packed float_data (field 4, wire type 2, 8 bytes): 1.0f = 00 00 80 3f.
  const std::string floats = std::string("\x22\x08\x00\x00\x80\x3f\x00\x00\x00\xc0", 10);
  EXPECT_NE(bytes.find(floats), std::string::npos);
  // The default-domain opset import (field 8) with version 13: domain "" (0a 00), version (10 0d).
  EXPECT_NE(bytes.find(std::string("\x42\x04\x0a\x00\x10\x0d", 6)), std::string::npos);
  t.floats.pop_back();
  m.graph.initializers = {t};
  EXPECT_THROW(encode_model(m), ConfigError);
}

}  // namespace
}  // namespace gesturegru::onnx
