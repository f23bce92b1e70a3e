#include "gesturegru/audio/logmel.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <iostream>
#include <limits>
#include <set>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

#include "common/test_util.h"
#include "gesturegru/audio/audio_file.h"
#include "gesturegru/util/atomic_file.h"
#include "gesturegru/util/error.h"

namespace gesturegru::audio {
namespace {

const nlohmann::json& reference() {
  static const nlohmann::json j =
      nlohmann::json::parse(read_file(testing::fixture_path("audio/logmel_reference.json")));
  return j;
}

// Float FFT and float accumulation against torchaudio in double precision: the log of a band
// value v carries a relative error of about 1e-7 * (frame peak / v). Every reference band is far
// above the floor (min_mel in the fixture); the largest error seen is 1.3e-5 (the power-2,
// pre-emphasis case, whose lowest band is 1e-4 of the peak), so 1e-4 on the log (0.01 % of the
// value) leaves margin yet catches any framing, window, filter or padding difference (a one-sample
// shift of the windows already moves values by > 1e-3).
constexpr double kLogTolerance = 1e-4;

TEST(LogMel, MatchesTorchaudioReferenceAtAllRatesMonoAndStereo) {
  const auto& cases = reference().at("cases");
  ASSERT_GE(cases.size(), 11u);
  int stereo_cases = 0;
  std::set<int> rates;
  for (const auto& c : cases) {
    const std::string name = c.at("name");
    SCOPED_TRACE(name);
    const AudioClip clip = read_audio(testing::fixture_path("audio/" + c.at("wav").get<std::string>()));
    ASSERT_EQ(clip.sample_rate, c.at("sample_rate").get<int>());
    ASSERT_EQ(clip.source_channels, c.at("channels").get<int>());
    ASSERT_EQ(clip.samples.size(), c.at("num_samples").get<size_t>());
    if (clip.source_channels == 2) ++stereo_cases;
    rates.insert(clip.sample_rate);

    const LogMelOptions options = util::options_from_json<LogMelOptions>(c.at("options"), "fixture");
    const LogMelExtractor extractor(options, clip.sample_rate);
    EXPECT_EQ(extractor.window_length(), c.at("window_length").get<int>());
    EXPECT_EQ(extractor.fft_size(), c.at("fft_size").get<int>());
    EXPECT_EQ(extractor.frame_center_sample(1), c.at("hop").get<long long>());
    ASSERT_GT(c.at("min_mel").get<double>(), 100 * options.log_floor) << "fixture must stay above the floor";

    const FeatureMatrix features = extractor.compute(clip.samples);
    const auto& expected = c.at("logmel");
    ASSERT_EQ(features.rows(), c.at("num_frames").get<long>());
    ASSERT_EQ(static_cast<size_t>(features.rows()), expected.size());
    ASSERT_EQ(features.cols(), options.num_bands);
    double max_error = 0.0;
    for (Eigen::Index i = 0; i < features.rows(); ++i) {
      for (Eigen::Index b = 0; b < features.cols(); ++b) {
        const double want = expected[i][b].get<double>();
        const double error = std::abs(features(i, b) - want);
        max_error = std::max(max_error, error);
        ASSERT_NEAR(features(i, b), want, kLogTolerance) << "frame " << i << " band " << b;
      }
    }
    std::cout << "[ logmel   ] " << name << ": max |log error| " << max_error << "\n";
  }
  EXPECT_GE(stereo_cases, 4);
  EXPECT_EQ(rates, (std::set<int>{16000, 22050, 44100, 48000}));
}

TEST(LogMel, FilterbankMatchesTorchaudioMelscaleFbanks) {
  const auto& fb = reference().at("filterbank_16k");
  const Eigen::MatrixXd ours = mel_filterbank_htk(fb.at("num_bins"), fb.at("low_hz"), fb.at("high_hz"),
                                                  fb.at("num_bands"), fb.at("sample_rate"));
  const auto& values = fb.at("values");
  ASSERT_EQ(ours.rows(), static_cast<Eigen::Index>(values.size()));
  ASSERT_EQ(ours.cols(), static_cast<Eigen::Index>(values[0].size()));
  for (Eigen::Index k = 0; k < ours.rows(); ++k) {
    for (Eigen::Index b = 0; b < ours.cols(); ++b) {
      ASSERT_NEAR(ours(k, b), values[k][b].get<double>(), 1e-9) << "bin " << k << " band " << b;
    }
  }
  // Every default band at 16 kHz gets at least one FFT bin.
  for (Eigen::Index b = 0; b < ours.cols(); ++b) EXPECT_GT(ours.col(b).maxCoeff(), 0.0) << b;
}

TEST(LogMel, HtkMelScale) {
  EXPECT_NEAR(hz_to_mel_htk(700.0), 2595.0 * std::log10(2.0), 1e-9);
  EXPECT_NEAR(hz_to_mel_htk(1000.0), 1127.0 * std::log(1.0 + 1000.0 / 700.0), 0.05);  // same scale
  for (double hz : {0.0, 20.0, 440.0, 8000.0, 22050.0}) EXPECT_NEAR(mel_to_hz_htk(hz_to_mel_htk(hz)), hz, 1e-9);
}

TEST(LogMel, FourSecondsGiveExactly200FramesAtEveryRate) {
  const LogMelOptions options;
  for (int rate : {8000, 11025, 16000, 22050, 44100, 48000, 96000}) {
    const LogMelExtractor extractor(options, rate);
    const size_t four_seconds = static_cast<size_t>(4 * rate);
    EXPECT_EQ(extractor.num_frames(four_seconds), 200u) << rate;
    EXPECT_EQ(extractor.num_frames(four_seconds - 1), 200u) << rate;  // centre 3.98 s still inside
    EXPECT_EQ(extractor.num_frames(four_seconds + 1), 201u) << rate;  // centre 4.00 s now inside
    EXPECT_EQ(extractor.num_frames(0), 0u);
    EXPECT_EQ(extractor.num_frames(1), 1u);
    const std::vector<float> x = make_test_signal(4.0, rate);
    ASSERT_EQ(x.size(), four_seconds);
    EXPECT_EQ(extractor.compute(x).rows(), 200) << rate;
  }
}

TEST(LogMel, FrameCountIsNumberOfCentresInsideTheSignal) {
  // Non-integer hop (11025 / 50 = 220.5 samples) and non-integer fps.
  for (auto [rate, fps] : {std::pair{11025, 50.0}, std::pair{16000, 59.94}, std::pair{44100, 30.0}}) {
    LogMelOptions options;
    options.fps = fps;
    const LogMelExtractor extractor(options, rate);
    for (size_t n : {1u, 2u, 219u, 220u, 221u, 441u, 442u, 10000u, 123457u}) {
      size_t expected = 0;
      while (static_cast<double>(expected) / fps < static_cast<double>(n) / rate - 1e-12) ++expected;
      EXPECT_EQ(extractor.num_frames(n), expected) << rate << " Hz, " << fps << " fps, n = " << n;
    }
    for (size_t i : {0u, 1u, 2u, 3u, 1000u}) {
      EXPECT_EQ(extractor.frame_center_sample(i), std::llround(i * rate / fps)) << i;
      EXPECT_EQ(extractor.frame_start_sample(i),
                extractor.frame_center_sample(i) - extractor.window_length() / 2);
    }
  }
}

TEST(LogMel, ImpulseLandsInTheFrameWhoseCentreIsNearest) {
  const int rate = 44100;  // W = 1103 (odd: the window's middle sample is the frame's centre)
  const LogMelExtractor extractor(LogMelOptions{}, rate);
  ASSERT_EQ(extractor.window_length(), 1103);
  const int hop = 882;
  const size_t n = static_cast<size_t>(rate);  // 1 s: frames 0..49
  const float floor_log = std::log(static_cast<float>(LogMelOptions{}.log_floor));
  auto covered = [&](long long at, Eigen::Index i) {
    const long long start = extractor.frame_start_sample(i);
    return at >= start && at < start + extractor.window_length();
  };
  for (long long at : {0LL, 1LL, 5LL * hop, 5LL * hop + 352, 5LL * hop + 530, 20LL * hop - 1,
                       49LL * hop + 300, 49LL * hop + 551}) {
    std::vector<float> x(n, 0.0f);
    x[at] = 1.0f;
    const FeatureMatrix f = extractor.compute(x);
    ASSERT_EQ(f.rows(), 50);
    Eigen::Index best = 0;
    f.rowwise().sum().maxCoeff(&best);
    const long long nearest = std::min(49LL, std::llround(static_cast<double>(at) / hop));
    EXPECT_EQ(best, nearest) << "impulse at sample " << at;
    // Frames whose window does not reach the impulse see only zeros: exactly the floor.
    for (Eigen::Index i = 0; i < f.rows(); ++i) {
      if (covered(at, i)) {
        EXPECT_GT(f.row(i).minCoeff(), floor_log) << "frame " << i << ", impulse at " << at;
      } else {
        EXPECT_EQ(f.row(i).maxCoeff(), floor_log) << "frame " << i << ", impulse at " << at;
      }
    }
  }
  // The tail after the last window (here samples 43770..44099, the last centre being 43218) is
  // seen by no frame: the next frame's centre would be at or after the end of the signal.
  std::vector<float> x(n, 0.0f);
  x[n - 1] = 1.0f;
  EXPECT_FALSE(covered(static_cast<long long>(n) - 1, 49));
  EXPECT_EQ(extractor.compute(x).maxCoeff(), floor_log);
}

TEST(LogMel, ToneLandsInTheBandWithTheNearestPeak) {
  const int rate = 16000;
  const LogMelExtractor extractor(LogMelOptions{}, rate);
  const double mel_low = hz_to_mel_htk(20.0), mel_high = hz_to_mel_htk(8000.0);
  const double step = (mel_high - mel_low) / 28.0;
  for (int band : {3, 10, 20, 25}) {
    const double hz = mel_to_hz_htk(mel_low + step * (band + 1));  // peak of this band
    std::vector<float> x(rate / 2);
    for (size_t i = 0; i < x.size(); ++i) x[i] = static_cast<float>(0.5 * std::sin(2 * M_PI * hz * i / rate));
    const FeatureMatrix f = extractor.compute(x);
    Eigen::Index best = 0;
    f.row(12).maxCoeff(&best);
    EXPECT_EQ(best, band) << hz << " Hz";
  }
}

TEST(LogMel, SilenceGivesTheFloorAndEmptySignalNoFrames) {
  LogMelOptions options;
  options.log_floor = 1e-6;
  const LogMelExtractor extractor(options, 16000);
  const FeatureMatrix f = extractor.compute(std::vector<float>(16000, 0.0f));
  ASSERT_EQ(f.rows(), 50);
  EXPECT_FLOAT_EQ(f.maxCoeff(), std::log(1e-6f));
  EXPECT_FLOAT_EQ(f.minCoeff(), std::log(1e-6f));
  EXPECT_EQ(extractor.compute(std::vector<float>{}).rows(), 0);
}

TEST(LogMel, ComputeIntoReusesTheMatrixAndMatchesCompute) {
  const LogMelExtractor extractor(LogMelOptions{}, 22050);
  const auto x = make_test_signal(0.7, 22050, 3);
  FeatureMatrix out(35, 27);
  const float* before = out.data();
  extractor.compute_into(x.data(), x.size(), out);
  EXPECT_EQ(out.data(), before) << "same shape must not reallocate";
  EXPECT_TRUE(out.isApprox(extractor.compute(x), 0.0f));
}

TEST(LogMel, ReflectPaddingNeedsEnoughSamples) {
  LogMelOptions options;
  options.padding = "reflect";
  const LogMelExtractor extractor(options, 16000);  // W = 400: reaches 200 samples before 0
  EXPECT_THROW(extractor.compute(std::vector<float>(150, 0.1f)), DataError);
  EXPECT_NO_THROW(extractor.compute(std::vector<float>(400, 0.1f)));
}

// Text of the DataError that `f` throws ("" and a test failure when it throws none).
template <typename F>
std::string data_error_of(F&& f) {
  return testing::error_of<DataError>(std::forward<F>(f));
}

TEST(LogMel, NonFiniteSampleInAWindowIsRejectedNamingTheSample) {
  for (const char* padding : {"zero", "reflect"}) {
    LogMelOptions options;
    options.padding = padding;
    const LogMelExtractor extractor(options, 16000);
    for (float bad : {std::numeric_limits<float>::quiet_NaN(), std::numeric_limits<float>::infinity(),
                      -std::numeric_limits<float>::infinity()}) {
      std::vector<float> x = make_test_signal(0.5, 16000);
      x[4000] = bad;  // t = 0.25 s; frames 12 ([3640, 4040)) and 13 contain it
      const std::string message = data_error_of([&] { extractor.compute(x); });
      EXPECT_NE(message.find("sample 4000 "), std::string::npos) << message;
      EXPECT_NE(message.find("frame 12"), std::string::npos) << message;
      EXPECT_NE(message.find(std::isnan(bad) ? "NaN" : "infinite"), std::string::npos) << message;
    }
  }
  // With pre-emphasis the NaN also reaches the next sample's difference: still named.
  LogMelOptions emphasis;
  emphasis.pre_emphasis = 0.97;
  std::vector<float> x = make_test_signal(0.5, 16000);
  x[0] = std::numeric_limits<float>::quiet_NaN();
  const std::string message = data_error_of([&] { LogMelExtractor(emphasis, 16000).compute(x); });
  EXPECT_NE(message.find("sample 0 "), std::string::npos) << message;
  EXPECT_NE(message.find("frame 0"), std::string::npos) << message;
}

TEST(LogMel, AbsurdAmplitudesAreRejectedNamingTheFrameAndLargeOnesStayExact) {
  const LogMelExtractor extractor(LogMelOptions{}, 16000);
  const std::vector<float> x = make_test_signal(0.5, 16000);
  const FeatureMatrix reference = extractor.compute(x);
  // Large but representable: log-mel of a * x is ln(a) + log-mel of x (magnitude spectrum), for
  // a power of two exactly up to the rounding of the log. 2^40 = 1.1e12.
  const float scale = std::ldexp(1.0f, 40);
  std::vector<float> loud(x);
  for (float& v : loud) v *= scale;
  const FeatureMatrix shifted = extractor.compute(loud);
  ASSERT_TRUE(shifted.allFinite());
  const float ln_scale = 40.0f * std::log(2.0f);
  for (Eigen::Index i = 0; i < reference.rows(); ++i) {
    for (Eigen::Index b = 0; b < reference.cols(); ++b) {
      if (reference(i, b) < std::log(static_cast<float>(LogMelOptions{}.log_floor)) + 1.0f) continue;  // at the floor, which does not scale
      ASSERT_NEAR(shifted(i, b), reference(i, b) + ln_scale, 1e-4 * std::abs(reference(i, b) + ln_scale))
          << "frame " << i << " band " << b;
    }
  }
  // 1e26 from t = 0.25 s on (a float WAV holding garbage): the first frame that reaches it is named.
  std::vector<float> garbage(x);
  for (std::size_t n = 4000; n < garbage.size(); ++n) garbage[n] = 1e26f;
  std::string message = data_error_of([&] { extractor.compute(garbage); });
  EXPECT_NE(message.find("log-mel frame 12 (t = 0.24 s)"), std::string::npos) << message;
  EXPECT_NE(message.find("overflows"), std::string::npos) << message;
  EXPECT_NE(message.find("1e+26"), std::string::npos) << message;
  // The float maximum with pre-emphasis: x[n] - k x[n-1] itself overflows.
  LogMelOptions emphasis;
  emphasis.pre_emphasis = 0.97;
  std::vector<float> extreme(8000);
  for (std::size_t n = 0; n < extreme.size(); ++n) {
    extreme[n] = (n % 2 ? 1.0f : -1.0f) * std::numeric_limits<float>::max();
  }
  message = data_error_of([&] { LogMelExtractor(emphasis, 16000).compute(extreme); });
  EXPECT_NE(message.find("log-mel frame 0 "), std::string::npos) << message;
}

TEST(LogMel, ClipOverloadNamesTheFile) {
  const LogMelExtractor extractor(LogMelOptions{}, 16000);
  AudioClip clip;
  clip.path = "/data/take07.wav";
  clip.sample_rate = 16000;
  clip.samples = make_test_signal(0.2, 16000);
  EXPECT_TRUE(extractor.compute(clip).isApprox(extractor.compute(clip.samples), 0.0f));
  clip.samples[100] = 1e30f;
  const std::string message = data_error_of([&] { extractor.compute(clip); });
  EXPECT_EQ(message.rfind("'/data/take07.wav': log-mel frame 0 ", 0), 0u) << message;
}

TEST(LogMel, ConcurrentExtractorsAgreeWithASingleThread) {
  const auto x = make_test_signal(1.0, 44100, 5);
  const FeatureMatrix expected = LogMelExtractor(LogMelOptions{}, 44100).compute(x);
  const LogMelExtractor shared(LogMelOptions{}, 44100);
  std::vector<FeatureMatrix> results(8);
  std::vector<std::thread> threads;
  for (int t = 0; t < 8; ++t) {
    threads.emplace_back([&, t] {
      if (t % 2 == 0) {
        results[t] = shared.compute(x);  // one extractor, many threads
      } else {
        results[t] = LogMelExtractor(LogMelOptions{}, 44100).compute(x);  // planning concurrently
      }
    });
  }
  for (auto& th : threads) th.join();
  for (int t = 0; t < 8; ++t) EXPECT_TRUE(results[t].isApprox(expected, 0.0f)) << "thread " << t;
}

TEST(LogMel, MovedExtractorStillWorks) {
  LogMelExtractor a(LogMelOptions{}, 16000);
  const auto x = make_test_signal(0.3, 16000);
  const FeatureMatrix expected = a.compute(x);
  LogMelExtractor b(std::move(a));
  EXPECT_TRUE(b.compute(x).isApprox(expected, 0.0f));
}

TEST(LogMel, HighHzIsClippedToNyquist) {
  const LogMelExtractor low_rate(LogMelOptions{}, 8000);
  EXPECT_DOUBLE_EQ(low_rate.high_hz(), 4000.0);
  const LogMelExtractor high_rate(LogMelOptions{}, 48000);
  EXPECT_DOUBLE_EQ(high_rate.high_hz(), 8000.0);
  // Nothing above the clipped edge: the filterbank's last non-zero bin is below 4 kHz.
  const Eigen::MatrixXf fb = low_rate.filterbank();
  EXPECT_EQ(fb.row(fb.rows() - 1).maxCoeff(), 0.0f);
}

TEST(LogMel, WindowIsSymmetricHamming) {
  const LogMelExtractor e(LogMelOptions{}, 16000);
  const auto& w = e.window();
  ASSERT_EQ(w.size(), 400u);
  EXPECT_NEAR(w.front(), 0.08, 1e-6);
  EXPECT_NEAR(w.back(), 0.08, 1e-6);
  for (size_t n = 0; n < w.size(); ++n) EXPECT_NEAR(w[n], w[w.size() - 1 - n], 1e-6);
  EXPECT_EQ(e.fft_size(), 512);
  EXPECT_EQ(e.num_bins(), 257);
}

// Expects ConfigError whose message names `key`.
template <typename F>
void expect_config_error(F f, const std::string& key) {
  try {
    f();
    ADD_FAILURE() << "no ConfigError for " << key;
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find(key), std::string::npos) << e.what();
  }
}

TEST(LogMelOptions, DefaultsAreThePapersAndValid) {
  const LogMelOptions o;
  EXPECT_EQ(o.num_bands, 27);
  EXPECT_EQ(o.fps, 50.0);
  EXPECT_EQ(o.frame_ms, 25.0);
  EXPECT_EQ(o.window, "hamming");
  EXPECT_EQ(o.fft_size, 0);
  EXPECT_EQ(o.power, 1.0);
  EXPECT_EQ(o.low_hz, 20.0);
  EXPECT_EQ(o.high_hz, 8000.0);
  EXPECT_EQ(o.pre_emphasis, 0.0);
  EXPECT_EQ(o.padding, "zero");
  EXPECT_NO_THROW(o.validate());
}

TEST(LogMelOptions, BadValuesNameTheirKey) {
  auto with = [](auto change) {
    LogMelOptions o;
    change(o);
    return o;
  };
  const std::vector<std::pair<LogMelOptions, std::string>> bad = {
      {with([](LogMelOptions& o) { o.num_bands = 0; }), "audio.num_bands"},
      {with([](LogMelOptions& o) { o.num_bands = 5000; }), "audio.num_bands"},
      {with([](LogMelOptions& o) { o.fps = 0; }), "audio.fps"},
      {with([](LogMelOptions& o) { o.fps = 1001; }), "audio.fps"},
      {with([](LogMelOptions& o) { o.fft_size = 1 << 21; }), "audio.fft_size"},
      {with([](LogMelOptions& o) { o.log_floor = 1; }), "audio.log_floor"},
      {with([](LogMelOptions& o) { o.fps = std::nan(""); }), "audio.fps"},
      {with([](LogMelOptions& o) { o.frame_ms = -25; }), "audio.frame_ms"},
      {with([](LogMelOptions& o) { o.window = "blackman"; }), "audio.window"},
      {with([](LogMelOptions& o) { o.fft_size = 1000; }), "audio.fft_size"},
      {with([](LogMelOptions& o) { o.power = 0; }), "audio.power"},
      {with([](LogMelOptions& o) { o.low_hz = -1; }), "audio.low_hz"},
      {with([](LogMelOptions& o) { o.high_hz = 10; }), "audio.high_hz"},
      {with([](LogMelOptions& o) { o.log_floor = 0; }), "audio.log_floor"},
      {with([](LogMelOptions& o) { o.pre_emphasis = 1.0; }), "audio.pre_emphasis"},
      {with([](LogMelOptions& o) { o.padding = "wrap"; }), "audio.padding"},
  };
  for (const auto& [options, key] : bad) {
    expect_config_error([&] { options.validate(); }, key);
    expect_config_error([&] { LogMelExtractor(options, 16000); }, key);
  }
}

TEST(LogMelOptions, RateDependentChecks) {
  LogMelOptions o;
  o.low_hz = 9000;
  o.high_hz = 12000;
  EXPECT_NO_THROW(LogMelExtractor(o, 44100));
  expect_config_error([&] { LogMelExtractor(o, 16000); }, "audio.low_hz");  // Nyquist 8 kHz
  LogMelOptions small_fft;
  small_fft.fft_size = 256;
  EXPECT_NO_THROW(LogMelExtractor(small_fft, 8000));  // W = 200
  expect_config_error([&] { LogMelExtractor(small_fft, 16000); }, "audio.fft_size");  // W = 400
  LogMelOptions tiny;
  tiny.frame_ms = 0.01;
  expect_config_error([&] { LogMelExtractor(tiny, 8000); }, "audio.frame_ms");
  EXPECT_THROW(LogMelExtractor(LogMelOptions{}, 0), ConfigError);
}

TEST(LogMelOptions, JsonRoundTripAndErrors) {
  LogMelOptions o;
  o.num_bands = 40;
  o.window = "hann";
  o.pre_emphasis = 0.97;
  const auto read = [](const nlohmann::json& j, const std::string& source = "test") {
    return util::options_from_json<LogMelOptions>(j, source);
  };
  const LogMelOptions back = read(o.to_json());
  EXPECT_EQ(back.to_json(), o.to_json());
  EXPECT_EQ(read(nlohmann::json::object()).to_json(), LogMelOptions{}.to_json());
  expect_config_error([&] { read({{"num_band", 27}}); }, "audio.num_band");
  expect_config_error([&] { read({{"num_bands", 27.5}}); }, "audio.num_bands");
  expect_config_error([&] { read({{"window", 3}}); }, "audio.window");
  expect_config_error([&] { read({{"fps", "fifty"}}); }, "audio.fps");
  expect_config_error([&] { read({{"num_bands", -2}}); }, "audio.num_bands");
  expect_config_error([&] { read({{"power", -1}}, "features"); }, "features");
  EXPECT_NO_THROW(read({{"power", 2}}));  // integers are numbers
  expect_config_error([&] { read(nlohmann::json::array()); }, "audio");
}

TEST(TestSignal, DeterministicAndBounded) {
  const auto a = make_test_signal(2.0, 22050, 7);
  const auto b = make_test_signal(2.0, 22050, 7);
  const auto c = make_test_signal(2.0, 22050, 8);
  ASSERT_EQ(a.size(), 44100u);
  EXPECT_EQ(a, b);
  EXPECT_NE(a, c);
  float peak = 0.0f;
  double energy = 0.0;
  for (float v : a) {
    peak = std::max(peak, std::abs(v));
    energy += v * v;
  }
  EXPECT_LT(peak, 1.0f);
  EXPECT_GT(energy / a.size(), 1e-3);
}

// Recorded speech (Debian alsa-utils, see tools/setup.sh): 68,545 samples at 48 kHz = 1.428 s,
// so frame centres 0, 0.02, ..., 1.42 s: 72 frames.
TEST(LogMel, RealSpeechFrontCenter) {
  const std::string path = "/usr/share/sounds/alsa/Front_Center.wav";
  if (!std::filesystem::exists(path)) {
    GTEST_SKIP() << path << " not present (Debian package alsa-utils, see tools/setup.sh)";
  }
  const AudioClip clip = read_audio(path);
  ASSERT_EQ(clip.samples.size(), 68545u);
  const LogMelExtractor extractor(LogMelOptions{}, clip.sample_rate);
  const FeatureMatrix f = extractor.compute(clip.samples);
  ASSERT_EQ(f.rows(), 72);
  ASSERT_EQ(f.cols(), 27);
  EXPECT_TRUE(f.allFinite());
  // Speech is loud in some frames and quiet in others: the loudest frame's mean log band should
  // exceed the quietest one's by a wide margin (a recording, not a constant signal).
  const Eigen::VectorXf frame_level = f.rowwise().mean();
  EXPECT_GT(frame_level.maxCoeff() - frame_level.minCoeff(), 3.0f);
  // The file has stretches of digital silence (exact zeros): exactly the frames whose window
  // holds only zeros sit at the floor in every band; all others are above it in every band.
  int silent_frames = 0;
  for (Eigen::Index i = 0; i < f.rows(); ++i) {
    bool all_zero = true;
    for (long long j = extractor.frame_start_sample(i);
         j < extractor.frame_start_sample(i) + extractor.window_length(); ++j) {
      if (j >= 0 && j < static_cast<long long>(clip.samples.size()) && clip.samples[j] != 0.0f) all_zero = false;
    }
    if (all_zero) {
      ++silent_frames;
      EXPECT_EQ(f.row(i).maxCoeff(), std::log(static_cast<float>(LogMelOptions{}.log_floor))) << "frame " << i;
    } else {
      EXPECT_GT(f.row(i).minCoeff(), std::log(static_cast<float>(LogMelOptions{}.log_floor))) << "frame " << i;
    }
  }
  EXPECT_LT(silent_frames, 36) << "mostly speech";
}

}  // namespace
}  // namespace gesturegru::audio
