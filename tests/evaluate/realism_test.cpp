#include "gesturegru/metrics/realism.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "common/test_util.h"
#include "common/tiny_model.h"
#include "gesturegru/corpus/synthetic.h"
#include "gesturegru/motion/expmap_representation.h"
#include "gesturegru/model/checkpoint.h"
#include "gesturegru/config/config.h"
#include "gesturegru/metrics/report.h"
#include "gesturegru/metrics/statistics.h"
#include "gesturegru/evaluate/evaluation.h"
#include "gesturegru/predict/predictor.h"
#include "gesturegru/model/trained_model.h"
#include "gesturegru/train/trainer.h"
#include "gesturegru/util/error.h"

namespace gesturegru::evaluate {
namespace {

using namespace gesturegru::metrics;

using nlohmann::json;
namespace fs = std::filesystem;

// ---- building blocks ----------------------------------------------------------------------------

TEST(Realism, InRangeUsesTheWidenedRangeOfEveryJoint) {
  PoseRange range;
  range.joints = {"Root", "Hand"};
  range.mean = Eigen::MatrixXd::Zero(2, 3);
  range.mean.row(1) << 10, 0, 0;
  range.range = Eigen::Vector2d(0, 4);
  range.frames = 1;
  // Frames: the hand at 1.24, 1.26 and 0.5 times its range from its mean (along y); the root at 0,
  // except in the last frame, where it has moved a little.
  Eigen::MatrixXd p = Eigen::MatrixXd::Zero(4, 6);
  p.row(0) << 0, 0, 0, 10, 4 * 1.24, 0;
  p.row(1) << 0, 0, 0, 10, 4 * 1.26, 0;
  p.row(2) << 0, 0, 0, 10, 2, 0;
  p.row(3) << 0, 0.01, 0, 10, 2, 0;
  const std::vector<unsigned char> in = in_range_frames(p, range, 0.25);
  EXPECT_EQ(in, (std::vector<unsigned char>{1, 0, 1, 0}));
  // A wider margin takes the second frame in; the root's zero range does not widen.
  EXPECT_EQ(in_range_frames(p, range, 0.5), (std::vector<unsigned char>{1, 1, 1, 0}));
  EXPECT_THROW(in_range_frames(Eigen::MatrixXd::Zero(2, 9), range, 0.25), DataError);
}

TEST(Realism, SegmentsJoinAShortRemainder) {
  std::vector<unsigned char> in(25, 1);
  for (int f = 20; f < 25; ++f) in[static_cast<std::size_t>(f)] = 0;
  EXPECT_EQ(segment_rates(in, 10), (std::vector<double>{1.0, 1.0, 0.0}));  // 5 frames = half a segment: kept
  in.pop_back();                                                           // 24 frames: 4 left over join
  EXPECT_EQ(segment_rates(in, 10), (std::vector<double>{1.0, 10.0 / 14.0}));
  EXPECT_TRUE(segment_rates({}, 10).empty());
  EXPECT_EQ(segment_frames(10, 50), 500);
  EXPECT_EQ(segment_frames(10, 59.94), 599);
}

TEST(Realism, MovingAverageIsCentredAndTruncated) {
  Eigen::VectorXd x(5);
  x << 0, 0, 3, 0, 6;
  const Eigen::VectorXd y = moving_average(x, 3);
  Eigen::VectorXd expected(5);
  expected << 0, 1, 1, 3, 3;
  EXPECT_TRUE(y.isApprox(expected)) << y.transpose();
  EXPECT_TRUE(moving_average(x, 1).isApprox(x));
}

TEST(Realism, LagCorrelationFindsTheLag) {
  // speed[t] = energy[t - 7]: the best lag is 7 frames, with r = 1.
  Eigen::VectorXd energy(200), speed(200);
  for (int t = 0; t < 200; ++t) energy[t] = std::sin(0.13 * t) + 0.5 * std::sin(0.71 * t);
  for (int t = 0; t < 200; ++t) speed[t] = t >= 7 ? energy[t - 7] : 0.0;
  const LagCorrelation c = lag_correlation(energy, speed, 25);
  EXPECT_EQ(c.best_lag, 7);
  EXPECT_NEAR(c.best, 1.0, 1e-9);
  EXPECT_LT(c.at_zero, 0.9);
}

// ---- on synthetic takes -------------------------------------------------------------------------

class SyntheticRealism : public ::testing::Test {
 protected:
  static constexpr double kFps = 50;
  void SetUp() override {
    corpus::SyntheticCorpusOptions options;
    options.takes = 4;
    options.seconds = 30;
    options.sample_rate = 16000;
    options.seed = 3;
    options.out_dir = "unused";  // synthesize_take writes nothing
    for (int i = 0; i < options.takes; ++i) motions.push_back(corpus::synthesize_take(options, i).motion);
    representation = std::make_unique<motion::ExpmapRepresentation>(motions[0], motion::RepresentationOptions{},
                                                                     "synthetic take 0");
    for (const auto& m : motions) frames.push_back(representation->encode(m, kFps, "synthetic take"));
  }
  std::vector<motion::BvhMotion> motions;
  std::unique_ptr<motion::ExpmapRepresentation> representation;
  std::vector<motion::FrameMatrix> frames;
};

TEST_F(SyntheticRealism, TrainingTakesAreAllInRangeAndAnotherTakeMostly) {
  const std::vector<const motion::FrameMatrix*> training = {&frames[0], &frames[1], &frames[2]};
  const std::optional<PoseRange> range = fit_pose_range(training, *representation, kFps);
  ASSERT_TRUE(range.has_value());
  EXPECT_EQ(range->num_joints(), static_cast<int>(corpus::synthetic_skeleton().joints.size()));
  EXPECT_EQ(range->frames, frames[0].rows() + frames[1].rows() + frames[2].rows());
  EXPECT_GT(range->range.maxCoeff(), 1.0);  // the hands move by more than a length unit
  EXPECT_EQ(range->range[0], 0.0);          // the root is the origin of root-relative positions
  const RealismOptions options;
  for (const auto* f : training) {
    const RealismNumbers n = measure_realism(trace_motion(*f, *representation, kFps, &*range, options), options);
    EXPECT_EQ(n.in_range_rate, 1.0);
    EXPECT_EQ(n.worst_segment_rate, 1.0);
    EXPECT_EQ(n.segment_rates.size(), 3u);  // 30 s in 10 s segments
  }
  // Without the margin even a held-out take of the same speaker leaves the range now and then,
  // with it (nearly) never.
  RealismOptions tight;
  tight.range_margin = 0;
  const double held_out = measure_realism(trace_motion(frames[3], *representation, kFps, &*range, options), options).in_range_rate;
  EXPECT_GT(held_out, 0.99);
  EXPECT_LE(measure_realism(trace_motion(frames[3], *representation, kFps, &*range, tight), tight).in_range_rate,
            held_out);
}

TEST_F(SyntheticRealism, DriftingTakeLeavesTheRangeAndItsLastSegmentIsWorst) {
  const std::vector<const motion::FrameMatrix*> training = {&frames[0], &frames[1], &frames[2]};
  const PoseRange range = *fit_pose_range(training, *representation, kFps);
  // Take 3 with the spine's X rotation channel ramped from 0 to 300 degrees over the take.
  motion::BvhMotion drifting = motions[3];
  const motion::Joint& spine = drifting.skeleton.joints[static_cast<std::size_t>(drifting.skeleton.find("Spine"))];
  const auto x = std::find(spine.channels.begin(), spine.channels.end(), motion::Channel::kXrotation);
  ASSERT_NE(x, spine.channels.end());
  const int column = spine.first_channel + static_cast<int>(x - spine.channels.begin());
  const int F = drifting.num_frames();
  for (int f = 0; f < F; ++f) drifting.frames(f, column) += 300.0 * f / (F - 1);
  const RealismOptions options;
  const MotionTrace trace =
      trace_motion(representation->encode(drifting, kFps, "drifting"), *representation, kFps, &range, options);
  const RealismNumbers n = measure_realism(trace, options);
  EXPECT_LT(n.in_range_rate, 0.5);
  ASSERT_EQ(n.segment_rates.size(), 3u);
  EXPECT_EQ(n.worst_segment, 2);
  EXPECT_DOUBLE_EQ(n.worst_segment_start_seconds, 20.0);
  EXPECT_GT(n.segment_rates[0], n.segment_rates[2]);
  EXPECT_EQ(n.worst_segment_rate, n.segment_rates[2]);
  // Pooled with an undisturbed take: the worst segment is still the drifting take's last.
  const MotionTrace steady = trace_motion(frames[0], *representation, kFps, &range, options);
  const RealismNumbers pooled = pool_realism({&steady, &trace}, options);
  EXPECT_EQ(pooled.worst_segment_take, 1);
  EXPECT_EQ(pooled.worst_segment, 2);
  EXPECT_NEAR(pooled.in_range_rate, (steady.frames() + n.in_range_rate * trace.frames()) / (steady.frames() + trace.frames()),
              1e-12);
  const json j = realism_json(pooled, options, {"steady", "drifting"});
  EXPECT_EQ(j.at("worst_segment").at("take"), "drifting");
  EXPECT_FALSE(j.contains("segments"));
}

TEST_F(SyntheticRealism, SpeedRatioHellingerAndEnvelopeAgainstTheTruth) {
  const RealismOptions options;
  const MotionTrace truth = trace_motion(frames[0], *representation, kFps, nullptr, options);
  // Half the motion: every exp map scaled by 0.5 moves the joints more slowly.
  motion::FrameMatrix half = frames[0];
  half.rightCols(half.cols() - 3) *= 0.5f;
  const MotionTrace slow = trace_motion(half, *representation, kFps, nullptr, options);
  const RealismNumbers self = measure_realism(truth, options, nullptr, &truth);
  EXPECT_DOUBLE_EQ(self.speed_ratio, 1.0);
  EXPECT_NEAR(self.speed_hellinger, 0.0, 1e-7);
  EXPECT_NEAR(self.envelope_correlation, 1.0, 1e-12);
  EXPECT_TRUE(std::isnan(self.in_range_rate));  // no pose range given
  const RealismNumbers n = measure_realism(slow, options, nullptr, &truth);
  EXPECT_GT(n.speed_ratio, 0.3);
  EXPECT_LT(n.speed_ratio, 0.7);
  // The histograms differ, and less than those of a motionless take.
  EXPECT_GT(n.speed_hellinger, 0.05);
  const MotionTrace still = trace_motion(frames[0].topRows(1).replicate(frames[0].rows(), 1), *representation, kFps,
                                         nullptr, options);
  const RealismNumbers none = measure_realism(still, options, nullptr, &truth);
  EXPECT_EQ(none.speed_ratio, 0.0);
  EXPECT_GT(none.speed_hellinger, n.speed_hellinger + 0.1);
  EXPECT_TRUE(std::isnan(none.envelope_correlation));  // a constant envelope has no correlation
  EXPECT_GT(n.envelope_correlation, 0.8);  // slower, but in step with the truth
  // Another take's motion is not in step.
  const MotionTrace other = trace_motion(frames[1].topRows(frames[0].rows()), *representation, kFps, nullptr, options);
  EXPECT_LT(measure_realism(other, options, nullptr, &truth).envelope_correlation, 0.5);
  const json j = realism_json(n, options);
  EXPECT_TRUE(j.at("in_range_rate").is_null());
  EXPECT_TRUE(j.at("worst_segment").is_null());
  EXPECT_NEAR(j.at("speed_ratio").get<double>(), n.speed_ratio, 1e-12);
}

TEST_F(SyntheticRealism, PoseRangeJsonRoundTrip) {
  const PoseRange range = *fit_pose_range({&frames[0], &frames[1]}, *representation, kFps);
  const json j = json::parse(range.to_json().dump());
  const PoseRange back = PoseRange::from_json(j, "test");
  EXPECT_EQ(back.joints, range.joints);
  EXPECT_EQ(back.frames, range.frames);
  EXPECT_TRUE(back.mean.isApprox(range.mean, 1e-15));
  EXPECT_TRUE(back.range.isApprox(range.range, 1e-15));
  json broken = j;
  broken["range"][1] = -1.0;
  EXPECT_THROW(PoseRange::from_json(broken, "test"), DataError);
  broken = j;
  broken["mean"].erase(0);
  EXPECT_THROW(PoseRange::from_json(broken, "test"), DataError);
  broken = j;
  broken.erase("joints");
  try {
    PoseRange::from_json(broken, "checkpoint 'x.ckpt'");
    ADD_FAILURE() << "no error";
  } catch (const DataError& e) {
    EXPECT_NE(std::string(e.what()).find("x.ckpt"), std::string::npos) << e.what();
  }
}

// ---- on a tiny trained model --------------------------------------------------------------------

class RealismModelTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new std::string((fs::temp_directory_path() / ("gesturegru-realism-" + std::to_string(::getpid()))).string());
    testing::write_tiny_corpus(corpus(), /*seed=*/7, /*seconds=*/8, /*validation_takes=*/2);
    testing::train_tiny_model(train::Task::kSpeech, corpus(), run(), 6,
                              {{"model.hidden", 8},
                               {"model.decoder_steps", 20},
                               {"train.batch_size", 4},
                               {"train.eval_every", 3},
                               {"optim.learning_rate", nn::OptimizerOptions{}.learning_rate}});
  }
  static void TearDownTestSuite() {
    std::error_code ec;
    fs::remove_all(*dir_, ec);
    delete dir_;
  }
  static std::string corpus() { return *dir_ + "/corpus"; }
  static std::string run() { return *dir_ + "/speech"; }
  static std::string checkpoint() { return run() + "/" + model::kLatestCheckpoint; }

