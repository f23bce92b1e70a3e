#include "gesturegru/evaluate/evaluation.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <sys/wait.h>

#include "common/process.h"
#include "common/test_util.h"
#include "common/tiny_model.h"
#include "gesturegru/corpus/synthetic.h"
#include "gesturegru/metrics/realism.h"
#include "gesturegru/metrics/report.h"
#include "gesturegru/metrics/statistics.h"
#include "gesturegru/metrics/window_metrics.h"
#include "gesturegru/motion/bvh.h"
#include "gesturegru/motion/kinematics.h"
#include "gesturegru/motion/rotation.h"
#include "gesturegru/config/config.h"
#include "gesturegru/train/trainer.h"
#include "gesturegru/util/error.h"

namespace gesturegru::evaluate {
namespace {

using namespace gesturegru::metrics;

using nlohmann::json;
namespace fs = std::filesystem;

// Root with 6 channels (Z X Y rotation, as Trinity), a spine in Z X Y and an arm in X Y Z order.
const char* kSkeleton = R"(HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT Spine
  {
    OFFSET 0 10 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    JOINT Arm
    {
      OFFSET 5 0 0
      CHANNELS 3 Xrotation Yrotation Zrotation
      End Site
      {
        OFFSET 10 0 0
      }
    }
  }
}
MOTION
Frames: 1
Frame Time: 0.02
0 0 0 0 0 0 0 0 0 0 0 0
)";

motion::ExpmapRepresentation make_representation() {
  const motion::BvhMotion reference = motion::parse_bvh(kSkeleton, "test skeleton");
  return motion::ExpmapRepresentation(reference, motion::RepresentationOptions{}, "test skeleton");
}

int column(const motion::ExpmapRepresentation& rep, const std::string& name) {
  const auto& names = rep.column_names();
  const auto it = std::find(names.begin(), names.end(), name);
  EXPECT_NE(it, names.end()) << name;
  return static_cast<int>(it - names.begin());
}

// Writes the exp map of the rotation given by Euler angles (radians, the joint's order) into `row`.
void set_joint(const motion::ExpmapRepresentation& rep, motion::FrameMatrix& frames, int row, const std::string& joint,
               const motion::AxisOrder& order, const double* angles) {
  const motion::Vector3<double> r = motion::matrix_to_expmap(motion::euler_to_matrix(order, angles));
  const int c = column(rep, joint + ":expmap_x");
  for (int i = 0; i < 3; ++i) frames(row, c + i) = static_cast<float>(r[i]);
}

TEST(EulerAngles, ConvertsEachJointInItsChannelOrderAndSkipsTheRoot) {
  const auto rep = make_representation();
  const EulerAngles euler(rep);
  ASSERT_EQ(euler.dims(), 6);  // Spine and Arm; the root's rotation is excluded
  EXPECT_EQ(euler.names()[0], "Spine:Zrotation");
  EXPECT_EQ(euler.names()[3], "Arm:Xrotation");
  EXPECT_EQ(euler.names()[5], "Arm:Zrotation");
  motion::FrameMatrix frames = motion::FrameMatrix::Zero(1, rep.dim());
  const double spine[3] = {0.3, -0.2, 0.1}, arm[3] = {0.5, 0.25, -0.4};
  set_joint(rep, frames, 0, "Spine", motion::AxisOrder::parse("ZXY"), spine);
  set_joint(rep, frames, 0, "Arm", motion::AxisOrder::parse("XYZ"), arm);
  const Eigen::MatrixXd angles = euler.convert(frames);
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(angles(0, i), spine[i], 1e-6);
    EXPECT_NEAR(angles(0, 3 + i), arm[i], 1e-6);
  }
}

