#include "gesturegru/predict/predictor.h"

#include <gtest/gtest.h>
#include <sys/wait.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <iostream>
#include <sstream>

#include "common/process.h"
#include "common/test_util.h"
#include "common/tiny_model.h"
#include "gesturegru/audio/audio_file.h"
#include "gesturegru/corpus/synthetic.h"
#include "gesturegru/motion/bvh.h"
#include "gesturegru/metrics/realism.h"
#include "gesturegru/motion/expmap_representation.h"
#include "gesturegru/train/trainer.h"
#include "gesturegru/util/atomic_file.h"
#include "gesturegru/util/error.h"
#include "gesturegru/util/npy.h"

namespace gesturegru::predict {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using Mat = nn::Matrix<float>;

constexpr int kRate = testing::kTinyCorpusRate;

// One synthetic corpus and two tiny trained models (speech, motion) shared by the suite.
class PredictTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = new std::string(
        (fs::temp_directory_path() / ("gesturegru-predict-suite-" + std::to_string(::getpid()))).string());
    testing::write_tiny_corpus(*root_ + "/corpus");
    testing::train_tiny_model(train::Task::kSpeech, *root_ + "/corpus", speech_run(), 120);
    testing::train_tiny_model(train::Task::kMotion, *root_ + "/corpus", motion_run(), 10);
  }
  static void TearDownTestSuite() {
    std::error_code ec;
    fs::remove_all(*root_, ec);
    delete root_;
  }

  static std::string speech_run() { return *root_ + "/speech"; }
  static std::string motion_run() { return *root_ + "/motion"; }

  static Predictor predictor(config::PredictOptions options = {}) { return Predictor(model::load_trained_model(speech_run()), options); }
  // Options without the training-range clamps and the rest gate, for tests that replay the
  // chaining with forward().
  static config::PredictOptions unclamped(config::PredictOptions options = {}) {
    options.clamp_features = false;
    options.clamp_margin = -1;
    options.rest_seconds = 0;
    options.pose_margin = -1;
    return options;
  }

  // A speech-like mono WAV of `seconds` (the audio module's test signal).
  static std::string wav(const testing::TempDir& dir, const std::string& name, double seconds, unsigned seed = 1) {
    const std::string path = dir.file(name);
    audio::write_wav(path, audio::make_test_signal(seconds, kRate, seed), kRate);
    return path;
  }
  static int log_mel_frames(double seconds) {
    const auto samples = static_cast<long long>(audio::make_test_signal(seconds, kRate).size());
    return static_cast<int>((samples * 50 + kRate - 1) / kRate);
  }

  // Runs the built executable; returns its exit status, stderr in `err`.
  static int run_binary(const std::string& name, const std::string& args, std::string* err = nullptr) {
    const std::string err_file = *root_ + "/stderr-" + std::to_string(counter_++);
    const int code = testing::run_shell(testing::bin_dir() + "/" + name + " " + args, "/dev/null", err_file).exit_code;
    if (err) *err = testing::slurp(err_file);
    return code;
  }

  static std::string* root_;
  static int counter_;
};
std::string* PredictTest::root_ = nullptr;
int PredictTest::counter_ = 0;

// The largest change of any column from a frame to the one before, over frames [from, to): 0 where
// the take stands still.
double largest_frame_change(const motion::FrameMatrix& m, Eigen::Index from, Eigen::Index to) {
  const Eigen::Index n = to - from;
  return (m.middleRows(from, n) - m.middleRows(from - 1, n)).cwiseAbs().maxCoeff();
}

bool same_skeleton(const motion::Skeleton& a, const motion::Skeleton& b) {
  if (a.joints.size() != b.joints.size()) return false;
  for (std::size_t j = 0; j < a.joints.size(); ++j) {
    if (a.joints[j].name != b.joints[j].name || a.joints[j].parent != b.joints[j].parent ||
        a.joints[j].channels != b.joints[j].channels || !a.joints[j].offset.isApprox(b.joints[j].offset, 1e-9)) {
      return false;
    }
  }
  return true;
}

TEST_F(PredictTest, WritesOneBvhPerInputAsLongAsTheAudioOnTheTrainingSkeleton) {
  testing::TempDir dir;
  const std::vector<double> lengths = {3.0, 7.37, 0.05};  // 0.05 s: shorter than one window
  std::vector<std::string> inputs;
  for (std::size_t i = 0; i < lengths.size(); ++i) inputs.push_back(wav(dir, "clip" + std::to_string(i) + ".wav", lengths[i]));
  Predictor p = predictor();
  std::ostringstream log;
  const PredictReport report = p.run(inputs, dir.file("out"), log);
  ASSERT_EQ(report.succeeded(), 3) << log.str();
  const motion::BvhMotion corpus_take = motion::read_bvh(*root_ + "/corpus/take_000.bvh");
  for (std::size_t i = 0; i < lengths.size(); ++i) {
    const PredictedFile& f = report.files[i];
    EXPECT_EQ(f.input, inputs[i]);
    EXPECT_EQ(f.output, dir.file("out/clip" + std::to_string(i) + ".bvh"));
    const motion::BvhMotion out = motion::read_bvh(f.output);
    EXPECT_EQ(out.num_frames(), log_mel_frames(lengths[i])) << f.output;
    EXPECT_EQ(f.model_frames, out.num_frames());
    EXPECT_NEAR(out.frame_time, 0.02, 1e-9);
    EXPECT_TRUE(same_skeleton(out.skeleton, corpus_take.skeleton)) << f.output;
    EXPECT_TRUE(out.frames.allFinite());
    // The motion moves (a trained model, not a constant pose).
    EXPECT_GT((out.frames.colwise().maxCoeff() - out.frames.colwise().minCoeff()).maxCoeff(), 1e-3) << f.output;
  }
  EXPECT_EQ(report.files[1].windows, p.window_count(log_mel_frames(7.37)));
  EXPECT_EQ(report.files[2].windows, 1);
  // 7.37 s = 369 frames, windows of 6: ceil((369 - 6) / 6) + 1 = 62.
  EXPECT_EQ(log_mel_frames(7.37), 369);
  EXPECT_EQ(p.window_count(369), 62);
  // The output folder holds the three files and nothing else (no temporaries).
  int entries = 0;
  for (const auto& e : fs::directory_iterator(dir.file("out"))) {
    ++entries;
    EXPECT_EQ(e.path().extension(), ".bvh") << e.path();
  }
  EXPECT_EQ(entries, 3);
}