  static json evaluate(const std::string& model) {
    EvaluationOptions options;
    options.model = model;
    options.corpus = corpus();
    options.windows = 4;
    options.threads = 1;
    std::ostringstream log;
    return evaluate_model(options, log);
  }
  static std::string* dir_;
};
std::string* RealismModelTest::dir_ = nullptr;

TEST_F(RealismModelTest, CheckpointCarriesThePoseRangeOfTheTrainingTakes) {
  const model::TrainedModel model = model::load_trained_model(checkpoint());
  ASSERT_TRUE(model.pose_range.has_value());
  EXPECT_EQ(model.pose_range->num_joints(), static_cast<int>(corpus::synthetic_skeleton().joints.size()));
  // The two training takes of 8 s at 50 fps.
  EXPECT_NEAR(static_cast<double>(model.pose_range->frames), 800, 4);
  const json r = evaluate(checkpoint());
  const json& realism = r.at("realism");
  EXPECT_TRUE(realism.at("skipped").is_null());
  EXPECT_TRUE(realism.at("note").is_null());
  ASSERT_EQ(realism.at("takes").size(), 2u);
  for (const char* who : {"truth", "model", "zero_velocity", "mean_pose"}) {
    const json& o = realism.at("overall").at(who);
    EXPECT_TRUE(o.at("in_range_rate").is_number()) << who;
    EXPECT_TRUE(o.at("worst_segment").is_object()) << who;
    EXPECT_TRUE(o.at("mean_speed").is_number()) << who;
  }
  // Validation takes of the same synthetic speaker stay within the widened training range.
  EXPECT_GT(realism.at("overall").at("truth").at("in_range_rate").get<double>(), 0.99);
  EXPECT_EQ(realism.at("overall").at("zero_velocity").at("mean_speed"), 0.0);
  EXPECT_GT(realism.at("overall").at("truth").at("mean_speed").get<double>(), 1.0);
  EXPECT_TRUE(realism.at("overall").at("model").at("speed_ratio").is_number());
  const std::string md = report_markdown(r);
  EXPECT_NE(md.find("Whole-take realism"), std::string::npos);
  EXPECT_NE(md.find("Speech dependence"), std::string::npos);
  EXPECT_NE(summary_markdown({r}, {"tiny"}).find("| tiny | "), std::string::npos);
}

