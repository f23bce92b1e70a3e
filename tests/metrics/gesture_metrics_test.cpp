// The gesture metrics (metrics/gesture_metrics.h) on the synthetic corpus, whose generator drives
// the gestures by the speech envelope: FGD orders real motion of other takes before the
// zero-velocity baseline and that before the mean pose; on a corpus written with varied pauses
// (as the demo's) the truth's beat consistency with its own speech beats that with another
// take's, and the margin goes when the truth's beats are moved off its speech; diversity, CCA
// and GENEA's acceleration and jerk of every source. Plus the option checks.
#include "gesturegru/metrics/gesture_metrics.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>

#include "common/test_util.h"
#include "gesturegru/audio/audio_file.h"
#include "gesturegru/audio/logmel.h"
#include "gesturegru/audio/onset.h"
#include "gesturegru/corpus/synthetic.h"
#include "gesturegru/motion/bvh.h"
#include "gesturegru/motion/kinematics.h"
#include "gesturegru/util/error.h"

namespace gesturegru::metrics {
namespace {

using nlohmann::json;

struct SyntheticSet {
  double fps = 0;
  std::vector<std::string> names;
  std::vector<Eigen::MatrixXd> positions, mean;  // root-relative, per take
  std::vector<std::vector<double>> onsets;
};

// World joint positions minus the root's (F x 3J) of one take's motion.
Eigen::MatrixXd root_relative(const motion::BvhMotion& m) {
  Eigen::MatrixXd p = motion::world_joint_positions(m);
  const Eigen::MatrixXd root = p.leftCols(3);
  for (Eigen::Index j = 0; j < p.cols() / 3; ++j) p.middleCols(3 * j, 3) -= root;
  return p;
}

// `takes` synthetic takes of `seconds`; positions are world joint positions minus the root's.
SyntheticSet make_set(int takes, double seconds) {
  corpus::SyntheticCorpusOptions o;
  o.takes = takes;
  o.seconds = seconds;
  o.sample_rate = 16000;
  o.seed = 11;
  o.out_dir = "unused";  // synthesize_take writes nothing; validate() asks for a folder
  SyntheticSet s;
  for (int i = 0; i < takes; ++i) {
    const corpus::SyntheticTake t = corpus::synthesize_take(o, i);
    s.fps = t.motion.fps();
    Eigen::MatrixXd p = root_relative(t.motion);
    audio::LogMelOptions mel;
    mel.fps = s.fps;  // feature frame i = motion frame i
    const audio::FeatureMatrix f = audio::LogMelExtractor(mel, o.sample_rate).compute(t.audio);
    s.onsets.push_back(audio::onset_times(f, s.fps, mel.power, audio::OnsetOptions{}));
    s.names.push_back("take_" + std::to_string(i));
    s.positions.push_back(std::move(p));
  }
  // The mean pose over every take, held.
  Eigen::RowVectorXd sum = Eigen::RowVectorXd::Zero(s.positions[0].cols());
  double frames = 0;
  for (const auto& p : s.positions) {
    sum += p.colwise().sum();
    frames += static_cast<double>(p.rows());
  }
  for (const auto& p : s.positions) s.mean.push_back((sum / frames).replicate(p.rows(), 1));
  return s;
}

TakePositions pointers(const std::vector<Eigen::MatrixXd>& v, std::size_t first, std::size_t count) {
  TakePositions out;
  for (std::size_t i = first; i < first + count; ++i) out.push_back(&v[i]);
  return out;
}

class SyntheticGestureMetrics : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    set_ = new SyntheticSet(make_set(6, 40));
    // Takes 0-2 evaluated, 3-5 the reference (as the training takes in evaluate).
    GestureInputs in;
    in.fps = set_->fps;
    in.names = {set_->names.begin(), set_->names.begin() + 3};
    in.onsets = {set_->onsets.begin(), set_->onsets.begin() + 3};
    in.truth = pointers(set_->positions, 0, 3);
    in.sources = {{"mean_pose", pointers(set_->mean, 0, 3)}};
    in.reference = pointers(set_->positions, 3, 3);
    report_ = new json(gesture_metrics_json(in, GestureMetricsOptions{}));
  }
  static void TearDownTestSuite() {
    delete set_;
    delete report_;
  }
  static const json& source(const char* who) { return report_->at("sources").at(who); }
  static SyntheticSet* set_;
  static json* report_;
};
SyntheticSet* SyntheticGestureMetrics::set_ = nullptr;
json* SyntheticGestureMetrics::report_ = nullptr;