TEST(MartinezError, KnownEulerDifferencesRootExcluded) {
  const auto rep = make_representation();
  const EulerAngles euler(rep);
  const int To = 2;
  // Two windows of two frames. Differences (radians) per frame:
  //   window 0: frame 0 spine Z by 0.3 and arm X by 0.4 -> 0.5; frame 1 none -> 0
  //   window 1: frame 0 arm Y by 0.1 -> 0.1;             frame 1 spine X 0.2, arm Z 0.2 -> sqrt(0.08)
  // The root's position and rotation differ wildly everywhere and must not count.
  motion::FrameMatrix truth = motion::FrameMatrix::Zero(2 * To, rep.dim());
  motion::FrameMatrix pred = truth;
  const auto zxy = motion::AxisOrder::parse("ZXY"), xyz = motion::AxisOrder::parse("XYZ");
  auto set = [&](motion::FrameMatrix& m, int row, const char* joint, double a, double b, double c) {
    const double angles[3] = {a, b, c};
    set_joint(rep, m, row, joint, std::string(joint) == "Spine" ? zxy : xyz, angles);
  };
  set(truth, 0, "Spine", 0.3, 0, 0);
  set(pred, 0, "Arm", 0.4, 0, 0);
  set(truth, 2, "Arm", 0.2, 0.1, 0);
  set(pred, 2, "Arm", 0.2, 0.0, 0);
  set(truth, 3, "Spine", 0.1, 0.2, 0);
  set(pred, 3, "Arm", 0, 0, 0.2);
  set(truth, 3, "Arm", 0, 0, 0);
  for (int r = 0; r < 2 * To; ++r) {
    pred(r, column(rep, "Hips:Xposition")) = 100.0f * static_cast<float>(r + 1);
    pred(r, column(rep, "Hips:expmap_y")) = 1.5f;
  }
  // Spine frame 3: truth (Z 0.1, X 0.2), prediction Z 0.1 too.
  set(pred, 3, "Spine", 0.1, 0, 0);
  const std::vector<double> err = euler_error_per_frame(euler.convert(truth), euler.convert(pred), To);
  ASSERT_EQ(err.size(), 2u);
  EXPECT_NEAR(err[0], (0.5 + 0.1) / 2, 1e-6);
  EXPECT_NEAR(err[1], (0.0 + std::sqrt(0.08)) / 2, 1e-6);
  EXPECT_THROW(euler_error_per_frame(euler.convert(truth), euler.convert(pred), 3), DataError);
}

TEST(MartinezError, HorizonsFollowTheFrameRate) {
  EXPECT_EQ(horizon_frames(80, 50), 4);
  EXPECT_EQ(horizon_frames(160, 50), 8);
  EXPECT_EQ(horizon_frames(320, 50), 16);
  EXPECT_EQ(horizon_frames(400, 50), 20);
  EXPECT_EQ(horizon_frames(80, 25), 2);  // Martinez's own 25 fps data
  EXPECT_EQ(horizon_frames(80, 60), 5);  // 4.8 frames
  EXPECT_EQ(horizon_frames(400, 60), 24);
}

TEST(Baselines, ZeroVelocityIsExactOnConstantMotionAndNotOtherwise) {
  const auto rep = make_representation();
  const EulerAngles euler(rep);
  const int W = 3, To = 5;
  motion::FrameMatrix known(W, rep.dim());
  known.setRandom();
  known *= 0.8f;
  motion::FrameMatrix truth = repeat_known_pose(known, To);  // the pose stays where it was
  ASSERT_EQ(truth.rows(), W * To);
  for (int w = 0; w < W; ++w) {
    for (int t = 0; t < To; ++t) EXPECT_TRUE(truth.row(w * To + t).isApprox(known.row(w)));
  }
  const motion::FrameMatrix baseline = repeat_known_pose(known, To);
  for (double e : euler_error_per_frame(euler.convert(truth), euler.convert(baseline), To)) EXPECT_EQ(e, 0.0);
  // The pose keeps moving: the baseline's error grows with the horizon.
  for (int w = 0; w < W; ++w) {
    for (int t = 0; t < To; ++t) truth(w * To + t, column(rep, "Arm:expmap_x")) += 0.05f * static_cast<float>(t + 1);
  }
  const std::vector<double> err = euler_error_per_frame(euler.convert(truth), euler.convert(baseline), To);
  for (int t = 1; t < To; ++t) EXPECT_GT(err[static_cast<std::size_t>(t)], err[static_cast<std::size_t>(t - 1)]);
  EXPECT_GT(err[0], 0.0);
}