TEST_F(PredictTest, FolderInputsAndResamplingTo60Fps) {
  testing::TempDir dir;
  fs::create_directories(dir.file("in"));
  wav(dir, "in/b.wav", 2.5, 2);
  wav(dir, "in/a.wav", 4.02, 3);
  std::ofstream(dir.file("in/notes.txt")) << "not audio";
  config::PredictOptions options;
  options.fps = 60;
  Predictor p = predictor(options);
  std::ostringstream log;
  const PredictReport report = p.run({dir.file("in")}, dir.file("out"), log);
  ASSERT_EQ(report.files.size(), 2u) << log.str();  // the .txt file is not a sound file
  EXPECT_EQ(report.succeeded(), 2);
  EXPECT_EQ(report.files[0].input, dir.file("in/a.wav"));  // sorted
  for (const auto& [name, seconds] : std::vector<std::pair<std::string, double>>{{"a", 4.02}, {"b", 2.5}}) {
    const motion::BvhMotion out = motion::read_bvh(dir.file("out/" + name + ".bvh"));
    const int T = log_mel_frames(seconds);
    // floor((T - 1) * 60 / 50) + 1 frames at 1/60 s (motion/resample.h).
    EXPECT_EQ(out.num_frames(), (T - 1) * 6 / 5 + 1) << name;
    EXPECT_EQ(out.num_frames(), p.output_frame_count(T));
    EXPECT_NEAR(out.frame_time, 1.0 / 60, 1e-9);
  }
  // 59.94 fps (the Trinity capture rate) too.
  options.fps = 59.94;
  Predictor q = predictor(options);
  const PredictReport r2 = q.run({dir.file("in/b.wav")}, dir.file("out2"), log);
  ASSERT_EQ(r2.succeeded(), 1);
  const int T = log_mel_frames(2.5);
  EXPECT_EQ(motion::read_bvh(dir.file("out2/b.bvh")).num_frames(),
            static_cast<int>(std::floor((T - 1) * 59.94 / 50 + 1e-9)) + 1);
}

TEST_F(PredictTest, NpyFormatHoldsTheRepresentationColumnsWithASidecar) {
  testing::TempDir dir;
  const std::string input = wav(dir, "speech.wav", 3.3);
  config::PredictOptions options;
  options.format = "npy";
  Predictor p = predictor(options);
  std::ostringstream log;
  ASSERT_EQ(p.run({input}, dir.file("out"), log).succeeded(), 1) << log.str();
  const NpyArray a = read_npy(dir.file("out/speech.npy"));
  const json meta = read_npy_sidecar(dir.file("out/speech.npy"));
  const auto& rep = *p.model().representation;
  ASSERT_EQ(a.shape.size(), 2u);
  EXPECT_EQ(a.shape[0], log_mel_frames(3.3));
  EXPECT_EQ(a.shape[1], rep.dim());
  EXPECT_EQ(meta["columns"].get<std::vector<std::string>>(), rep.column_names());
  EXPECT_DOUBLE_EQ(meta["fps"].get<double>(), 50.0);
  EXPECT_EQ(meta["frames"].get<long long>(), a.shape[0]);
  EXPECT_EQ(meta["source"].get<std::string>(), input);
  // The same numbers as the in-memory prediction.
  const motion::FrameMatrix expected = p.predict(p.features(audio::read_audio(input)));
  const Eigen::Map<const motion::FrameMatrix> got(a.data.data(), a.shape[0], a.shape[1]);
  EXPECT_EQ((got - expected).cwiseAbs().maxCoeff(), 0.0f);
  // And the same motion as the BVH output (decoded from the same frames).
  EXPECT_THROW(
      {
        config::PredictOptions c3d;
        c3d.format = "c3d";
        predictor(c3d);
      },
      ConfigError);
}

// The documented window semantics, rebuilt by hand with the model: window 0 reads silence then the
// first To audio frames, starting from the mean pose; window 1 starts from window 0's last pose.
TEST_F(PredictTest, WindowsArePaddedWithSilenceAndChainedThroughTheLastPose) {
  Predictor p = predictor(unclamped());
  model::TrainedModel m = model::load_trained_model(speech_run());
  const int Te = m.model_config.encoder_steps, To = m.model_config.decoder_steps;
  const audio::FeatureMatrix f = p.features(audio::AudioClip{"x", kRate, 1, audio::make_test_signal(1.0, kRate, 7)});
  ASSERT_EQ(f.rows(), 50);
  const motion::FrameMatrix predicted = p.predict(f);
  ASSERT_EQ(predicted.rows(), 50);

  corpus::Normalizer::Matrix padded(Te + To, f.cols());
  padded.setConstant(static_cast<float>(std::log(m.config.audio.log_floor)));
  padded.bottomRows(2 * To) = f.topRows(2 * To);  // rows [Te - To, Te + To) are audio frames [0, 2 To)
  const Mat audio = m.audio_normalizer.normalize(padded);
  Mat known = Mat::Zero(1, m.model_config.motion_dim);
  Mat window0 = m.model->forward(audio.topRows(Te), known);
  known = window0.bottomRows(1);
  const Mat window1 = m.model->forward(audio.middleRows(To, Te), known);
  const motion::FrameMatrix expected0 = m.motion_normalizer.denormalize(window0);
  const motion::FrameMatrix expected1 = m.motion_normalizer.denormalize(window1);
  EXPECT_LT((predicted.topRows(To) - expected0).cwiseAbs().maxCoeff(), 1e-5);
  EXPECT_LT((predicted.middleRows(To, To) - expected1).cwiseAbs().maxCoeff(), 1e-5);
}