TEST_F(RealismModelTest, OldCheckpointWithoutPoseRangeLoadsAndSaysSo) {
  const testing::TempDir tmp;
  model::Checkpoint c = model::read_checkpoint(checkpoint());
  ASSERT_TRUE(c.header.contains("pose_range"));
  c.header.erase("pose_range");
  const std::string old = tmp.file("old.ckpt");
  model::write_checkpoint(old, c);
  const model::TrainedModel model = model::load_trained_model(old);
  EXPECT_FALSE(model.pose_range.has_value());
  const json realism = evaluate(old).at("realism");
  EXPECT_TRUE(realism.at("note").is_string());
  EXPECT_TRUE(realism.at("pose_range").is_null());
  EXPECT_TRUE(realism.at("overall").at("model").at("in_range_rate").is_null());
  EXPECT_TRUE(realism.at("overall").at("model").at("mean_speed").is_number());
  // predict --report with it: the outputs are written, the in-range numbers are null with a note.
  config::PredictOptions options;
  options.report = tmp.file("report.json");
  predict::Predictor predictor(model::load_trained_model(old), options);
  std::ostringstream log;
  EXPECT_EQ(predictor.run({corpus() + "/take_003.wav"}, tmp.file("out"), log).succeeded(), 1);
  std::ifstream in(options.report);
  const json report = json::parse(in);
  EXPECT_TRUE(report.at("note").is_string());
  EXPECT_TRUE(report.at("files")[0].at("realism").at("in_range_rate").is_null());
  EXPECT_TRUE(report.at("files")[0].at("realism").at("mean_speed").is_number());
  EXPECT_NE(log.str().find("unavailable"), std::string::npos) << log.str();
  // A damaged range is bad data, not silently ignored.
  c.header["pose_range"] = {{"joints", {"Hips"}}, {"mean", {{0, 0, 0}}}, {"range", {1.0}}, {"frames", 1}};
  model::write_checkpoint(old, c);
  EXPECT_THROW(model::load_trained_model(old), DataError);
}