TEST(Hellinger, ZeroForEqualOneForDisjointScaleFree) {
  const std::vector<double> p = {1, 2, 3, 0}, q = {0, 0, 0, 5};
  EXPECT_NEAR(hellinger_distance(p, p), 0.0, 1e-12);
  EXPECT_NEAR(hellinger_distance(p, {3, 6, 9, 0}), 0.0, 1e-12);  // counts, not probabilities
  EXPECT_NEAR(hellinger_distance(p, q), 1.0, 1e-12);
  EXPECT_NEAR(hellinger_distance({1, 0}, {1, 1}), std::sqrt(1 - std::sqrt(0.5)), 1e-12);
  EXPECT_NEAR(hellinger_distance({1, 3}, {2, 1}), hellinger_distance({2, 1}, {1, 3}), 1e-15);
  EXPECT_THROW(hellinger_distance({1, 2}, {1, 2, 3}), DataError);
  EXPECT_THROW(hellinger_distance({0, 0}, {1, 2}), DataError);
}

TEST(Hellinger, HistogramHasAnOverflowBin) {
  Eigen::VectorXd values(7);
  values << -1, 0, 0.5, 1, 1.99, 2, 40;
  const std::vector<double> counts = histogram_with_overflow(values, {0, 1, 2});
  ASSERT_EQ(counts.size(), 3u);  // [0,1) [1,2) overflow
  EXPECT_EQ(counts[0], 3);       // -1 (below the first edge), 0, 0.5
  EXPECT_EQ(counts[1], 2);       // 1, 1.99
  EXPECT_EQ(counts[2], 2);       // 2, 40
}

TEST(Hellinger, SpeedHistogramsAreBinnedByTheTruth) {
  RealismOptions o;
  o.histogram_bins = 2;
  o.histogram_quantile = 1;  // bins over [0, the largest true speed)
  const SpeedHistograms h = speed_histograms({0, 1, 2, 3, 4}, {0.5, 5, 6}, o);
  EXPECT_EQ(h.edges, (std::vector<double>{0, 2, 4}));
  EXPECT_EQ(h.truth, (std::vector<double>{2, 2, 1}));
  EXPECT_EQ(h.motion, (std::vector<double>{1, 0, 2}));
  EXPECT_DOUBLE_EQ(h.hellinger, hellinger_distance({2, 2, 1}, {1, 0, 2}));
  EXPECT_GT(h.hellinger, 0.1);
  EXPECT_NEAR(speed_histograms({0, 1, 2, 3, 4}, {0.5, 1.5, 2.5, 3.5, 9}, o).hellinger, 0.0, 1e-12);
  EXPECT_TRUE(std::isnan(speed_histograms({0, 1, 2}, {}, o).hellinger));
  EXPECT_TRUE(std::isnan(speed_histograms({}, {1, 2}, o).hellinger));
}

TEST(CyclicPartner, TheNextTakeAndTheLastWithTheFirst) {
  EXPECT_EQ(cyclic_partner(0, 3), 1u);
  EXPECT_EQ(cyclic_partner(1, 3), 2u);
  EXPECT_EQ(cyclic_partner(2, 3), 0u);
  EXPECT_EQ(cyclic_partner(0, 1), 0u);
}

// A root moving along a polynomial x(t) = v t + a t^2 / 2 + c t^3; children are carried rigidly.
motion::BvhMotion polynomial_root(double fps, int frames, double v, double a, double c) {
  motion::BvhMotion m = motion::parse_bvh(kSkeleton, "test skeleton");
  m.frame_time = 1.0 / fps;
  m.frames = Eigen::MatrixXd::Zero(frames, m.skeleton.num_channels());
  for (int f = 0; f < frames; ++f) {
    const double t = f / fps;
    m.frames(f, 0) = v * t + 0.5 * a * t * t + c * t * t * t;
    m.frames(f, 1) = 0.75 * v * t;  // Y moves too: speed is the norm
  }
  return m;
}