// predict.clamp_features / predict.clamp_margin: inputs far outside the corpus (full-scale noise,
// a DC offset, digital silence) give features inside the training range, and every predicted
// column stays inside the training takes' range (margin 0 here) over a whole chained take.
TEST_F(PredictTest, ClampsKeepFeaturesAndMotionInsideTheTrainingRange) {
  config::PredictOptions options;
  options.clamp_margin = 0.0;
  Predictor p = predictor(options);
  const model::TrainedModel m = model::load_trained_model(speech_run());
  ASSERT_TRUE(m.motion_normalizer.has_range());
  ASSERT_TRUE(m.audio_normalizer.has_range());
  // The bounds themselves: a row far outside comes back exactly on them.
  Eigen::VectorXf low, high;
  m.motion_normalizer.model_range(0.0, &low, &high);
  Mat far = Mat::Constant(2, m.model_config.motion_dim, 1e6f);
  far.row(1).setConstant(-1e6f);
  p.bound_motion(far);
  EXPECT_EQ(Eigen::VectorXf(far.row(0).transpose()), high);
  EXPECT_EQ(Eigen::VectorXf(far.row(1).transpose()), low);
  m.audio_normalizer.model_range(0.0, &low, &high);
  Mat loud = Mat::Constant(1, m.model_config.input_dim, 1e6f);
  p.bound_features(loud);
  EXPECT_EQ(Eigen::VectorXf(loud.row(0).transpose()), high);
  // Whole takes from audio unlike the corpus.
  const int samples = 4 * kRate;
  std::vector<float> noise(samples), dc(samples, 0.5f), zeros(samples, 0.0f);
  Rng rng(3);
  for (auto& x : noise) x = static_cast<float>(rng.uniform(-0.9, 0.9));
  const Eigen::VectorXd& lo = m.motion_normalizer.minimum();
  const Eigen::VectorXd& hi = m.motion_normalizer.maximum();
  for (const auto& [name, signal] : {std::pair{"noise", &noise}, std::pair{"dc", &dc}, std::pair{"zeros", &zeros}}) {
    const audio::FeatureMatrix f = p.features(audio::AudioClip{name, kRate, 1, *signal});
    const motion::FrameMatrix out = p.predict(f, name);
    ASSERT_GT(out.rows(), 100);
    for (Eigen::Index c = 0; c < out.cols(); ++c) {
      const double slack = 1e-4 * (hi(c) - lo(c)) + 1e-5;
      EXPECT_GE(out.col(c).minCoeff(), lo(c) - slack) << name << " column " << c;
      EXPECT_LE(out.col(c).maxCoeff(), hi(c) + slack) << name << " column " << c;
    }
  }
  // Off: the options that switch the clamps off leave rows as they are.
  Predictor free = predictor(unclamped());
  Mat untouched = Mat::Constant(1, m.model_config.motion_dim, 1e6f);
  free.bound_motion(untouched);
  EXPECT_EQ(untouched.maxCoeff(), 1e6f);
}

// predict.step_margin: each decoded frame's change from the one before (the seed pose for the
// first) stays within the training takes' range of changes, frames chaining as clamped; with a
// step range a hundred times narrower than the model's own steps the prediction is held to it,
// and without the clamp the same model exceeds it (so the check can fail).
TEST_F(PredictTest, StepClampsBoundEveryFramesChangeFromTheOneBefore) {
  model::TrainedModel narrow = model::load_trained_model(speech_run());
  ASSERT_TRUE(narrow.motion_normalizer.has_step_range());
  nlohmann::json stats = narrow.motion_normalizer.to_json();
  for (auto& v : stats["step_min"]) v = v.get<double>() / 100;
  for (auto& v : stats["step_max"]) v = v.get<double>() / 100;
  narrow.motion_normalizer = corpus::Normalizer::from_json(stats, "narrow");
  config::PredictOptions options = unclamped();
  options.step_margin = 0.0;
  Predictor clamped(std::move(narrow), options);
  Eigen::VectorXf low, high;
  corpus::Normalizer::from_json(stats, "narrow").model_step_range(0.0, &low, &high);
  // The bound itself on a window of two frames after a seed: each change comes back on its edge.
  const int Dm = static_cast<int>(low.size());
  Mat known = Mat::Zero(1, Dm), window(2, Dm);
  window.row(0).setConstant(1e3f);
  window.row(1).setConstant(-1e3f);
  clamped.bound_steps(window, known);
  EXPECT_EQ(Eigen::VectorXf(window.row(0).transpose()), high);
  EXPECT_LT((Eigen::VectorXf((window.row(1) - window.row(0)).transpose()) - low).cwiseAbs().maxCoeff(), 1e-6f);
  // A whole take, in normalised units.
  const audio::FeatureMatrix f = clamped.features(audio::AudioClip{"x", kRate, 1, audio::make_test_signal(6.0, kRate, 9)});
  const model::TrainedModel m = model::load_trained_model(speech_run());
  auto worst_excess = [&](const motion::FrameMatrix& out) {
    const Mat steps = m.motion_normalizer.normalize(out).bottomRows(out.rows() - 1) -
                      m.motion_normalizer.normalize(out).topRows(out.rows() - 1);
    double excess = 0;
    for (Eigen::Index c = 0; c < steps.cols(); ++c) {
      excess = std::max({excess, double(steps.col(c).maxCoeff() - high(c)), double(low(c) - steps.col(c).minCoeff())});
    }
    return excess;
  };
  EXPECT_LT(worst_excess(clamped.predict(f)), 1e-4);
  EXPECT_GT(worst_excess(predictor(unclamped()).predict(f)), 1e-3) << "the model's own steps fit the narrow range";
}

