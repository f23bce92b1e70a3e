// The gesture metrics (metrics/gesture_metrics.h) on the synthetic corpus, whose generator drives
// the gestures by the speech envelope: FGD orders real motion of other takes before the
// zero-velocity baseline and that before the mean pose; beat consistency, diversity and CCA in
// their ranges. Plus the option checks.
#include "gesturegru/metrics/gesture_metrics.h"

#include <gtest/gtest.h>

#include <cmath>

#include "gesturegru/audio/logmel.h"
#include "gesturegru/audio/onset.h"
#include "gesturegru/corpus/synthetic.h"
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
    Eigen::MatrixXd p = motion::world_joint_positions(t.motion);
    const Eigen::MatrixXd root = p.leftCols(3);
    for (Eigen::Index j = 0; j < p.cols() / 3; ++j) p.middleCols(3 * j, 3) -= root;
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

// With BEAT/EMAGE's definition (per-joint speed minima, sigma 0.3 s) the synthetic truth scores
// about as high with another take's speech as with its own (docs/evaluation.md: beats are dense,
// so every onset has one near it): the numbers are printed, only their range is checked here.
TEST_F(SyntheticGestureMetrics, BeatConsistencyOfTruthAndMismatched) {
  for (const char* dir : {"onset_to_beat", "beat_to_onset"}) {
    const double own = source("truth").at("beat_consistency").at(dir).get<double>();
    const double other = source("mismatched").at("beat_consistency").at(dir).get<double>();
    std::cout << "beat consistency " << dir << ": own speech " << own << ", another take's " << other << "\n";
    EXPECT_GT(own, 0.0) << dir;
    EXPECT_LE(own, 1.0) << dir;
  }
  // Still motion has no beats: no onset is matched.
  EXPECT_EQ(source("zero_velocity").at("beat_consistency").at("onset_to_beat").get<double>(), 0.0);
  EXPECT_TRUE(source("zero_velocity").at("beat_consistency").at("beat_to_onset").is_null());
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
}

}  // namespace
}  // namespace gesturegru::metrics
