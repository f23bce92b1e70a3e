#include "gesturegru/audio/audio_file.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <string>
#include <vector>

#include "common/process.h"
#include "common/test_util.h"
#include "gesturegru/util/atomic_file.h"
#include "gesturegru/util/error.h"

namespace gesturegru::audio {
namespace {

std::vector<float> ramp_signal(size_t n, int seed = 0) {
  std::vector<float> x(n);
  for (size_t i = 0; i < n; ++i) {
    x[i] = static_cast<float>(0.8 * std::sin(0.01 * (i + 1) * (seed + 1) + 0.3 * seed) *
                              std::cos(0.0007 * i));
  }
  return x;
}

// What libsndfile stores in a 16-bit file for x (x * 32768, rounded, clipped to the int16
// range) and decodes again (q / 32768).
float pcm16_decoded(float x) {
  const long q = std::max(-32768L, std::min(32767L, std::lrint(x * 32768.0f)));
  return static_cast<float>(q) / 32768.0f;
}

void put_u32(std::string& s, uint32_t v) {
  for (int i = 0; i < 4; ++i) s.push_back(static_cast<char>((v >> (8 * i)) & 0xff));
}
void put_u16(std::string& s, uint16_t v) {
  s.push_back(static_cast<char>(v & 0xff));
  s.push_back(static_cast<char>(v >> 8));
}

// A WAV file byte by byte, so that the sizes in the header can be anything.
std::string wav_bytes(int format_tag, int channels, int sample_rate, int bits, const std::string& data,
                      uint32_t riff_size, uint32_t data_size) {
  std::string s = "RIFF";
  put_u32(s, riff_size);
  s += "WAVE";
  s += "fmt ";
  put_u32(s, 16);
  put_u16(s, static_cast<uint16_t>(format_tag));
  put_u16(s, static_cast<uint16_t>(channels));
  put_u32(s, static_cast<uint32_t>(sample_rate));
  put_u32(s, static_cast<uint32_t>(sample_rate * channels * bits / 8));
  put_u16(s, static_cast<uint16_t>(channels * bits / 8));
  put_u16(s, static_cast<uint16_t>(bits));
  s += "data";
  put_u32(s, data_size);
  s += data;
  return s;
}

std::string pcm16_data(const std::vector<int16_t>& v) {
  std::string s;
  for (int16_t x : v) put_u16(s, static_cast<uint16_t>(x));
  return s;
}

std::string float_data(const std::vector<float>& v) {
  std::string s;
  for (float x : v) {
    uint32_t bits;
    std::memcpy(&bits, &x, 4);
    put_u32(s, bits);
  }
  return s;
}

std::string plain_wav(int format_tag, int channels, int rate, int bits, const std::string& data) {
  return wav_bytes(format_tag, channels, rate, bits, data, static_cast<uint32_t>(36 + data.size()),
                   static_cast<uint32_t>(data.size()));
}

// Runs `f`, expects DataError, and checks that the message names `path` and contains `needle`.
template <typename F>
void expect_data_error(F f, const std::string& path, const std::string& needle) {
  try {
    f();
    ADD_FAILURE() << "no DataError for " << path;
  } catch (const DataError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find(path), std::string::npos) << msg;
    EXPECT_NE(msg.find(needle), std::string::npos) << "expected '" << needle << "' in: " << msg;
  }
}

TEST(AudioFile, Pcm16WavRoundTrip) {
  testing::TempDir dir;
  const auto path = dir.file("a.wav");
  const auto x = ramp_signal(1234);
  write_wav(path, x, 16000);
  const AudioClip clip = read_audio(path);
  EXPECT_EQ(clip.path, path);
  EXPECT_EQ(clip.sample_rate, 16000);
  EXPECT_EQ(clip.source_channels, 1);
  ASSERT_EQ(clip.samples.size(), x.size());
  for (size_t i = 0; i < x.size(); ++i) {
    ASSERT_FLOAT_EQ(clip.samples[i], pcm16_decoded(x[i])) << i;
  }
  EXPECT_NEAR(clip.duration_seconds(), 1234.0 / 16000.0, 1e-12);
  const AudioInfo info = probe_audio(path);
  EXPECT_EQ(info.sample_rate, 16000);
  EXPECT_EQ(info.channels, 1);
  EXPECT_EQ(info.frames, 1234);
  EXPECT_NE(info.format.find("WAV"), std::string::npos) << info.format;
  EXPECT_NE(info.format.find("16 bit"), std::string::npos) << info.format;
}

TEST(AudioFile, QuantisedSamplesAreWrittenAsTheyAre) {
  testing::TempDir dir;
  const auto path = dir.file("q.wav");
  const std::vector<std::int16_t> q = {0, 1, -1, 16384, -32768, 32767};
  write_audio_pcm16(path, q, 1, 8000, AudioEncoding::kWavPcm16);
  const AudioClip clip = read_audio(path);
  ASSERT_EQ(clip.samples.size(), q.size());
  for (size_t i = 0; i < q.size(); ++i) EXPECT_EQ(clip.samples[i], q[i] / 32768.0f) << i;
  // 16-bit samples into a float or lossy format would be converted, not written as they are.
  EXPECT_THROW(write_audio_pcm16(dir.file("f.wav"), q, 1, 8000, AudioEncoding::kWavFloat32), ConfigError);
  EXPECT_THROW(write_audio_pcm16(dir.file("o.ogg"), q, 1, 8000, AudioEncoding::kOggVorbis), ConfigError);
  EXPECT_FALSE(std::filesystem::exists(dir.file("f.wav")));
}

TEST(AudioFile, Pcm16ClipsInsteadOfWrapping) {
  testing::TempDir dir;
  const auto path = dir.file("loud.wav");
  write_wav(path, {1.5f, -1.5f, 0.5f}, 8000);
  const AudioClip clip = read_audio(path);
  ASSERT_EQ(clip.samples.size(), 3u);
  EXPECT_NEAR(clip.samples[0], 32767.0f / 32768.0f, 1e-7);
  EXPECT_NEAR(clip.samples[1], -1.0f, 1e-4);
  EXPECT_NEAR(clip.samples[2], 0.5f, 1e-4);
}

TEST(AudioFile, FloatWavKeepsValuesExactly) {
  testing::TempDir dir;
  const auto path = dir.file("f.wav");
  std::vector<float> x = ramp_signal(777, 3);
  x[10] = 1.75f;  // float files may exceed [-1, 1]; the reader must not scale or clip them
  write_wav(path, x, 44100, AudioEncoding::kWavFloat32);
  const AudioClip clip = read_audio(path);
  EXPECT_EQ(clip.sample_rate, 44100);
  ASSERT_EQ(clip.samples.size(), x.size());
  for (size_t i = 0; i < x.size(); ++i) ASSERT_EQ(clip.samples[i], x[i]) << i;
}

TEST(AudioFile, StereoAndMultichannelMixToTheMean) {
  testing::TempDir dir;
  for (int channels : {2, 3, 6}) {
    const auto path = dir.file("multi" + std::to_string(channels) + ".wav");
    const size_t frames = 500;
    std::vector<float> interleaved(frames * channels);
    for (size_t f = 0; f < frames; ++f) {
      for (int c = 0; c < channels; ++c) {
        interleaved[f * channels + c] = static_cast<float>(0.2 * (c + 1) * std::sin(0.05 * f * (c + 1)));
      }
    }
    write_audio(path, interleaved, channels, 22050, AudioEncoding::kWavFloat32);
    const AudioClip clip = read_audio(path);
    EXPECT_EQ(clip.source_channels, channels);
    EXPECT_EQ(clip.sample_rate, 22050);
    ASSERT_EQ(clip.samples.size(), frames);
    for (size_t f = 0; f < frames; ++f) {
      double mean = 0.0;
      for (int c = 0; c < channels; ++c) mean += interleaved[f * channels + c];
      mean /= channels;
      ASSERT_NEAR(clip.samples[f], mean, 1e-6) << "channels " << channels << " frame " << f;
    }
  }
}

TEST(AudioFile, MixdownNearTheFloatLimitStaysFinite) {
  // 3e38 in both channels: the float sum overflows, the mean does not.
  testing::TempDir dir;
  const auto path = dir.file("loud-stereo.wav");
  const float big = 3e38f;
  write_audio(path, {big, big, -big, -big, big, -big, 0.5f, 0.25f}, 2, 8000, AudioEncoding::kWavFloat32);
  const AudioClip clip = read_audio(path);
  ASSERT_EQ(clip.samples.size(), 4u);
  EXPECT_EQ(clip.samples[0], big);
  EXPECT_EQ(clip.samples[1], -big);
  EXPECT_EQ(clip.samples[2], 0.0f);
  EXPECT_EQ(clip.samples[3], 0.375f);
}

TEST(AudioFile, FlacAndAiffAreLossless16Bit) {
  testing::TempDir dir;
  const auto x = ramp_signal(3000, 2);
  std::vector<float> stereo(2 * x.size());
  for (size_t i = 0; i < x.size(); ++i) {
    stereo[2 * i] = x[i];
    stereo[2 * i + 1] = -0.5f * x[i];
  }
  for (auto [name, encoding] : {std::pair{"a.flac", AudioEncoding::kFlacPcm16},
                                std::pair{"a.aiff", AudioEncoding::kAiffPcm16}}) {
    const auto path = dir.file(name);
    write_audio(path, stereo, 2, 48000, encoding);
    const AudioClip clip = read_audio(path);
    EXPECT_EQ(clip.sample_rate, 48000) << name;
    EXPECT_EQ(clip.source_channels, 2) << name;
    ASSERT_EQ(clip.samples.size(), x.size()) << name;
    for (size_t i = 0; i < x.size(); ++i) {
      const float expected = 0.5f * (pcm16_decoded(stereo[2 * i]) + pcm16_decoded(stereo[2 * i + 1]));
      ASSERT_NEAR(clip.samples[i], expected, 1e-7) << name << " sample " << i;
    }
  }
  EXPECT_NE(probe_audio(dir.file("a.flac")).format.find("FLAC"), std::string::npos);
  EXPECT_NE(probe_audio(dir.file("a.aiff")).format.find("AIFF"), std::string::npos);
}

TEST(AudioFile, OggVorbisReadsBackCloseToTheOriginal) {
  testing::TempDir dir;
  const auto path = dir.file("a.ogg");
  const int rate = 22050;
  std::vector<float> x(rate / 2);  // 0.5 s of a 440 Hz tone
  for (size_t i = 0; i < x.size(); ++i) x[i] = static_cast<float>(0.5 * std::sin(2 * M_PI * 440.0 * i / rate));
  write_audio(path, x, 1, rate, AudioEncoding::kOggVorbis);
  EXPECT_NE(probe_audio(path).format.find("OGG"), std::string::npos) << probe_audio(path).format;
  const AudioClip clip = read_audio(path);
  EXPECT_EQ(clip.sample_rate, rate);
  EXPECT_EQ(clip.source_channels, 1);
  ASSERT_EQ(clip.samples.size(), x.size());
  // Lossy: compare energy of the difference with the signal's in the steady middle part.
  double signal = 0.0, error = 0.0;
  for (size_t i = 1000; i + 1000 < x.size(); ++i) {
    signal += x[i] * x[i];
    error += (clip.samples[i] - x[i]) * (clip.samples[i] - x[i]);
  }
  EXPECT_LT(error, 0.01 * signal) << "SNR too low for a plain tone";
}

// `espeak-ng --stdout` writes RIFF 0x7FFFF024 and data 0x7FFFF000 because it cannot seek back.
TEST(AudioFile, StreamingHeaderWithPlaceholderSizesReadsToEndOfFile) {
  testing::TempDir dir;
  std::vector<int16_t> pcm(2205);
  for (size_t i = 0; i < pcm.size(); ++i) pcm[i] = static_cast<int16_t>((i * 37) % 20000 - 10000);
  const auto path = dir.file("stream.wav");
  write_file_atomically(path, wav_bytes(1, 1, 22050, 16, pcm16_data(pcm), 0x7FFFF024u, 0x7FFFF000u));
  const AudioClip clip = read_audio(path);
  EXPECT_EQ(clip.sample_rate, 22050);
  EXPECT_EQ(clip.source_channels, 1);
  ASSERT_EQ(clip.samples.size(), pcm.size());
  for (size_t i = 0; i < pcm.size(); ++i) ASSERT_EQ(clip.samples[i], pcm[i] / 32768.0f) << i;
  EXPECT_EQ(probe_audio(path).frames, static_cast<long long>(pcm.size()));

  // Stereo, with an odd trailing byte (a cut-off last frame is dropped, not misread).
  std::string data = pcm16_data(pcm);  // 1102 full stereo frames + one left sample
  data.push_back('\x01');
  const auto path2 = dir.file("stream2.wav");
  write_file_atomically(path2, wav_bytes(1, 2, 22050, 16, data, 0x7FFFF024u, 0x7FFFF000u));
  const AudioClip stereo = read_audio(path2);
  EXPECT_EQ(stereo.source_channels, 2);
  ASSERT_EQ(stereo.samples.size(), pcm.size() / 2);
  for (size_t f = 0; f < stereo.samples.size(); ++f) {
    ASSERT_FLOAT_EQ(stereo.samples[f], 0.5f * (pcm[2 * f] + pcm[2 * f + 1]) / 32768.0f) << f;
  }
}

TEST(AudioFile, MissingFile) {
  testing::TempDir dir;
  const auto path = dir.file("nope.wav");
  expect_data_error([&] { read_audio(path); }, path, "not found");
  expect_data_error([&] { probe_audio(path); }, path, "not found");
  expect_data_error([&] { read_audio(dir.path().string()); }, dir.path().string(), "directory");
}

TEST(AudioFile, ZeroByteFile) {
  testing::TempDir dir;
  const auto path = dir.file("empty.wav");
  write_file_atomically(path, std::string());
  expect_data_error([&] { read_audio(path); }, path, "0 bytes");
}

TEST(AudioFile, ValidHeaderWithoutSamples) {
  testing::TempDir dir;
  const auto path = dir.file("nosamples.wav");
  write_file_atomically(path, plain_wav(1, 1, 16000, 16, ""));
  expect_data_error([&] { read_audio(path); }, path, "no samples");
}

TEST(AudioFile, TruncatedHeader) {
  testing::TempDir dir;
  const std::string full = plain_wav(1, 1, 16000, 16, pcm16_data({1, 2, 3, 4}));
  for (size_t cut : {4u, 12u, 30u, 40u}) {
    const auto path = dir.file("cut" + std::to_string(cut) + ".wav");
    write_file_atomically(path, full.substr(0, cut));
    expect_data_error([&] { read_audio(path); }, path, "not a readable audio file");
  }
}

TEST(AudioFile, GarbageBytes) {
  testing::TempDir dir;
  std::string junk;
  uint32_t state = 7;
  for (int i = 0; i < 4096; ++i) {
    state = state * 1664525u + 1013904223u;
    junk.push_back(static_cast<char>(state >> 24));
  }
  const auto path = dir.file("junk.wav");
  write_file_atomically(path, junk);
  expect_data_error([&] { read_audio(path); }, path, "not a readable audio file");
  const auto text = dir.file("notes.wav");
  write_file_atomically(text, std::string("this is a text file, not a sound\n"));
  expect_data_error([&] { read_audio(text); }, text, "not a readable audio file");
}

TEST(AudioFile, NanAndInfinitySamplesInFloatWav) {
  testing::TempDir dir;
  std::vector<float> v(2 * 100, 0.25f);  // stereo
  v[2 * 41 + 1] = std::numeric_limits<float>::quiet_NaN();
  const auto path = dir.file("nan.wav");
  write_file_atomically(path, plain_wav(3, 2, 8000, 32, float_data(v)));
  expect_data_error([&] { read_audio(path); }, path, "frame 41, channel 1");
  expect_data_error([&] { read_audio(path); }, path, "NaN");

  v[2 * 41 + 1] = 0.0f;
  v[2 * 7] = -std::numeric_limits<float>::infinity();
  const auto path2 = dir.file("inf.wav");
  write_file_atomically(path2, plain_wav(3, 2, 8000, 32, float_data(v)));
  expect_data_error([&] { read_audio(path2); }, path2, "frame 7, channel 0");
  expect_data_error([&] { read_audio(path2); }, path2, "infinite");
}

TEST(AudioFile, WriterRejectsBadArgumentsAndLeavesNoFile) {
  testing::TempDir dir;
  const auto path = dir.file("bad.wav");
  EXPECT_THROW(write_audio(path, {0.f, 0.f, 0.f}, 2, 16000, AudioEncoding::kWavPcm16), ConfigError);
  EXPECT_THROW(write_audio(path, {0.f}, 0, 16000, AudioEncoding::kWavPcm16), ConfigError);
  EXPECT_THROW(write_audio(path, {0.f}, 1, 0, AudioEncoding::kWavPcm16), ConfigError);
  EXPECT_THROW(write_wav(path, {0.f}, 16000, AudioEncoding::kFlacPcm16), ConfigError);
  EXPECT_FALSE(std::filesystem::exists(path));
  const auto unwritable = dir.file("no/such/folder/x.wav");
  EXPECT_THROW(write_wav(unwritable, {0.f, 0.1f}, 16000), RuntimeFailure);
  EXPECT_EQ(std::distance(std::filesystem::directory_iterator(dir.path()),
                          std::filesystem::directory_iterator()),
            0);
}

// Real recorded speech from Debian's alsa-utils (listed in tools/setup.sh); numbers from
// /work/shared/realdata/MANIFEST.md ("Speech WAV"). Skipped, visibly, where the package is absent.
TEST(AudioFile, AlsaSpeechFiles) {
  const std::string folder = "/usr/share/sounds/alsa";
  if (!std::filesystem::exists(folder + "/Front_Center.wav")) {
    GTEST_SKIP() << folder << "/*.wav not present (Debian package alsa-utils, see tools/setup.sh)";
  }
  const AudioClip clip = read_audio(folder + "/Front_Center.wav");
  EXPECT_EQ(clip.sample_rate, 48000);
  EXPECT_EQ(clip.source_channels, 1);
  EXPECT_EQ(clip.samples.size(), 68545u);
  EXPECT_NE(probe_audio(folder + "/Front_Center.wav").format.find("16 bit"), std::string::npos);
  int files = 0;
  for (const char* name : {"Front_Center", "Front_Left", "Front_Right", "Noise", "Rear_Center",
                           "Rear_Left", "Rear_Right", "Side_Left", "Side_Right"}) {
    const AudioClip c = read_audio(folder + "/" + name + ".wav");
    EXPECT_EQ(c.sample_rate, 48000) << name;
    EXPECT_EQ(c.source_channels, 1) << name;
    EXPECT_GE(c.duration_seconds(), 1.30) << name;
    EXPECT_LE(c.duration_seconds(), 1.54) << name;
    double energy = 0.0;
    for (float v : c.samples) energy += v * v;
    EXPECT_GT(energy / c.samples.size(), 1e-5) << name << " should not be near-silent";
    ++files;
  }
  EXPECT_EQ(files, 9);
}

uint32_t le32_at(const std::string& bytes, size_t offset) {
  uint32_t v = 0;
  for (int i = 3; i >= 0; --i) v = (v << 8) | static_cast<unsigned char>(bytes.at(offset + i));
  return v;
}

// The real streaming header: `espeak-ng --stdout` (Debian package espeak-ng, listed in
// tools/setup.sh) against `espeak-ng -w`, which seeks back and writes the true sizes.
TEST(AudioFile, EspeakStdoutStreamingHeader) {
  if (!testing::have_program("espeak-ng")) {
    GTEST_SKIP() << "espeak-ng not installed (Debian package espeak-ng, see tools/setup.sh)";
  }
  testing::TempDir dir;
  const std::string text = "Speech drives the gestures. Four seconds of context.";
  const auto streamed = dir.file("stdout.wav");
  const auto seeked = dir.file("w.wav");
  ASSERT_EQ(testing::run_process({"/usr/bin/env", "espeak-ng", "--stdout", text}, streamed, "/dev/null").exit_code, 0);
  ASSERT_EQ(testing::run_process({"/usr/bin/env", "espeak-ng", "-w", seeked, text}, "/dev/null").exit_code, 0);
  const std::string bytes = read_file(streamed);
  ASSERT_GT(bytes.size(), 44u);
  EXPECT_EQ(le32_at(bytes, 4), 0x7FFFF024u) << "RIFF size placeholder";
  EXPECT_EQ(le32_at(bytes, 40), 0x7FFFF000u) << "data size placeholder";
  const AudioClip a = read_audio(streamed);
  const AudioClip b = read_audio(seeked);
  EXPECT_EQ(a.sample_rate, 22050);
  EXPECT_EQ(a.source_channels, 1);
  EXPECT_EQ(a.samples.size(), (bytes.size() - 44) / 2);
  EXPECT_GT(a.duration_seconds(), 1.0);
  EXPECT_EQ(a.samples, b.samples);
}

}  // namespace
}  // namespace gesturegru::audio