// predict.pose_margin: a frame whose joints leave the training pose range is pulled back into it
// (towards the mean pose, as little as the bisection finds), a frame inside is left alone.
TEST_F(PredictTest, PoseGuaranteePullsFramesBackIntoThePoseRange) {
  Predictor p = predictor();
  const model::TrainedModel m = model::load_trained_model(speech_run());
  ASSERT_TRUE(m.pose_range.has_value());
  const config::PredictOptions defaults;
  auto inside = [&](const Mat& normalised) {
    return metrics::in_range_frames(metrics::root_relative_positions(m.motion_normalizer.denormalize(normalised),
                                                                     *m.representation, m.config.corpus.fps),
                                    *m.pose_range, defaults.pose_margin);
  };
  Rng rng(8);
  Mat frames(2, m.model_config.motion_dim);
  for (Eigen::Index i = 0; i < frames.size(); ++i) frames.data()[i] = static_cast<float>(rng.uniform(-1, 1));
  frames.row(0) *= 0.01f;  // next to the mean pose: inside
  frames.row(1) *= 40.0f;  // every angle far out: the body folds through itself
  ASSERT_EQ(inside(frames), (std::vector<unsigned char>{1, 0}));
  const Mat before = frames;
  p.keep_in_pose_range(frames);
  EXPECT_TRUE(frames.row(0) == before.row(0));
  EXPECT_EQ(inside(frames), (std::vector<unsigned char>{1, 1}));
  EXPECT_GT(frames.row(1).norm(), 0.0f) << "pulled all the way to the mean pose";
  Predictor off = predictor(unclamped());
  Mat untouched = before;
  off.keep_in_pose_range(untouched);
  EXPECT_TRUE(untouched == before);
}

// predict.rest_seconds: once a second of digital silence has passed, every window holds the pose
// it was seeded with (the frames stop changing); without the gate the same model keeps moving.
TEST_F(PredictTest, RestGateHoldsThePoseInSilence) {
  std::vector<float> signal = audio::make_test_signal(3.0, kRate, 4);
  signal.resize(signal.size() + 5 * kRate, 0.0f);  // 3 s of speech, then 5 s of digital silence
  Predictor gated = predictor();
  const audio::FeatureMatrix f = gated.features(audio::AudioClip{"x", kRate, 1, signal});
  config::PredictOptions off;
  off.rest_seconds = 0;
  const motion::FrameMatrix held = gated.predict(f), moving = predictor(off).predict(f);
  ASSERT_EQ(held.rows(), moving.rows());
  // From 3 s + 1 s (the gate's second) + one window (0.4 s) on, every frame equals the one before.
  const Eigen::Index still_from = static_cast<Eigen::Index>((3.0 + 1.0 + 0.4) * 50) + 1;
  ASSERT_LT(still_from + 20, held.rows());
  EXPECT_EQ(largest_frame_change(held, still_from, held.rows()), 0.0);
  EXPECT_GT(largest_frame_change(moving, still_from, moving.rows()), 1e-4) << "the model without the gate stands still too: the test shows nothing";
  // The speech before the silence is predicted alike.
  EXPECT_TRUE(held.topRows(100) == moving.topRows(100));
}

// predict.rest_steady_seconds / rest_steadiness: stationary noise is not speech, however loud.
// Once 3 s of white noise have passed, every window holds its seed pose; with the steady rest off
// the same model keeps moving; and speech is never steady, so on speech alone the gate changes
// nothing.
TEST_F(PredictTest, RestGateHoldsThePoseInSteadyNoiseButNotInSpeech) {
  std::vector<float> signal = audio::make_test_signal(2.0, kRate, 4);
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> uniform(-0.05f, 0.05f);  // white noise at -31 dBFS rms
  for (int i = 0; i < 8 * kRate; ++i) signal.push_back(uniform(rng));
  Predictor gated = predictor();
  const audio::FeatureMatrix f = gated.features(audio::AudioClip{"x", kRate, 1, signal});
  config::PredictOptions off;
  off.rest_steadiness = 0;
  const motion::FrameMatrix held = gated.predict(f), moving = predictor(off).predict(f);
  ASSERT_EQ(held.rows(), moving.rows());
  // From 2 s + 3 s (the steady seconds) + one window (0.4 s) on, every frame equals the one
  // before, up to the last window (its audio runs into the silence after the end: not steady).
  const Eigen::Index still_from = static_cast<Eigen::Index>((2.0 + 3.0 + 0.4) * 50) + 1;
  const Eigen::Index still_to = held.rows() - 2 * 20;
  ASSERT_LT(still_from + 100, still_to);
  EXPECT_EQ(largest_frame_change(held, still_from, still_to), 0.0);
  EXPECT_GT(largest_frame_change(moving, still_from, still_to), 1e-4) << "the model without the steady rest stands still too: the test shows nothing";
  EXPECT_TRUE(held.topRows(100) == moving.topRows(100));
  const audio::FeatureMatrix speech = gated.features(audio::AudioClip{"s", kRate, 1, audio::make_test_signal(10.0, kRate, 6)});
  EXPECT_TRUE(gated.predict(speech) == predictor(off).predict(speech)) << "a window of speech counted as steady";
}

