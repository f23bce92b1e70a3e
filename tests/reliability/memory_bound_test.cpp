// Memory bounded by the input: a small file whose header claims 10^9 frames (BVH Frames:, C3D
// frame range, WAV data size), 2.7e14 labels or a 10^10-float tensor is an error or reads what is
// really there; it never makes the reader allocate for the claim. Each case runs in a child
// process whose address space is limited to its current size + 512 MB (setrlimit RLIMIT_AS), so
// an allocation for the claim fails the child. Under AddressSanitizer, which reserves terabytes
// of shadow memory and so cannot run under RLIMIT_AS, the same cap is ASan's
// max_allocation_size_mb (set below for this test executable).
#include <gtest/gtest.h>
#include <sys/resource.h>
#include <unistd.h>

#include <fstream>
#include <functional>
#include <iostream>
#include <new>

#include <nlohmann/json.hpp>

#include "common/test_util.h"
#include "gesturegru/audio/audio_file.h"
#include "gesturegru/motion/bvh.h"
#include "gesturegru/motion/c3d.h"
#include "gesturegru/model/checkpoint.h"
#include "gesturegru/util/error.h"
#include "gesturegru/util/hash.h"
#include "hostile_files.h"

#if defined(__has_feature)
#if __has_feature(address_sanitizer)
#define GESTUREGRU_TEST_ASAN 1
#endif
#endif
#if defined(__SANITIZE_ADDRESS__)
#define GESTUREGRU_TEST_ASAN 1
#endif

#ifdef GESTUREGRU_TEST_ASAN
// An allocation above 512 MB fails (malloc returns null, operator new reports and aborts)
// instead of being served from the overcommitted address space.
extern "C" const char* __asan_default_options() { return "max_allocation_size_mb=512:allocator_may_return_null=1"; }
#endif