TEST(Kinematics, ConstantVelocityAtFiftyAndSixtyFps) {
  for (double fps : {50.0, 60.0}) {
    const Eigen::MatrixXd positions = motion::world_joint_positions(polynomial_root(fps, 40, 2.0, 0, 0));
    const KinematicSeries k = kinematic_series(positions, fps);
    ASSERT_EQ(k.speed.rows(), 39);
    ASSERT_EQ(k.acceleration.rows(), 38);
    ASSERT_EQ(k.jerk.rows(), 37);
    ASSERT_EQ(k.speed.cols(), 3);  // three joints
    EXPECT_NEAR(k.speed.maxCoeff(), 2.5, 1e-9) << fps;  // |(2, 1.5)| per second
    EXPECT_NEAR(k.speed.minCoeff(), 2.5, 1e-9) << fps;
    EXPECT_NEAR(k.acceleration.maxCoeff(), 0.0, 1e-7) << fps;
    EXPECT_NEAR(k.jerk.maxCoeff(), 0.0, 1e-5) << fps;
    const Eigen::VectorXd mean = column_means(k.speed);
    EXPECT_NEAR(mean[2], 2.5, 1e-9);
  }
}

TEST(Kinematics, AccelerationAndJerkInUnitsPerSecondPowers) {
  for (double fps : {50.0, 60.0}) {
    // Constant acceleration 3: second differences are exact for a parabola.
    const KinematicSeries ka = kinematic_series(motion::world_joint_positions(polynomial_root(fps, 30, 0, 3.0, 0)), fps);
    EXPECT_NEAR(ka.acceleration.minCoeff(), 3.0, 1e-6) << fps;
    EXPECT_NEAR(ka.acceleration.maxCoeff(), 3.0, 1e-6) << fps;
    EXPECT_NEAR(ka.jerk.maxCoeff(), 0.0, 1e-3) << fps;
    // x = c t^3: jerk 6 c.
    const KinematicSeries kj = kinematic_series(motion::world_joint_positions(polynomial_root(fps, 30, 0, 0, 0.5)), fps);
    EXPECT_NEAR(kj.jerk.minCoeff(), 3.0, 1e-3) << fps;
    EXPECT_NEAR(kj.jerk.maxCoeff(), 3.0, 1e-3) << fps;
  }
}

TEST(Correlation, PearsonBasics) {
  Eigen::VectorXd x(5), y(5);
  x << 1, 2, 3, 4, 5;
  y << 2, 4, 6, 8, 10;
  EXPECT_NEAR(pearson_correlation(x, y), 1.0, 1e-12);
  EXPECT_NEAR(pearson_correlation(x, -y), -1.0, 1e-12);
  y << 1, -1, 0, -1, 1;  // symmetric about the middle: uncorrelated
  EXPECT_NEAR(pearson_correlation(x, y), 0.0, 1e-12);
  EXPECT_TRUE(std::isnan(pearson_correlation(x, Eigen::VectorXd::Constant(5, 2.0))));
}

TEST(EvaluationWindows, DependOnlyOnLengthsSeedAndShape) {
  std::ostringstream log;
  const std::vector<int> lengths = {500, 800};
  const std::vector<std::string> names = {"a", "b"};
  const auto shape = corpus::speech_window(200, 20);
  const auto w1 = evaluation_windows(lengths, names, shape, 16, 7, log);
  const auto w2 = evaluation_windows(lengths, names, shape, 16, 7, log);
  const auto w3 = evaluation_windows(lengths, names, shape, 16, 8, log);
  ASSERT_EQ(w1.size(), 16u);
  bool differs = false;
  for (std::size_t i = 0; i < w1.size(); ++i) {
    EXPECT_EQ(w1[i].take, w2[i].take);
    EXPECT_EQ(w1[i].start, w2[i].start);
    EXPECT_LE(w1[i].start + shape.total_frames(), lengths[static_cast<std::size_t>(w1[i].take)]);
    differs = differs || w1[i].take != w3[i].take || w1[i].start != w3[i].start;
  }
  EXPECT_TRUE(differs) << "another seed should give other windows";
  EXPECT_THROW(evaluation_windows(lengths, names, shape, 0, 7, log), ConfigError);
}

// ---- end to end on tiny trained models ----------------------------------------------------------

class EvaluateModelTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = new testing_root();
    testing::write_tiny_corpus(root_->corpus, /*seed=*/5, /*seconds=*/8);
    train("speech-a", train::Task::kSpeech, 8, 1);
    train("speech-b", train::Task::kSpeech, 12, 2);
    train("motion", train::Task::kMotion, 8, 1);
    train("speech-60fps", train::Task::kSpeech, 8, 1, 60.0, 24);
  }
  static void TearDownTestSuite() {
    std::error_code ec;
    fs::remove_all(root_->dir, ec);
    delete root_;
  }

  struct testing_root {
    std::string dir = (fs::temp_directory_path() / ("gesturegru-evaluate-" + std::to_string(::getpid()))).string();
    std::string corpus = dir + "/corpus";
  };

  static void train(const std::string& name, train::Task task, int hidden, int seed, double fps = 50, int predicted = 0) {
    json overrides = {{"corpus.fps", fps},
                      {"model.hidden", hidden},
                      {"model.decoder_steps", predicted > 0 ? predicted : task == train::Task::kMotion ? 15 : 20},
                      {"train.batch_size", 4},
                      {"train.eval_every", 3},
                      {"train.seed", seed},
                      {"optim.learning_rate", nn::OptimizerOptions{}.learning_rate}};
    if (task == train::Task::kSpeech) overrides["audio.fps"] = fps;
    testing::train_tiny_model(task, root_->corpus, run(name), 6, overrides);
  }
  static std::string run(const std::string& name) { return root_->dir + "/" + name; }

  static json evaluate(const std::string& name, const std::string& dump = "") {
    EvaluationOptions options;
    options.model = run(name);
    options.corpus = root_->corpus;
    options.windows = 6;
    options.seed = 3;
    options.threads = 1;
    options.dump_window = dump;
    std::ostringstream log;
    return evaluate_model(options, log);
  }

  static testing_root* root_;
};
EvaluateModelTest::testing_root* EvaluateModelTest::root_ = nullptr;

TEST_F(EvaluateModelTest, SpeechReportHasEveryField) {
  const testing::TempDir tmp;
  const std::string tsv = tmp.file("window.tsv");
  const json r = evaluate("speech-a", tsv);
  EXPECT_EQ(r.at("format"), "gesturegru-evaluation");
  EXPECT_EQ(r.at("model").at("task"), "speech");
  EXPECT_EQ(r.at("model").at("fps"), 50.0);
  ASSERT_EQ(r.at("corpus").at("takes").size(), 1u);  // the one validation take
  EXPECT_EQ(r.at("corpus").at("takes")[0].at("name"), "take_003");
  EXPECT_EQ(r.at("windows").at("list").size(), 6u);
  for (const char* who : {"model", "zero_velocity", "mean_pose"}) {
    for (const char* loss : {"mse", "angle_loss"}) {
      ASSERT_TRUE(r.at("losses").at(who).at(loss).is_number()) << who << " " << loss;
      EXPECT_GT(r.at("losses").at(who).at(loss).get<double>(), 0.0) << who << " " << loss;
    }
  }
  // 20 frames after the known pose the motion is still nearer that pose than the mean pose.
  for (const char* loss : {"mse", "angle_loss"}) {
    EXPECT_LT(r.at("losses").at("zero_velocity").at(loss).get<double>(),
              r.at("losses").at("mean_pose").at(loss).get<double>()) << loss;
  }
  const json& e = r.at("euler_error");
  ASSERT_TRUE(e.is_object());
  ASSERT_EQ(e.at("frames").size(), 20u);
  ASSERT_EQ(e.at("horizons").size(), 4u);  // 80 160 320 400 ms = frames 4 8 16 20
  EXPECT_EQ(e.at("horizons")[0].at("frame"), 4);
  EXPECT_EQ(e.at("horizons")[3].at("frame"), 20);
  EXPECT_EQ(e.at("horizons")[2].at("model"), e.at("frames")[15].at("model"));
  EXPECT_GT(e.at("horizons")[3].at("mean_pose").get<double>(), 0.0);
  const json& wt = r.at("whole_takes");
  EXPECT_TRUE(wt.at("skipped").is_null());
  for (const char* who : {"truth", "prediction"}) {
    for (const char* key : {"mean_speed", "mean_acceleration", "mean_jerk", "energy_speed_correlation",
                            "best_lag_correlation", "best_lag_seconds"}) {
      EXPECT_TRUE(wt.at(who).at(key).is_number()) << who << " " << key;
    }
  }
  EXPECT_GT(wt.at("truth").at("mean_speed").get<double>(), 0.0);
  const double h = wt.at("hellinger_distance").get<double>();
  EXPECT_GE(h, 0.0);
  EXPECT_LE(h, 1.0);
  EXPECT_EQ(wt.at("histogram").at("truth").size(), wt.at("histogram").at("edges").size());  // bins + overflow
  EXPECT_EQ(wt.at("joints").size(), corpus::synthetic_skeleton().joints.size());
  // The synthetic gestures follow the speech: the recording's own energy-speed correlation is positive.
  EXPECT_GT(wt.at("truth").at("best_lag_correlation").get<double>(), 0.1);

  const std::string md = report_markdown(r);
  EXPECT_NE(md.find("Euler-angle error"), std::string::npos);
  EXPECT_NE(md.find("Hellinger"), std::string::npos);
  // The dumped window: header line, column names, one row per window frame (30 frames).
  std::ifstream in(tsv);
  ASSERT_TRUE(in.good());
  std::string line;
  std::getline(in, line);
  EXPECT_NE(line.find("prediction starts at frame 10"), std::string::npos) << line;
  int rows = 0, predicted = 0;
  std::getline(in, line);
  while (std::getline(in, line)) {
    ++rows;
    if (line.find("NaN") == std::string::npos) ++predicted;
  }
  EXPECT_EQ(rows, 30);
  EXPECT_EQ(predicted, 20);
}