// The batched path (encoders of many windows and files as batches, the last batch padded; then the
// chained decoders with files as rows) gives what forward() window after window gives, per file.
TEST_F(PredictTest, BatchedEncodersEqualWindowAfterWindowForward) {
  config::PredictOptions options;
  options.encode_batch = 5;  // 67 + 42 + 17 windows: batches cross files, the last one is padded
  options.batch = 3;
  Predictor p = predictor(unclamped(options));
  model::TrainedModel m = model::load_trained_model(speech_run());
  const int Te = m.model_config.encoder_steps, To = m.model_config.decoder_steps;
  std::vector<audio::FeatureMatrix> features;
  for (double seconds : {8.0, 5.0, 2.0}) {
    features.push_back(p.features(audio::AudioClip{"x", kRate, 1, audio::make_test_signal(seconds, kRate, 3)}));
  }
  std::vector<motion::FrameMatrix> predicted;
  {
    const nn::ScopedThreadCount two(2);  // the encoders' batches split by rows over two threads
    predicted = p.predict({&features[0], &features[1], &features[2]}, {"a", "b", "c"});
  }
  ASSERT_EQ(predicted.size(), 3u);
  int total_windows = 0;
  for (std::size_t i = 0; i < features.size(); ++i) {
    const audio::FeatureMatrix& f = features[i];
    const int frames = static_cast<int>(f.rows()), windows = p.window_count(frames);
    total_windows += windows;
    corpus::Normalizer::Matrix padded((windows - 1) * To + Te, f.cols());
    padded.setConstant(static_cast<float>(std::log(m.config.audio.log_floor)));
    padded.middleRows(Te - To, frames) = f;
    const Mat audio = m.audio_normalizer.normalize(padded);
    Mat known = Mat::Zero(1, m.model_config.motion_dim), chained((windows - 1) * To + To, known.cols());
    for (int k = 0; k < windows; ++k) {
      const Mat y = m.model->forward(audio.middleRows(k * To, Te), known);
      chained.middleRows(k * To, To) = y;
      known = y.bottomRows(1);
    }
    const motion::FrameMatrix expected = m.motion_normalizer.denormalize(chained.topRows(frames));
    ASSERT_EQ(predicted[i].rows(), frames);
    EXPECT_LT((predicted[i] - expected).cwiseAbs().maxCoeff(), 1e-4) << "file " << i << ", " << windows << " windows";
  }
  EXPECT_EQ(total_windows % options.encode_batch, 1);  // the last encoder batch is padded
  // One thread gives the same bytes.
  std::vector<motion::FrameMatrix> one_thread;
  {
    const nn::ScopedThreadCount one(1);
    one_thread = p.predict({&features[0], &features[1], &features[2]}, {"a", "b", "c"});
  }
  for (std::size_t i = 0; i < features.size(); ++i) EXPECT_TRUE(one_thread[i] == predicted[i]) << "file " << i;
}

// Chained windows continue each other: the step across a window boundary is no larger than the
// steps the decoder makes inside a window (a window restarting from another pose would jump).
TEST_F(PredictTest, ChainedWindowsHaveNoJumpsAtTheBoundaries) {
  for (int hop : {0, 4}) {
    config::PredictOptions options;
    options.hop = hop;
    Predictor p = predictor(options);
    model::TrainedModel m = model::load_trained_model(speech_run());
    const int To = m.model_config.decoder_steps;
    const audio::FeatureMatrix f = p.features(audio::AudioClip{"x", kRate, 1, audio::make_test_signal(6.0, kRate, 9)});
    const Mat y = m.motion_normalizer.normalize(p.predict(f));  // compare in normalised units
    double max_inside = 0, max_boundary = 0, sum_inside = 0, sum_boundary = 0;
    int n_inside = 0, n_boundary = 0;
    for (Eigen::Index t = 1; t < y.rows(); ++t) {
      const double step = (y.row(t) - y.row(t - 1)).norm();
      if (t % p.hop() == 0) {
        max_boundary = std::max(max_boundary, step);
        sum_boundary += step;
        ++n_boundary;
      } else {
        max_inside = std::max(max_inside, step);
        sum_inside += step;
        ++n_inside;
      }
    }
    SCOPED_TRACE("hop " + std::to_string(p.hop()) + " of " + std::to_string(To));
    ASSERT_GT(n_boundary, 10);
    EXPECT_GT(max_inside, 0);
    EXPECT_LE(max_boundary, 1.5 * max_inside) << "inside " << max_inside << ", boundary " << max_boundary;
    EXPECT_LE(sum_boundary / n_boundary, 1.5 * sum_inside / n_inside)
        << "mean step inside " << sum_inside / n_inside << ", across boundaries " << sum_boundary / n_boundary;
  }
}

