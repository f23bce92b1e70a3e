#include "gesturegru/corpus/synthetic.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "common/test_util.h"
#include "gesturegru/audio/audio_file.h"
#include "gesturegru/util/atomic_file.h"
#include "gesturegru/util/error.h"

namespace gesturegru::corpus {
namespace {

namespace fs = std::filesystem;

double correlation(const std::vector<double>& x, const std::vector<double>& y) {
  const std::size_t n = std::min(x.size(), y.size());
  double mx = 0, my = 0;
  for (std::size_t i = 0; i < n; ++i) mx += x[i], my += y[i];
  mx /= n;
  my /= n;
  double sxy = 0, sxx = 0, syy = 0;
  for (std::size_t i = 0; i < n; ++i) {
    sxy += (x[i] - mx) * (y[i] - my);
    sxx += (x[i] - mx) * (x[i] - mx);
    syy += (y[i] - my) * (y[i] - my);
  }
  return sxy / std::sqrt(sxx * syy);
}

// RMS of the audio over each motion frame's interval, and the speed of the rotation channels.
struct EnergyAndSpeed {
  std::vector<double> rms, speed;
};
EnergyAndSpeed energy_and_speed(const std::vector<float>& audio, int sample_rate, const motion::BvhMotion& m) {
  EnergyAndSpeed out;
  const int frames = m.num_frames();
  for (int f = 0; f < frames; ++f) {
    const std::size_t a = static_cast<std::size_t>(f * m.frame_time * sample_rate);
    const std::size_t b = std::min(audio.size(), static_cast<std::size_t>((f + 1) * m.frame_time * sample_rate));
    double s = 0;
    for (std::size_t i = a; i < b; ++i) s += audio[i] * audio[i];
    out.rms.push_back(b > a ? std::sqrt(s / (b - a)) : 0.0);
    out.speed.push_back(f == 0 ? 0.0 : (m.frames.row(f).tail(m.frames.cols() - 3) -
                                         m.frames.row(f - 1).tail(m.frames.cols() - 3)).norm());
  }
  return out;
}

// Correlation of audio energy at frame f with motion speed at frame f + lag.
double lagged_correlation(const EnergyAndSpeed& e, int lag) {
  std::vector<double> x, y;
  for (std::size_t f = 0; f < e.rms.size(); ++f) {
    const long g = static_cast<long>(f) + lag;
    if (g < 0 || g >= static_cast<long>(e.speed.size())) continue;
    x.push_back(e.rms[f]);
    y.push_back(e.speed[static_cast<std::size_t>(g)]);
  }
  return correlation(x, y);
}

TEST(SyntheticCorpus, SameArgumentsGiveIdenticalFiles) {
  testing::TempDir dir;
  SyntheticCorpusOptions o;
  o.takes = 3;
  o.seconds = 5.0;
  o.seed = 42;
  o.out_dir = dir.file("one");
  const auto names = write_synthetic_corpus(o);
  EXPECT_EQ(names, (std::vector<std::string>{"take_000", "take_001", "take_002"}));
  o.out_dir = dir.file("two");
  write_synthetic_corpus(o);
  int compared = 0;
  for (const auto& e : fs::directory_iterator(dir.file("one"))) {
    const std::string name = e.path().filename().string();
    EXPECT_EQ(read_file(e.path().string()), read_file(dir.file("two/" + name))) << name;
    ++compared;
  }
  EXPECT_EQ(compared, 7);  // 3 x (wav + bvh) + corpus.json
  // Another seed gives other data; takes of one corpus differ from each other.
  o.seed = 43;
  o.out_dir = dir.file("three");
  write_synthetic_corpus(o);
  EXPECT_NE(read_file(dir.file("one/take_000.bvh")), read_file(dir.file("three/take_000.bvh")));
  EXPECT_NE(read_file(dir.file("one/take_000.wav")), read_file(dir.file("one/take_001.wav")));

  const nlohmann::json manifest = nlohmann::json::parse(read_file(dir.file("one/corpus.json")));
  ASSERT_EQ(manifest["takes"].size(), 3u);
  EXPECT_EQ(manifest["takes"][0]["split"], "train");
  EXPECT_EQ(manifest["takes"][1]["split"], "validation");
  EXPECT_EQ(manifest["takes"][2]["split"], "validation");
  EXPECT_EQ(manifest["takes"][2]["audio"], "take_002.wav");
}

TEST(SyntheticCorpus, FilesHaveTheTrinityLayout) {
  testing::TempDir dir;
  SyntheticCorpusOptions o;
  o.takes = 1;
  o.validation_takes = 0;
  o.seconds = 4.0;
  o.out_dir = dir.path().string();
  write_synthetic_corpus(o);
  const audio::AudioClip clip = audio::read_audio(dir.file("take_000.wav"));
  EXPECT_EQ(clip.sample_rate, 44100);
  EXPECT_EQ(clip.source_channels, 1);
  EXPECT_EQ(clip.samples.size(), 4u * 44100u);
  const motion::BvhMotion m = motion::read_bvh(dir.file("take_000.bvh"));
  EXPECT_NEAR(m.fps(), 59.94, 1e-9);
  EXPECT_EQ(m.num_frames(), static_cast<int>(4 * 59.94));
  ASSERT_EQ(m.skeleton.joints.size(), 14u);
  EXPECT_EQ(m.skeleton.joints[0].name, "Hips");
  EXPECT_EQ(m.skeleton.joints[0].channels.size(), 6u);
  EXPECT_EQ(m.skeleton.joints[0].channels[3], motion::Channel::kZrotation);
  for (const char* j : {"Spine", "Spine1", "Spine2", "Neck", "Head", "LeftShoulder", "LeftArm", "LeftForeArm",
                        "LeftHand", "RightShoulder", "RightArm", "RightForeArm", "RightHand"}) {
    const int k = m.skeleton.find(j);
    ASSERT_GE(k, 0) << j;
    const auto& ch = m.skeleton.joints[k].channels;
    EXPECT_EQ(ch, (std::vector<motion::Channel>{motion::Channel::kZrotation, motion::Channel::kXrotation,
                                                motion::Channel::kYrotation}))
        << j;
  }
  EXPECT_TRUE(m.skeleton.joints[m.skeleton.find("Head")].has_end_site);
  EXPECT_THROW(SyntheticCorpusOptions{}.validate(), ConfigError);
}

TEST(SyntheticCorpus, MotionFollowsTheSpeechEnergyWithALag) {
  SyntheticCorpusOptions o;
  o.out_dir = "unused";
  o.seconds = 40.0;
  for (int take = 0; take < 2; ++take) {
    const SyntheticTake t = synthesize_take(o, take);
    const EnergyAndSpeed e = energy_and_speed(t.audio, o.sample_rate, t.motion);
    const int lag = static_cast<int>(std::lround(o.lag_seconds * o.motion_fps));
    const double at_lag = lagged_correlation(e, lag);
    const double reversed = lagged_correlation(e, -lag);
    EXPECT_GT(at_lag, 0.35) << "take " << take;
    EXPECT_GT(at_lag, reversed + 0.15) << "motion follows the speech, it does not lead it";

    // Pauses exist, and during a long pause the arms hang at rest.
    int silent = 0, rest_frames = 0;
    double rest_lift = 0, speech_lift = 0;
    int speech_frames = 0;
    const int arm = t.motion.skeleton.joints[t.motion.skeleton.find("LeftArm")].first_channel;
    const int window = static_cast<int>(0.6 * o.motion_fps);
    for (std::size_t f = window; f < e.rms.size(); ++f) {
      double recent = 0;
      for (int k = 0; k < window; ++k) recent = std::max(recent, e.rms[f - k]);
      if (e.rms[f] < 0.01) ++silent;
      const double lift = std::abs(t.motion.frames(static_cast<long>(f), arm) + 75.0);
      if (recent < 0.01) {
        rest_lift += lift;
        ++rest_frames;
      } else {
        speech_lift += lift;
        ++speech_frames;
      }
    }
    const double silent_fraction = static_cast<double>(silent) / e.rms.size();
    EXPECT_GT(silent_fraction, 0.1);
    EXPECT_LT(silent_fraction, 0.7);
    ASSERT_GT(rest_frames, 0);
    ASSERT_GT(speech_frames, 0);
    EXPECT_LT(rest_lift / rest_frames, 4.0) << "arms rest in pauses (degrees from the rest pose)";
    EXPECT_GT(speech_lift / speech_frames, 2.0 * rest_lift / rest_frames);
  }
}

}  // namespace
}  // namespace gesturegru::corpus

