// The onset detector (audio/onset.h): peak picking by its definition on small series, and the
// onset frames of a real recording against tests/fixtures/metrics/onsets_2_scott_0_1_1.json,
// computed by make_onset_fixture.py beside it with numpy/scipy (its own log-mel, librosa's
// onset-strength and peak-picking arithmetic).
#include "gesturegru/audio/onset.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <fstream>

#include "common/test_util.h"
#include "gesturegru/audio/audio_file.h"
#include "gesturegru/util/error.h"

namespace gesturegru::audio {
namespace {

TEST(Onset, DefaultWindowsAtFiftyFps) {
  const PeakWindows w = peak_windows(OnsetOptions{}, 50);
  EXPECT_EQ(w.pre_max, 1);   // floor(0.03 * 50)
  EXPECT_EQ(w.post_max, 1);  // floor(0) + 1
  EXPECT_EQ(w.pre_avg, 5);   // floor(0.1 * 50), not 4 from 5.000000000000001 rounding down
  EXPECT_EQ(w.post_avg, 6);
  EXPECT_EQ(w.wait, 1);
}

TEST(Onset, PeakPickingRules) {
  PeakWindows w;
  w.pre_max = 2;
  w.post_max = 3;
  w.pre_avg = 2;
  w.post_avg = 3;
  w.wait = 2;
  w.delta = 0.2;
  Eigen::VectorXd x(12);
  // 2: a peak; 3: equal neighbour after a peak inside the wait; 7: below the mean + delta;
  // 10: a peak (its post-max window is truncated). Means: 0.46 at 2, 0.19 at 7, 0.35 at 10.
  x << 0, 0.2, 1.0, 1.0, 0.1, 0, 0.3, 0.35, 0.3, 0, 0.9, 0.2;
  EXPECT_EQ(pick_peaks(x, w), (std::vector<int>{2, 10}));
  w.delta = 0.0;
  EXPECT_EQ(pick_peaks(x, w), (std::vector<int>{2, 7, 10}));
  w.wait = 0;
  EXPECT_EQ(pick_peaks(x, w), (std::vector<int>{2, 3, 7, 10}));
}

TEST(Onset, StrengthIsPositiveFlux) {
  FeatureMatrix f(3, 2);
  f << 0, 0, 1, -1, 0.5, 2;  // ln units; power 2: dB = 10 / ln 10 per unit
  const Eigen::VectorXd o = onset_strength(f, 2.0, 80.0);
  const double k = 10.0 / std::log(10.0);
  EXPECT_DOUBLE_EQ(o[0], 0.0);
  EXPECT_NEAR(o[1], k * 1.0 / 2, 1e-5);         // (1 + 0) / 2
  EXPECT_NEAR(o[2], k * 3.0 / 2, 1e-5);         // (0 + 3) / 2
  EXPECT_TRUE(onset_frames(FeatureMatrix::Zero(10, 3), 50, 1.0, OnsetOptions{}).empty());  // silence
}

TEST(Onset, RejectsBadOptions) {
  OnsetOptions o;
  o.delta = 2;
  EXPECT_THROW(o.validate(), ConfigError);
}

TEST(Onset, RealSpeechMatchesIndependentPython) {
  GESTUREGRU_REALDATA_FILE(path, "speech/2_scott_0_1_1.wav");
  std::ifstream in(testing::fixture_path("metrics/onsets_2_scott_0_1_1.json"));
  ASSERT_TRUE(in);
  const nlohmann::json fx = nlohmann::json::parse(in);
  const AudioClip clip = read_audio(path);
  ASSERT_EQ(clip.samples.size(), fx["samples"].get<std::size_t>());
  LogMelOptions mel;  // the fixture's features are the defaults at 50 fps
  const LogMelExtractor extractor(mel, clip.sample_rate);
  const FeatureMatrix features = extractor.compute(clip);
  ASSERT_EQ(features.rows(), fx["frames"].get<Eigen::Index>());
  const std::vector<int> got = onset_frames(features, mel.fps, mel.power, OnsetOptions{});
  const auto expected = fx["onset_frames"].get<std::vector<int>>();
  ASSERT_GT(expected.size(), 200u);  // about 5 per second of speech
  // The script reports the frames within 1e-4 of a threshold (none for this file): there a float
  // rounding difference could flip a decision; elsewhere the frames must be identical.
  ASSERT_TRUE(fx["near_threshold_frames"].empty());
  EXPECT_EQ(got, expected);
}

}  // namespace
}  // namespace gesturegru::audio