TEST_F(PredictTest, OverlappingWindowsCrossFade) {
  config::PredictOptions chained, overlapped;
  overlapped.hop = 3;
  Predictor a = predictor(chained), b = predictor(overlapped);
  EXPECT_EQ(a.hop(), 6);
  EXPECT_EQ(b.hop(), 3);
  const audio::FeatureMatrix f = a.features(audio::AudioClip{"x", kRate, 1, audio::make_test_signal(2.0, kRate, 4)});
  const motion::FrameMatrix ya = a.predict(f), yb = b.predict(f);
  ASSERT_EQ(ya.rows(), yb.rows());
  EXPECT_EQ(b.window_count(100), 33);  // ceil((100 - 6) / 3) + 1
  // The first hop frames come from window 0 alone in both.
  EXPECT_LT((ya.topRows(3) - yb.topRows(3)).cwiseAbs().maxCoeff(), 1e-5);
  // Later frames blend two windows, so they differ.
  EXPECT_GT((ya.bottomRows(50) - yb.bottomRows(50)).cwiseAbs().maxCoeff(), 1e-6);
  config::PredictOptions too_far;
  too_far.hop = 7;
  EXPECT_THROW(predictor(too_far), ConfigError);
}

// predict.join "newest": each window contributes its newest h frames (window 0 all To); the
// windows themselves (and so their chaining) are those of the cross-fade.
TEST_F(PredictTest, NewestJoinTakesEachWindowsNewestFrames) {
  config::PredictOptions plain, newest, blended;
  newest.hop = blended.hop = 2;
  newest.join = blended.join = config::WindowJoin::kNewest;
  newest.join_blend = 0;
  blended.join_blend = -1;  // the hop
  Predictor a = predictor(plain), b = predictor(newest), c = predictor(blended);
  const int To = a.hop();
  ASSERT_EQ(To, 6);
  const audio::FeatureMatrix f = a.features(audio::AudioClip{"x", kRate, 1, audio::make_test_signal(3.0, kRate, 4)});
  const motion::FrameMatrix ya = a.predict(f), yb = b.predict(f), yc = c.predict(f);
  ASSERT_EQ(ya.rows(), yb.rows());
  ASSERT_EQ(ya.rows(), yc.rows());
  // Window 0 is the same whatever the hop: its To frames are the output's first To.
  EXPECT_TRUE(ya.topRows(To) == yb.topRows(To));
  EXPECT_TRUE(ya.topRows(To) == yc.topRows(To));
  // The blend changes only the first join_blend frames of each later window's h = 2 (here all of
  // them): frames [k h + To - h, k h + To) for k >= 1 differ, the unblended windows underneath are
  // the same, so with a blend over 1 of the 2 frames every second frame is unchanged.
  config::PredictOptions half = blended;
  half.join_blend = 1;
  Predictor d = predictor(half);
  const motion::FrameMatrix yd = d.predict(f);
  int changed = 0;
  for (Eigen::Index t = To; t < yb.rows(); ++t) {
    const bool first_of_window = (t - To) % 2 == 0;
    if (first_of_window) {
      changed += yd.row(t) != yb.row(t);
    } else {
      EXPECT_TRUE(yd.row(t) == yb.row(t)) << "frame " << t;
    }
  }
  EXPECT_GT(changed, 10);
  EXPECT_GT((yc.bottomRows(50) - yb.bottomRows(50)).cwiseAbs().maxCoeff(), 1e-6);
  // At h = To both joins are the same frames.
  config::PredictOptions newest_full;
  newest_full.join = config::WindowJoin::kNewest;
  newest_full.join_blend = 3;
  EXPECT_TRUE(predictor(newest_full).predict(f) == ya);
  EXPECT_THROW(config::parse_window_join("average"), ConfigError);
  EXPECT_THROW(config::ConfigLayers().add_assignment("predict.join=average"), ConfigError);
  config::PredictOptions bad_blend;
  bad_blend.join_blend = -2;
  EXPECT_THROW(predictor(bad_blend), ConfigError);
}

// The joins of the newest frames of successive windows: each window restarts from its own
// decoder's trajectory, which has drifted from the frames already written over the overlap; the
// blend spreads that jump over join_blend frames. Steps measured in normalised units.
TEST_F(PredictTest, NewestJoinBlendKeepsTheJoinsSmooth) {
  model::TrainedModel m = model::load_trained_model(speech_run());
  const int To = m.model_config.decoder_steps;
  const audio::FeatureMatrix f =
      predictor().features(audio::AudioClip{"x", kRate, 1, audio::make_test_signal(8.0, kRate, 9)});
  for (int hop : {3, 2}) {
    double join_mean[2] = {0, 0}, inside_mean[2] = {0, 0};
    for (int blended = 0; blended < 2; ++blended) {
      config::PredictOptions options;
      options.hop = hop;
      options.join = config::WindowJoin::kNewest;
      options.join_blend = blended ? hop : 0;
      const Mat y = m.motion_normalizer.normalize(predictor(options).predict(f));
      int n_join = 0, n_inside = 0;
      for (Eigen::Index t = To + 1; t < y.rows(); ++t) {
        const double step = (y.row(t) - y.row(t - 1)).norm();
        if ((t - To) % hop == 0) {
          join_mean[blended] += step;
          ++n_join;
        } else {
          inside_mean[blended] += step;
          ++n_inside;
        }
      }
      ASSERT_GT(n_join, 20);
      join_mean[blended] /= n_join;
      inside_mean[blended] /= n_inside;
    }
    SCOPED_TRACE("hop " + std::to_string(hop));
    EXPECT_GT(inside_mean[0], 0);
    // Without a blend the joins step further than the frames inside a window's newest ones.
    EXPECT_GT(join_mean[0], inside_mean[0]) << "join " << join_mean[0] << ", inside " << inside_mean[0];
    // The blend brings the joins within 1.5 times the steps inside (as the chained windows at h = To).
    EXPECT_LT(join_mean[1], join_mean[0]);
    EXPECT_LE(join_mean[1], 1.5 * inside_mean[1]) << "join " << join_mean[1] << ", inside " << inside_mean[1];
  }
}