TEST_F(SyntheticGestureMetrics, SpeechHasSyllableRateOnsets) {
  const double rate = report_->at("onsets").at("per_second").get<double>();
  EXPECT_GT(rate, 1.0);
  EXPECT_LT(rate, 10.0);
}

TEST_F(SyntheticGestureMetrics, BeatConsistencyInRange) {
  for (const char* dir : {"onset_to_beat", "beat_to_onset"}) {
    const double own = source("truth").at("beat_consistency").at(dir).get<double>();
    EXPECT_GT(own, 0.0) << dir;
    EXPECT_LE(own, 1.0) << dir;
  }
  // 13 of the 14 joints move in the reference (the root is 0 in root-relative positions).
  EXPECT_EQ(source("truth").at("beat_consistency").at("joints"), 13);
  // At most one beat per 2 x 7/30 s window: fewer than 2.2 per second per joint.
  const double rate = source("truth").at("beat_consistency").at("beats_per_second").get<double>();
  EXPECT_GT(rate, 0.5);
  EXPECT_LT(rate, 2.2);
  // Still motion has no beats: no onset is matched.
  EXPECT_EQ(source("zero_velocity").at("beat_consistency").at("onset_to_beat").get<double>(), 0.0);
  EXPECT_TRUE(source("zero_velocity").at("beat_consistency").at("beat_to_onset").is_null());
}

// GENEA's acceleration and jerk for every source: the held poses 0 at every joint, the recordings
// (own and other takes) moving, of the same order.
TEST_F(SyntheticGestureMetrics, KinematicsOfEverySource) {
  for (const char* who : {"zero_velocity", "mean_pose"}) {
    const json& k = source(who).at("kinematics");
    EXPECT_EQ(k.at("mean_acceleration").get<double>(), 0.0) << who;
    EXPECT_EQ(k.at("mean_jerk").get<double>(), 0.0) << who;
    ASSERT_EQ(k.at("joints").size(), 14u) << who;
  }
  const json& truth = source("truth").at("kinematics");
  const json& other = source("mismatched").at("kinematics");
  for (const char* what : {"mean_acceleration", "mean_jerk"}) {
    const double t = truth.at(what).get<double>(), o = other.at(what).get<double>();
    EXPECT_GT(t, 0.0) << what;
    EXPECT_GT(o, 0.5 * t) << what;
    EXPECT_LT(o, 2.0 * t) << what;
  }
  EXPECT_EQ(truth.at("joints")[0].at("jerk").get<double>(), 0.0);  // the root, 0 in root-relative positions
  EXPECT_GT(truth.at("joints")[9].at("jerk").get<double>(), 0.0);  // a hand
}

TEST_F(SyntheticGestureMetrics, FgdOrdersOtherTruthZeroVelocityMeanPose) {
  for (const char* L : {"30", "60", "90"}) {
    const double other = source("mismatched").at("fgd").at(L).get<double>();
    const double zero = source("zero_velocity").at("fgd").at(L).get<double>();
    const double mean = source("mean_pose").at("fgd").at(L).get<double>();
    std::cout << "FGD " << L << " frames: other truth " << other << ", zero velocity " << zero << ", mean pose "
              << mean << "\n";
    EXPECT_GT(other, 0.0) << L;
    EXPECT_LT(other, zero) << L;
    EXPECT_LT(zero, mean) << L;
  }
  EXPECT_TRUE(source("truth").at("fgd").at("30").is_null());  // the truth is the reference
}