TEST_F(EvaluateModelTest, WindowSetDoesNotDependOnTheModel) {
  const json a = evaluate("speech-a"), b = evaluate("speech-b");
  EXPECT_EQ(a.at("windows"), b.at("windows"));
  // Same windows, so the baselines agree exactly; the models differ.
  EXPECT_EQ(a.at("losses").at("zero_velocity"), b.at("losses").at("zero_velocity"));
  EXPECT_EQ(a.at("losses").at("mean_pose"), b.at("losses").at("mean_pose"));
  EXPECT_NE(a.at("losses").at("model"), b.at("losses").at("model"));
}

TEST_F(EvaluateModelTest, MotionModelSkipsWholeTakesAndLongHorizons) {
  const json r = evaluate("motion");
  EXPECT_EQ(r.at("model").at("task"), "motion");
  EXPECT_FALSE(r.at("windows").at("predicted_inside_context").get<bool>());
  EXPECT_EQ(r.at("windows").at("predicted_frames"), 15);
  const json& h = r.at("euler_error").at("horizons");
  ASSERT_EQ(h.size(), 2u);  // 80 and 160 ms; 320 ms = 16 frames is beyond the 15 predicted
  EXPECT_EQ(h[1].at("frame"), 8);
  EXPECT_TRUE(r.at("whole_takes").at("skipped").is_string());
  const std::string summary = summary_markdown({r, evaluate("speech-a")}, {"motion", "speech"});
  EXPECT_NE(summary.find("| motion |"), std::string::npos);
  EXPECT_NE(summary.find("skipped"), std::string::npos);
  EXPECT_NE(summary.find("400 ms"), std::string::npos);
}

TEST_F(EvaluateModelTest, SixtyFpsModelUsesItsOwnFrameRate) {
  const json r = evaluate("speech-60fps");
  EXPECT_EQ(r.at("model").at("fps"), 60.0);
  const json& e = r.at("euler_error");
  ASSERT_EQ(e.at("frames").size(), 24u);
  EXPECT_NEAR(e.at("frames")[0].at("ms").get<double>(), 1000.0 / 60, 1e-9);
  ASSERT_EQ(e.at("horizons").size(), 4u);  // 80 160 320 400 ms = frames 5 10 19 24 at 60 fps
  EXPECT_EQ(e.at("horizons")[0].at("frame"), 5);
  EXPECT_EQ(e.at("horizons")[1].at("frame"), 10);
  EXPECT_EQ(e.at("horizons")[2].at("frame"), 19);
  EXPECT_EQ(e.at("horizons")[3].at("frame"), 24);
  const json& wt = r.at("whole_takes");
  EXPECT_EQ(wt.at("fps"), 60.0);
  // 8 s of motion at 60 fps (the 50 fps corpus takes have 400 frames).
  EXPECT_NEAR(r.at("corpus").at("takes")[0].at("frames").get<double>(), 480, 2);
  // The recording's speed does not depend on the frame rate it is sampled at (within resampling
  // and noise differences): compare with the 50 fps model on the same take.
  const double s50 = evaluate("speech-a").at("whole_takes").at("truth").at("mean_speed").get<double>();
  EXPECT_NEAR(wt.at("truth").at("mean_speed").get<double>(), s50, 0.25 * s50);
}