TEST_F(PredictTest, DeterministicAndBatchRowsMatchSingleFiles) {
  testing::TempDir dir;
  std::vector<std::string> inputs;
  for (int i = 0; i < 5; ++i) inputs.push_back(wav(dir, "s" + std::to_string(i) + ".wav", 1.5 + 0.7 * i, 10 + i));
  config::PredictOptions batched, single;
  batched.batch = 5;
  single.batch = 1;
  std::ostringstream log;
  Predictor pb = predictor(batched);
  ASSERT_EQ(pb.run(inputs, dir.file("a"), log).succeeded(), 5);
  Predictor pb2 = predictor(batched);
  ASSERT_EQ(pb2.run(inputs, dir.file("b"), log).succeeded(), 5);
  Predictor ps = predictor(single);
  ASSERT_EQ(ps.run(inputs, dir.file("c"), log).succeeded(), 5);
  for (int i = 0; i < 5; ++i) {
    const std::string name = "/s" + std::to_string(i) + ".bvh";
    // Same inputs and options: the same bytes.
    EXPECT_EQ(read_file(dir.file("a") + name), read_file(dir.file("b") + name)) << name;
    // One file alone or as a row of a batch: the same motion up to float summation order.
    const motion::BvhMotion x = motion::read_bvh(dir.file("a") + name), y = motion::read_bvh(dir.file("c") + name);
    ASSERT_EQ(x.num_frames(), y.num_frames());
    EXPECT_LT((x.frames - y.frames).cwiseAbs().maxCoeff(), 1e-3) << name;  // degrees / file units
  }
}

TEST_F(PredictTest, BadFilesAreSkippedAndTheOthersWritten) {
  testing::TempDir dir;
  const std::string good1 = wav(dir, "good1.wav", 1.2), good2 = wav(dir, "good2.wav", 2.2, 4);
  std::ofstream(dir.file("corrupt.wav"), std::ios::binary) << "RIFF\x24\x00\x00\x00WAVEfmt garbage that is no header";
  std::ofstream(dir.file("empty.wav"), std::ios::binary);
  fs::create_directories(dir.file("sub"));
  wav(dir, "sub/good1.wav", 1.0);  // same stem as good1: refused instead of overwriting
  std::ostringstream log;
  Predictor p = predictor();
  const PredictReport report = p.run({good1, dir.file("corrupt.wav"), dir.file("missing.wav"), good2,
                                      dir.file("empty.wav"), dir.file("sub/good1.wav")},
                                     dir.file("out"), log);
  EXPECT_EQ(report.succeeded(), 2) << log.str();
  EXPECT_EQ(report.failed(), 4);
  for (const char* name : {"corrupt.wav", "missing.wav", "empty.wav", "sub/good1.wav"}) {
    EXPECT_NE(log.str().find("warning: skipping '" + dir.file(name) + "'"), std::string::npos) << name << "\n"
                                                                                              << log.str();
  }
  EXPECT_TRUE(fs::exists(dir.file("out/good1.bvh")));
  EXPECT_TRUE(fs::exists(dir.file("out/good2.bvh")));
  EXPECT_EQ(motion::read_bvh(dir.file("out/good1.bvh")).num_frames(), log_mel_frames(1.2));  // not the sub/ one
  int entries = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir.file("out"))) ++entries;
  EXPECT_EQ(entries, 2);  // nothing partial for the bad inputs
}

TEST_F(PredictTest, ModelMustBeSpeechToMotion) {
  try {
    Predictor p(model::load_trained_model(motion_run()), config::PredictOptions{});
    FAIL() << "a motion pretraining model was accepted";
  } catch (const DataError& e) {
    EXPECT_NE(std::string(e.what()).find("motion pretraining"), std::string::npos) << e.what();
  }
}

TEST_F(PredictTest, SeedPoseFromAMotionFile) {
  config::PredictOptions from_file;
  from_file.seed_pose = *root_ + "/corpus/take_001.bvh";
  Predictor mean = predictor(), seeded = predictor(from_file);
  const audio::FeatureMatrix f = mean.features(audio::AudioClip{"x", kRate, 1, audio::make_test_signal(1.0, kRate, 2)});
  const motion::FrameMatrix a = mean.predict(f), b = seeded.predict(f);
  EXPECT_GT((a.row(0) - b.row(0)).cwiseAbs().maxCoeff(), 1e-4);
  config::PredictOptions missing;
  missing.seed_pose = *root_ + "/no-such.bvh";
  EXPECT_THROW(predictor(missing), DataError);
}

// ---- the executable ------------------------------------------------------------------------------