TEST_F(SyntheticGestureMetrics, DiversityAndCca) {
  EXPECT_GT(source("truth").at("diversity").get<double>(), 0.0);
  EXPECT_GT(source("mismatched").at("diversity").get<double>(), 0.0);
  EXPECT_GT(source("truth").at("l1_deviation").get<double>(), 0.0);
  EXPECT_LT(source("mean_pose").at("l1_deviation").get<double>(), 1e-9);  // one pose held
  // Another take's truth is not linearly related to this take's, so its first canonical
  // correlation stays below one; held poses have no variance (no correlation).
  const double first = source("mismatched").at("cca").at("first").get<double>();
  EXPECT_GT(first, 0.0);
  EXPECT_LT(first, 1.0);
  for (const auto& t : source("zero_velocity").at("cca").at("takes")) EXPECT_TRUE(t.at("first").is_null());
  EXPECT_TRUE(source("zero_velocity").at("cca").at("first").is_null());  // takes centred: nothing varies
  EXPECT_EQ(source("mismatched").at("cca").at("takes").size(), 3u);
}

// The truth with its frames moved in blocks of `seconds` (a fixed permutation; the remainder
// stays at the end): the same motion and beats, no longer in time with the take's speech.
Eigen::MatrixXd block_shuffled(const Eigen::MatrixXd& p, double fps, double seconds) {
  const Eigen::Index B = static_cast<Eigen::Index>(std::lround(seconds * fps)), blocks = p.rows() / B;
  Eigen::MatrixXd out = p;
  for (Eigen::Index k = 0; k < blocks; ++k) {
    const Eigen::Index from = (k * 7 + 3) % blocks;  // a permutation while 7 does not divide `blocks`
    out.middleRows(k * B, B) = p.middleRows(from * B, B);
  }
  return out;
}

// A corpus written as the demo writes its own (varied pauses), read back from its files: the
// generator moves the arms with the speech and stills them in the pauses, so the truth's motion
// beats fall where its own speech has onsets and another take's speech does not. The margin is
// the coupling: with the truth's beats moved off its speech (2 s blocks permuted) it is gone.
TEST(GestureMetricsCoupling, OwnSpeechBeatsAnotherTakesSpeech) {
  const testing::TempDir dir;
  corpus::SyntheticCorpusOptions o;
  o.out_dir = dir.path().string();
  o.takes = 6;
  o.seconds = 40;
  o.sample_rate = 16000;
  o.seed = 11;
  o.varied_pauses = true;
  const std::vector<std::string> names = corpus::write_synthetic_corpus(o);
  std::vector<Eigen::MatrixXd> positions, shuffled;
  std::vector<std::vector<double>> onsets;
  double fps = 0;
  for (const auto& name : names) {
    const motion::BvhMotion m = motion::read_bvh(dir.file(name + ".bvh"));
    fps = m.fps();
    positions.push_back(root_relative(m));
    shuffled.push_back(block_shuffled(positions.back(), fps, 2.0));
    audio::LogMelOptions mel;
    mel.fps = fps;
    const audio::AudioClip clip = audio::read_audio(dir.file(name + ".wav"));
    onsets.push_back(audio::onset_times(audio::LogMelExtractor(mel, clip.sample_rate).compute(clip), fps, mel.power,
                                        audio::OnsetOptions{}));
  }
  GestureInputs in;
  in.fps = fps;
  in.names = {names.begin(), names.begin() + 3};
  in.onsets = {onsets.begin(), onsets.begin() + 3};
  in.truth = pointers(positions, 0, 3);
  in.sources = {{"shuffled", pointers(shuffled, 0, 3)}};
  in.reference = pointers(positions, 3, 3);
  const json r = gesture_metrics_json(in, GestureMetricsOptions{});
  auto bc = [&](const char* who) { return r.at("sources").at(who).at("beat_consistency").at("onset_to_beat").get<double>(); };
  ASSERT_NE(positions[0].rows() / std::lround(2.0 * fps) % 7, 0);  // 19 blocks of 2 s in 40 s
  const double own = bc("truth"), other = bc("mismatched"), moved = bc("shuffled");
  std::cout << "beat consistency onset -> beat: own speech " << own << ", another take's " << other
            << ", own speech with the truth's 2 s blocks permuted " << moved << "\n";
  constexpr double kMargin = 0.025;  // measured 0.041 here (docs/evaluation.md)
  EXPECT_GT(own - other, kMargin);
  EXPECT_GT(own - moved, kMargin);
  EXPECT_LT(std::abs(moved - other), kMargin);  // moved beats are no better than another take's
}