namespace gesturegru::corpus {
namespace {

// The longest run of exactly zero samples, in seconds.
double longest_digital_silence(const std::vector<float>& audio, int sample_rate) {
  std::size_t run = 0, longest = 0;
  for (float x : audio) {
    run = x == 0.0f ? run + 1 : 0;
    longest = std::max(longest, run);
  }
  return static_cast<double>(longest) / sample_rate;
}

// --varied-pauses: long pauses, some of them digital silence, with the speaker at rest (the arm
// channels hold still while the pause lasts); without it no sample run is digitally silent.
TEST(SyntheticCorpus, VariedPausesHoldLongDigitalSilencesWithTheSpeakerAtRest) {
  SyntheticCorpusOptions plain;
  plain.out_dir = "unused";
  plain.seconds = 60;
  plain.sample_rate = 16000;
  SyntheticCorpusOptions varied = plain;
  varied.varied_pauses = true;
  double longest_plain = 0, longest_varied = 0;
  int rest_checked = 0;
  for (int take = 0; take < 8; ++take) {
    const SyntheticTake a = synthesize_take(plain, take), b = synthesize_take(varied, take);
    longest_plain = std::max(longest_plain, longest_digital_silence(a.audio, plain.sample_rate));
    longest_varied = std::max(longest_varied, longest_digital_silence(b.audio, varied.sample_rate));
    // The motion before the first pause is the same (the extra draws come after it).
    EXPECT_TRUE(a.motion.frames.topRows(10) == b.motion.frames.topRows(10)) << "take " << take;
    // In the second half of every pause of 2 s or more the arms are at rest: the LeftArm channels
    // move no more than the idle sway allows (frame steps under 0.1 degrees on average).
    const SyntheticDrive& d = b.drive;
    const motion::Skeleton& sk = b.motion.skeleton;
    const int arm = sk.joints[sk.find("LeftArm")].first_channel;
    std::size_t start = 0;
    for (std::size_t i = 0; i <= d.envelope.size(); ++i) {
      const bool silent = i < d.envelope.size() && d.envelope[i] == 0.0f;
      if (silent) continue;
      const double seconds = static_cast<double>(i - start) / d.control_rate;
      if (seconds >= 2.0 && start > 0) {
        const int f0 = static_cast<int>((start / d.control_rate + seconds / 2) / b.motion.frame_time);
        const int f1 = std::min(b.motion.num_frames() - 1, static_cast<int>((i / d.control_rate) / b.motion.frame_time));
        double step = 0;
        for (int f = f0 + 1; f <= f1; ++f) step += std::abs(b.motion.frames(f, arm) - b.motion.frames(f - 1, arm));
        EXPECT_LT(step / std::max(1, f1 - f0), 0.1) << "take " << take << ", pause from " << start / d.control_rate << " s";
        ++rest_checked;
      }
      start = i + 1;
    }
  }
  EXPECT_LT(longest_plain, 0.01);
  EXPECT_GT(longest_varied, 2.0);
  EXPECT_GT(rest_checked, 3);
}

}  // namespace
}  // namespace gesturegru::corpus