TEST_F(EvaluateModelTest, UnknownTakeIsAnError) {
  EvaluationOptions options;
  options.model = run("speech-a");
  options.corpus = root_->corpus;
  options.takes = {"no_such_take"};
  std::ostringstream log;
  EXPECT_THROW(evaluate_model(options, log), ConfigError);
}

// Two evaluated takes, two training takes: every source of the gesture metrics, the mismatched
// one included, and the Markdown tables of the report and the summary.
TEST_F(EvaluateModelTest, GestureMetricsOfEverySource) {
  EvaluationOptions options;
  options.model = run("speech-a");
  options.corpus = root_->corpus;
  options.takes = {"take_002", "take_003"};
  options.windows = 6;
  options.threads = 1;
  options.feature_encoder = run("motion");
  std::ostringstream log;
  const json r = evaluate_model(options, log);
  const json& g = r.at("gesture_metrics");
  // Learned-feature FGD with the motion model's encoder (8 units over 30 frames), named by hash.
  const json& learned = g.at("learned_fgd");
  ASSERT_TRUE(learned.at("skipped").is_null()) << learned;
  EXPECT_EQ(learned.at("features"), 8);
  EXPECT_EQ(learned.at("clip_frames"), 30);
  EXPECT_EQ(learned.at("encoder_hash").get<std::string>().rfind("fnv1a64:", 0), 0u);
  EXPECT_EQ(learned.at("encoder_hash").get<std::string>().size(), 8u + 16u);
  for (const char* who : {"model", "zero_velocity", "mean_pose", "mismatched"}) {
    EXPECT_GT(learned.at("sources").at(who).get<double>(), 0.0) << who;
  }
  EXPECT_EQ(evaluate_model(options, log).at("gesture_metrics").at("learned_fgd"), learned);  // deterministic
  EvaluationOptions wrong = options;
  wrong.feature_encoder = run("speech-b");  // not a motion-pretraining model
  EXPECT_THROW(evaluate_model(wrong, log), ConfigError);
  ASSERT_TRUE(g.at("skipped").is_null());
  EXPECT_EQ(g.at("reference_takes"), 2);
  EXPECT_EQ(g.at("onset_options").at("onset.delta"), 0.07);
  EXPECT_GT(g.at("onsets").at("count").get<int>(), 8);  // 2 takes of 8 s of syllables
  for (const char* who : {"model", "zero_velocity", "mean_pose", "mismatched"}) {
    const json& s = g.at("sources").at(who);
    for (const char* L : {"30", "60", "90"}) EXPECT_GT(s.at("fgd").at(L).get<double>(), 0.0) << who << " " << L;
    EXPECT_EQ(s.at("cca").at("takes").size(), 2u) << who;
    EXPECT_TRUE(s.at("beat_consistency").at("onset_to_beat").is_number()) << who;
    // GENEA's acceleration and jerk per joint of the model's skeleton, and their means.
    const json& k = s.at("kinematics");
    ASSERT_EQ(k.at("joints").size(), g.at("sources").at("truth").at("kinematics").at("joints").size()) << who;
    EXPECT_EQ(k.at("joints")[0].at("name"), "Hips") << who;
    const bool held = std::string(who) == "zero_velocity" || std::string(who) == "mean_pose";
    for (const char* what : {"mean_acceleration", "mean_jerk"}) {
      if (held) EXPECT_EQ(k.at(what).get<double>(), 0.0) << who << " " << what;
      else EXPECT_GT(k.at(what).get<double>(), 0.0) << who << " " << what;
    }
  }
  EXPECT_GT(g.at("sources").at("truth").at("kinematics").at("mean_jerk").get<double>(), 0.0);
  // 8 s takes hold clips of 90 frames: the longest FGD has samples on both sides.
  EXPECT_LT(g.at("sources").at("mismatched").at("fgd").at("30").get<double>(),
            g.at("sources").at("mean_pose").at("fgd").at("30").get<double>());
  EXPECT_GT(g.at("sources").at("truth").at("diversity").get<double>(), 0.0);
  EXPECT_NE(log.str().find("gesture metrics: FGD(30 frames)"), std::string::npos) << log.str();
  const std::string md = report_markdown(r);
  EXPECT_NE(md.find("## Gesture metrics"), std::string::npos);
  EXPECT_NE(md.find("| mismatched |"), std::string::npos);
  EXPECT_NE(md.find("Learned-feature FGD"), std::string::npos);
  EXPECT_NE(md.find("| acceleration | jerk |"), std::string::npos) << md;
  EXPECT_NE(md.find("Acceleration / jerk per joint"), std::string::npos) << md;
  EXPECT_NE(md.find("| Hips | 0 / 0 |"), std::string::npos) << md;  // root-relative: the root is still
  const std::string summary = summary_markdown({r}, {"A"});
  EXPECT_NE(summary.find("### Gesture metrics"), std::string::npos) << summary;
  EXPECT_NE(summary.find("jerk model / truth / zero velocity / mean pose / mismatched"), std::string::npos) << summary;
  const std::string mean_jerk = format_number(g.at("sources").at("truth").at("kinematics").at("mean_jerk"), 4);
  EXPECT_NE(summary.find(" / " + mean_jerk + " / 0 / 0 / "), std::string::npos) << summary;
}