// GENEA's average acceleration and jerk on a known trajectory: joint 1 moves as x = c t^3, so its
// third difference times fps^3 is 6c at every frame and its second difference times fps^2 is
// 6c (k + 1) / fps at frame k; takes of different lengths count alike (the mean over takes).
TEST(GestureMetrics, KinematicsAsGenea) {
  const double fps = 20, c = 0.5;
  auto take = [&](int frames) {
    Eigen::MatrixXd p = Eigen::MatrixXd::Zero(frames, 6);  // joint 0 still
    for (int t = 0; t < frames; ++t) p(t, 3) = c * std::pow(t / fps, 3);
    return p;
  };
  const Eigen::MatrixXd a = take(10), b = take(30);
  GestureInputs in;
  in.fps = fps;
  in.names = {"a", "b"};
  in.onsets = {{0.1}, {0.1}};
  in.truth = {&a, &b};
  in.joint_names = {"Still", "Cubic"};
  GestureMetricsOptions o;
  o.fgd_clip_frames = {"5"};
  o.diversity_clip_frames = 5;
  const json k = gesture_metrics_json(in, o).at("sources").at("truth").at("kinematics");
  // Mean over k = 0 .. F-3 of 6c (k + 1) / fps = 6c (F - 1) / (2 fps); F = 10 and 30, then their mean.
  const double acc = 0.5 * (6 * c * 9 / (2 * fps) + 6 * c * 29 / (2 * fps));
  EXPECT_EQ(k.at("joints")[1].at("name"), "Cubic");
  EXPECT_NEAR(k.at("joints")[1].at("acceleration").get<double>(), acc, 1e-9);
  EXPECT_NEAR(k.at("joints")[1].at("jerk").get<double>(), 6 * c, 1e-6);
  EXPECT_EQ(k.at("joints")[0].at("jerk").get<double>(), 0.0);
  EXPECT_NEAR(k.at("mean_acceleration").get<double>(), acc / 2, 1e-9);
  EXPECT_NEAR(k.at("mean_jerk").get<double>(), 3 * c, 1e-6);
}

TEST(GestureMetricsOptions, ChecksClipFramesAndRanges) {
  GestureMetricsOptions o;
  EXPECT_EQ(o.clip_frames(), (std::vector<int>{30, 60, 90}));
  o.fgd_clip_frames = {"30", "x"};
  EXPECT_THROW(o.validate(), ConfigError);
  o.fgd_clip_frames = {"1"};
  EXPECT_THROW(o.validate(), ConfigError);
  o = GestureMetricsOptions{};
  o.beat_sigma_seconds = 0;
  EXPECT_THROW(o.validate(), ConfigError);
}

TEST(GestureMetrics, RejectsMismatchedSources) {
  Eigen::MatrixXd a = Eigen::MatrixXd::Random(100, 6), b = Eigen::MatrixXd::Random(90, 6);
  GestureInputs in;
  in.names = {"a"};
  in.onsets = {{0.5}};
  in.truth = {&a};
  in.sources = {{"model", {&b}}};
  EXPECT_THROW(gesture_metrics_json(in, GestureMetricsOptions{}), DataError);
  const Eigen::MatrixXd c = Eigen::MatrixXd::Random(100, 9);  // a reference of another skeleton
  in.sources.clear();
  in.reference = {&c};
  EXPECT_THROW(gesture_metrics_json(in, GestureMetricsOptions{}), DataError);
}

}  // namespace
}  // namespace gesturegru::metrics