TEST_F(RealismModelTest, SpeechDependenceSeparatesAListeningModelFromADeafOne) {
  const json d = evaluate(checkpoint()).at("realism").at("speech_dependence");
  ASSERT_TRUE(d.at("skipped").is_null());
  ASSERT_EQ(d.at("takes").size(), 2u);
  EXPECT_EQ(d.at("takes")[0].at("other_audio"), d.at("takes")[1].at("name"));  // cyclic pairing
  EXPECT_EQ(d.at("takes")[1].at("other_audio"), d.at("takes")[0].at("name"));
  EXPECT_TRUE(d.at("own_follows_truth_better_on_every_take").is_boolean());
  // The trained model reads its audio: other audio and silence give other motion.
  for (const auto& t : d.at("takes")) {
    const double own = t.at("own").at("envelope_correlation").get<double>();
    EXPECT_GT(std::abs(own - t.at("other").at("envelope_correlation").get<double>()), 1e-4) << t.dump();
    EXPECT_GT(std::abs(own - t.at("silence").at("envelope_correlation").get<double>()), 1e-4) << t.dump();
    EXPECT_NE(t.at("own").at("mean_speed"), t.at("other").at("mean_speed"));
  }
  // The same model with its encoder's input weights zeroed cannot hear: all three agree.
  const testing::TempDir tmp;
  model::Checkpoint c = model::read_checkpoint(checkpoint());
  bool found = false;
  for (auto& t : c.tensors) {
    if (t.name == "param/encoder.gru.W_ih") {
      std::fill(t.values.begin(), t.values.end(), 0.0f);
      found = true;
    }
  }
  ASSERT_TRUE(found);
  // predict's rest gate hears digital silence whatever the network does: off for the deaf model.
  c.header["config"]["predict"]["rest_seconds"] = 0.0;
  const std::string deaf = tmp.file("deaf.ckpt");
  model::write_checkpoint(deaf, c);
  const json dd = evaluate(deaf).at("realism").at("speech_dependence");
  for (const auto& t : dd.at("takes")) {
    for (const char* key : {"envelope_correlation", "best_lag_correlation", "mean_speed", "in_range_rate"}) {
      const double own = t.at("own").at(key).get<double>();
      EXPECT_NEAR(t.at("other").at(key).get<double>(), own, 1e-6) << key;
      EXPECT_NEAR(t.at("silence").at(key).get<double>(), own, 1e-6) << key;
    }
  }
}