bool png_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  char magic[8] = {};
  in.read(magic, 8);
  return in.gcount() == 8 && std::string(magic + 1, 3) == "PNG" && fs::file_size(path) > 1000;
}

int run_command(const std::string& command) { return testing::run_shell(command).exit_code; }

TEST_F(EvaluateModelTest, ExecutableWritesJsonMarkdownAndSummary) {
  const std::string exe = testing::bin_dir() + "/evaluate";
  if (!fs::exists(exe)) GTEST_SKIP() << "evaluate not built in " << testing::bin_dir();
  const testing::TempDir tmp;
  const std::string cmd = exe + " --model " + run("speech-a") + " --corpus " + root_->corpus +
                          " --windows 6 --seed 3 --threads 1 --quiet --out " + tmp.file("r.json") + " --markdown " +
                          tmp.file("r.md");
  ASSERT_EQ(run_command(cmd), 0) << cmd;
  std::ifstream in(tmp.file("r.json"));
  const json r = json::parse(in);
  // The executable and the library agree on the same windows.
  EXPECT_EQ(r.at("windows"), evaluate("speech-a").at("windows"));
  EXPECT_EQ(r.at("losses"), evaluate("speech-a").at("losses"));
  EXPECT_TRUE(fs::exists(tmp.file("r.md")));
  ASSERT_EQ(run_command(exe + " --summary " + tmp.file("r.json") + " --names A --markdown " + tmp.file("s.md")), 0);
  const std::string text = testing::slurp(tmp.file("s.md"));
  EXPECT_NE(text.find("| A |"), std::string::npos) << text;
  // A model path that does not exist: a data error, exit code 2.
  EXPECT_EQ(run_command(exe + " --model " + tmp.file("none") + " --quiet"), 2);
}

TEST_F(EvaluateModelTest, PlotScriptsWritePngs) {
  if (!testing::have_program("gnuplot")) GTEST_SKIP() << "gnuplot not installed (tools/setup.sh)";
  const testing::TempDir tmp;
  const std::string tools = testing::source_dir() + "/tools";
  ASSERT_EQ(run_command(tools + "/plot-losses --out " + tmp.file("one.png") + " " + run("speech-a")), 0);
  EXPECT_TRUE(png_file(tmp.file("one.png")));
  ASSERT_EQ(run_command(tools + "/plot-losses --metric mse --out " + tmp.file("two.png") + " --panel left " +
                        run("speech-a") + "=A --panel right " + run("speech-b") + " " + run("motion")),
            0);
  EXPECT_TRUE(png_file(tmp.file("two.png")));
  EXPECT_NE(run_command(tools + "/plot-losses --out " + tmp.file("bad.png") + " " + tmp.file("no-run")), 0);
  evaluate("speech-a", tmp.file("w.tsv"));
  ASSERT_EQ(run_command(tools + "/plot_angles.sh " + tmp.file("w.tsv") + " " + tmp.file("angles.png")), 0);
  EXPECT_TRUE(png_file(tmp.file("angles.png")));
}

}  // namespace
}  // namespace gesturegru::evaluate