namespace gesturegru {
namespace {

using testing::TempDir;
namespace hostile = testing::hostile;

[[maybe_unused]] long long address_space_bytes() {
  std::ifstream statm("/proc/self/statm");
  long long pages = 0;
  statm >> pages;
  return pages * ::sysconf(_SC_PAGESIZE);
}

// In the child: the current address space + 512 MB (nothing under ASan, see above).
void limit_address_space() {
#ifndef GESTUREGRU_TEST_ASAN
  const rlim_t cap = static_cast<rlim_t>(address_space_bytes()) + (512ull << 20);
  const rlimit limit{cap, cap};
  ::setrlimit(RLIMIT_AS, &limit);
#endif
}

// Exit codes of the child.
constexpr int kRejected = 0;     // DataError
constexpr int kLoaded = 10;      // read without error (within the limit)
constexpr int kOutOfMemory = 3;  // std::bad_alloc / length_error: it tried to allocate for the claim
constexpr int kOther = 4;

// Runs `read` in a child under the memory cap and returns how it ended.
void expect_bounded(const std::function<void()>& read, int expected, const std::string& what) {
  GTEST_FLAG_SET(death_test_style, "threadsafe");
  auto child = [&] {
    limit_address_space();
    int code = kOther;
    try {
      read();
      code = kLoaded;
    } catch (const DataError&) {
      code = kRejected;
    } catch (const std::bad_alloc&) {
      code = kOutOfMemory;
    } catch (const std::length_error&) {
      code = kOutOfMemory;
    } catch (...) {
      code = kOther;
    }
    ::_exit(code);
  };
  EXPECT_EXIT(child(), ::testing::ExitedWithCode(expected), "") << what;
}

TEST(MemoryBound, BvhClaimingBillionsOfFrames) {
  for (const char* frames : {"1000000000", "2147483647", "9000000000000000000"}) {
    const std::string text = hostile::with_line(hostile::valid_bvh(3), 22, std::string("Frames: ") + frames);
    expect_bounded([&] { motion::parse_bvh(text, "huge.bvh"); }, kRejected, frames);
  }
  // No channels: nothing per frame, yet the count alone must not size anything.
  const std::string none = "HIERARCHY\nROOT A\n{\nOFFSET 0 0 0\nCHANNELS 0\n}\nMOTION\nFrames: 1000000000\nFrame Time: 0.1\n";
  expect_bounded([&] { motion::parse_bvh(none, "nochannels.bvh"); }, kRejected, "no channels");
}

TEST(MemoryBound, C3dFrameRangeFarBeyondTheData) {
  // Header: 65535 points, last frame 65535; TRIAL fields (Vicon's 32-bit frame numbers) claim
  // 2^31 frames. Only what the data section holds may be read.
  motion::c3d::File file = motion::c3d::parse_c3d(hostile::valid_c3d(3, 2), "seed.c3d");
  auto& trial = file.parameters.group("TRIAL");
  trial.set(motion::c3d::Parameter::make_int16("ACTUAL_START_FIELD", {1, 0}, true));
  trial.set(motion::c3d::Parameter::make_int16("ACTUAL_END_FIELD", {-1, 32767}, true));
  std::string bytes = motion::c3d::format_c3d(file);
  bytes[8] = static_cast<char>(0xff);  // last frame 65535 switches to the TRIAL fields
  bytes[9] = static_cast<char>(0xff);
  expect_bounded(
      [&] {
        std::cerr.setstate(std::ios::failbit);  // the reader's warning about the frame count
        const auto f = motion::c3d::parse_c3d(bytes, "trial.c3d");
        // The frames the data section holds (its 512-byte padding reads as frames too), no more.
        if (static_cast<std::size_t>(f.num_frames()) * 2 * 16 > bytes.size()) ::_exit(kOther);
      },
      kLoaded, "TRIAL frame range");
  std::string many_points = hostile::valid_c3d(3, 2);
  many_points[2] = static_cast<char>(0xff);
  many_points[3] = static_cast<char>(0xff);
  expect_bounded([&] { motion::c3d::parse_c3d(many_points, "points.c3d"); }, kRejected, "65535 points");
}

TEST(MemoryBound, C3dZeroLengthStringsWithHugeCount) {
  // EVENT:LABELS declared as 0-character strings x 255^6 entries holds no bytes, so the file is
  // tiny; the reader must not create 2.7e14 empty strings.
  motion::c3d::File file = motion::c3d::parse_c3d(hostile::valid_c3d(2, 2), "seed.c3d");
  motion::c3d::Parameter labels;
  labels.name = "LABELS";
  labels.type = motion::c3d::ParameterType::kChar;
  labels.dimensions = {0, 255, 255, 255, 255, 255, 255};
  // EVENT:LABELS, as POINT:LABELS is rewritten by the writer from the typed labels.
  auto& event = file.parameters.group("EVENT");
  event.set(motion::c3d::Parameter::make_int16("USED", {1}));
  event.set(motion::c3d::Parameter::make_float("TIMES", {0.0, 1.5}, true));
  event.set(labels);
  const std::string bytes = motion::c3d::format_c3d(file);
  // Either reading them as empty labels or refusing the file is fine; allocating is not.
  expect_bounded([&] {
    try {
      motion::c3d::parse_c3d(bytes, "labels.c3d");
    } catch (const DataError&) {
    }
  }, kLoaded, "zero-length labels");
}

TEST(MemoryBound, WavDataSizeOfAGigabyte) {
  TempDir dir;
  const std::string path = dir.file("huge.wav");
  hostile::WavFields w;
  w.data_size = 1000000000;
  w.riff_size = 1000000036;
  hostile::write_bytes(path, hostile::wav_bytes(std::vector<float>(500, 0.5f), w));
  expect_bounded(
      [&] {
        const auto clip = audio::read_audio(path);
        if (clip.samples.size() != 500) ::_exit(kOther);
      },
      kLoaded, "WAV data size 10^9");
  // Same claim in a float file with 8 channels (the frame count the header implies is smaller,
  // the per-frame buffer larger).
  w.format = 3;
  w.bits = 32;
  w.channels = 8;
  hostile::write_bytes(path, hostile::wav_bytes(std::vector<float>(800, 0.5f), w));
  expect_bounded([&] { audio::read_audio(path); }, kLoaded, "8-channel float WAV");
}

// A checkpoint file assembled by hand, with a valid checksum over whatever the header says.
std::string checkpoint_bytes(const nlohmann::json& header, const std::string& data) {
  std::string b(model::kCheckpointMagic, 8);
  auto put = [&](std::uint64_t v, int bytes) {
    for (int i = 0; i < bytes; ++i) b += static_cast<char>((v >> (8 * i)) & 0xff);
  };
  const std::string text = header.dump();
  put(model::kCheckpointVersion, 4);
  put(text.size(), 8);
  b += text;
  b += data;
  put(fnv1a64(b.data(), b.size()), 8);
  return b;
}

TEST(MemoryBound, CheckpointTensorTableClaimingTensOfGigabytes) {
  const std::string data(16, '\0');  // 4 floats
  for (const auto& shape : {nlohmann::json::array({100000, 100000}), nlohmann::json::array({2147483647, 2147483647}),
                            nlohmann::json::array({-1, -4})}) {
    nlohmann::json header = {{"tensors",
                              {{{"name", "param/w"},
                                {"shape", shape},
                                {"offset", 0},
                                {"count", shape[0].get<long long>() * shape[1].get<long long>()}}}}};
    const std::string bytes = checkpoint_bytes(header, data);
    expect_bounded([&] { model::decode_checkpoint(bytes, "huge.ckpt"); }, kRejected, shape.dump());
  }
  // Two entries whose byte counts add up past 2^64 to 20 bytes: the sum of the table must not
  // wrap around into a size the file seems to hold.
  {
    const std::uint64_t big = 2147483647ull * 2147483647ull;  // (2^31 - 1)^2 floats
    nlohmann::json header = {
        {"tensors",
         {{{"name", "param/a"}, {"shape", {2147483647, 2147483647}}, {"offset", 0}, {"count", big}},
          {{"name", "param/b"}, {"shape", {4, 1073741825}}, {"offset", 4 * big}, {"count", 4ull * 1073741825ull}}}}};
    const std::string bytes = checkpoint_bytes(header, std::string(20, '\0'));
    expect_bounded([&] { model::decode_checkpoint(bytes, "wrapped.ckpt"); }, kRejected, "wrapping tensor table");
  }
  // The honest version of the same file loads: the builder above is right.
  nlohmann::json header = {{"tensors", {{{"name", "param/w"}, {"shape", {2, 2}}, {"offset", 0}, {"count", 4}}}}};
  EXPECT_EQ(model::decode_checkpoint(checkpoint_bytes(header, data), "small.ckpt").tensors.at(0).values.size(), 4u);
}

}  // namespace
}  // namespace gesturegru