TEST_F(RealismModelTest, PredictReportHasTheRealismOfEveryOutput) {
  const testing::TempDir tmp;
  config::PredictOptions options;
  options.report = tmp.file("report.json");
  predict::Predictor predictor(model::load_trained_model(run()), options);
  std::ostringstream log;
  const std::string missing = tmp.file("missing.wav");
  const predict::PredictReport report =
      predictor.run({corpus() + "/take_003.wav", corpus() + "/take_002.wav", missing}, tmp.file("out"), log);
  EXPECT_EQ(report.succeeded(), 2);
  std::ifstream in(options.report);
  ASSERT_TRUE(in.good()) << log.str();
  const json r = json::parse(in);
  EXPECT_EQ(r.at("format"), "gesturegru-predict-report");
  EXPECT_TRUE(r.at("pose_range").is_object());
  ASSERT_EQ(r.at("files").size(), 3u);
  int with_numbers = 0;
  for (const auto& f : r.at("files")) {
    if (!f.at("ok").get<bool>()) {
      EXPECT_TRUE(f.at("realism").is_null());
      EXPECT_TRUE(f.at("error").is_string());
      continue;
    }
    ++with_numbers;
    const json& x = f.at("realism");
    const double rate = x.at("in_range_rate").get<double>();
    EXPECT_GE(rate, 0.0);
    EXPECT_LE(rate, 1.0);
    EXPECT_TRUE(x.at("worst_segment").is_object());
    EXPECT_LE(x.at("worst_segment").at("in_range_rate").get<double>(), rate);
    EXPECT_TRUE(x.at("mean_speed").is_number());
    EXPECT_TRUE(x.contains("best_lag_correlation"));
    EXPECT_FALSE(x.contains("speed_ratio"));  // needs the truth
    EXPECT_NEAR(x.at("frames").get<double>(), 400, 2);
  }
  EXPECT_EQ(with_numbers, 2);
  EXPECT_NE(log.str().find("realism of"), std::string::npos) << log.str();
}

}  // namespace
}  // namespace gesturegru::evaluate