TEST_F(PredictTest, ExecutableWritesFilesAndMapsFailuresToExitCodes) {
  testing::TempDir dir;
  const std::string good = wav(dir, "talk.wav", 2.0);
  std::ofstream(dir.file("bad.wav"), std::ios::binary) << "not a wav file at all";
  std::string err;
  // One good and one bad input: the good one is written, exit 0, the bad one named.
  EXPECT_EQ(run_binary("predict", "--model " + speech_run() + " --out-dir " + dir.file("out") + " --threads 1 " +
                                      good + " " + dir.file("bad.wav"),
                       &err),
            0)
      << err;
  EXPECT_NE(err.find("warning: skipping '" + dir.file("bad.wav") + "'"), std::string::npos) << err;
  EXPECT_EQ(motion::read_bvh(dir.file("out/talk.bvh")).num_frames(), log_mel_frames(2.0));
  // --fps and --format through the executable.
  EXPECT_EQ(run_binary("predict", "--model " + speech_run() + "/checkpoint-best.ckpt --out-dir " + dir.file("o60") +
                                      " --fps 60 --quiet " + good,
                       &err),
            0)
      << err;
  EXPECT_EQ(err, "");  // --quiet
  EXPECT_EQ(motion::read_bvh(dir.file("o60/talk.bvh")).num_frames(), (log_mel_frames(2.0) - 1) * 6 / 5 + 1);
  EXPECT_EQ(run_binary("predict", "--model " + speech_run() + " --out-dir " + dir.file("onpy") +
                                      " --set predict.format=npy " + good),
            0);
  EXPECT_TRUE(fs::exists(dir.file("onpy/talk.npy")));
  EXPECT_TRUE(fs::exists(dir.file("onpy/talk.json")));
  // No input succeeded: exit 2.
  EXPECT_EQ(run_binary("predict", "--model " + speech_run() + " --out-dir " + dir.file("none") + " " +
                                      dir.file("bad.wav") + " " + dir.file("missing.wav"),
                       &err),
            2)
      << err;
  EXPECT_NE(err.find("0 of 2"), std::string::npos) << err;
  // Usage and config problems: exit 1; a model that is not one: exit 2.
  EXPECT_EQ(run_binary("predict", "--out-dir " + dir.file("x") + " " + good, &err), 1) << err;
  EXPECT_NE(err.find("--model"), std::string::npos) << err;
  EXPECT_EQ(run_binary("predict", "--model " + speech_run() + " --out-dir " + dir.file("x") + " --format mp4 " + good), 1);
  EXPECT_EQ(run_binary("predict", "--model " + speech_run() + " --out-dir " + dir.file("x") + " --hop 9 " + good), 1);
  EXPECT_EQ(run_binary("predict", "--model " + motion_run() + " --out-dir " + dir.file("x") + " " + good), 2);
  EXPECT_EQ(run_binary("predict", "--model " + dir.file("nowhere") + " --out-dir " + dir.file("x") + " " + good), 2);
  EXPECT_EQ(run_binary("predict", "--dump-config"), 0);
  EXPECT_FALSE(fs::exists(dir.file("x")));
}

}  // namespace
}  // namespace gesturegru::predict

namespace gesturegru::predict {
namespace {

// nn.flush_denormals: every thread that runs the model's arithmetic in predict() (the calling
// thread and the helper encoder thread with two threads; the OpenMP workers with one batch) runs
// with FTZ + DAZ, and with the key off none does.
TEST_F(PredictTest, EveryArithmeticThreadFlushesSubnormals) {
  if (!nn::float_mode_supported()) GTEST_SKIP() << "no MXCSR on this CPU: nothing to set";
  Predictor probe = predictor();
  const audio::FeatureMatrix features =
      probe.features(audio::AudioClip{"x", kRate, 1, audio::make_test_signal(6.0, kRate, 3)});
  const nn::ScopedThreadCount two(2);
  for (const bool flush : {true, false}) {
    for (const int encode_batch : {4, 4096}) {  // several batches: helper thread; one: OpenMP workers
      SCOPED_TRACE(std::string(flush ? "flush" : "no flush") + ", encode_batch " + std::to_string(encode_batch));
      config::PredictOptions options;
      options.encode_batch = encode_batch;
      Predictor p(model::load_trained_model(speech_run()), options, metrics::RealismOptions{}, nn::NumericsOptions{flush});
      const nn::FloatMode before = nn::float_mode();
      p.predict(features);
      const std::vector<nn::FloatMode>& modes = p.arithmetic_thread_modes();
      EXPECT_EQ(modes.size(), 2u);  // the calling thread and one other
      for (std::size_t t = 0; t < modes.size(); ++t) EXPECT_EQ(modes[t].flushing(), flush) << "thread " << t;
      EXPECT_EQ(nn::float_mode(), before);
    }
  }
}

TEST_F(PredictTest, BfloatArithmeticStaysCloseToFloatOverAWholeTake) {
  if (!nn::cpu_has_bfloat16_arithmetic()) GTEST_SKIP() << "this CPU has no AVX512_BF16 (vdpbf16ps)";
  Predictor exact = predictor();
  const audio::FeatureMatrix features =
      exact.features(audio::AudioClip{"x", kRate, 1, audio::make_test_signal(30.0, kRate, 5)});
  config::PredictOptions options;
  options.arithmetic = nn::GruArithmetic::kBfloat16;
  Predictor rounded = predictor(options);
  const motion::FrameMatrix a = exact.predict(features), b = rounded.predict(features);
  ASSERT_EQ(a.rows(), b.rows());
  ASSERT_GT(a.rows(), 1000);  // 30 s: 75 chained windows
  const auto& columns = exact.model().representation->column_names();
  double rotation = 0;
  for (Eigen::Index c = 0; c < a.cols(); ++c) {
    if (columns[static_cast<std::size_t>(c)].find("position") != std::string::npos) continue;
    rotation = std::max(rotation, static_cast<double>((a.col(c) - b.col(c)).cwiseAbs().maxCoeff()));
  }
  std::cout << "largest joint-rotation difference over the take: " << rotation << " rad\n";
  EXPECT_GT(rotation, 0.0);  // the bfloat16 products did run
  // This barely trained tiny model (120 steps) measured 5.3e-3 rad; trained models stay near 1e-3
  // (docs/predict.md: 4.7e-4 paper size, 1.07e-3 mini). A wrong product (one pair of weights
  // swapped in the packing) moves the poses by more than 0.1 rad.
  EXPECT_LT(rotation, 2e-2);
  // Deterministic like float.
  EXPECT_TRUE(predictor(options).predict(features) == b);
}

}  // namespace
}  // namespace gesturegru::predict
