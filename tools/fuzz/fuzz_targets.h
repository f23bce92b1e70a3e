// The bodies of the libFuzzer targets (tools/fuzz/fuzz_*.cpp), shared with the regression test
// (tests/reliability/fuzz_regressions_test.cpp) that replays every saved crash input and seed.
// An input is either accepted or rejected with the toolkit's own error kinds; anything else (a
// FuzzFinding, another exception, a sanitizer report, a crash) is a finding.
#pragma once

#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <stdexcept>
#include <string>
#include <string_view>

#include "gesturegru/audio/audio_file.h"
#include "gesturegru/audio/logmel.h"
#include "gesturegru/motion/bvh.h"
#include "gesturegru/motion/c3d.h"
#include "gesturegru/model/checkpoint.h"
#include "gesturegru/config/config.h"
#include "gesturegru/model/trained_model.h"
#include "gesturegru/util/error.h"
#include "gesturegru/util/hash.h"

namespace gesturegru::fuzz {

// An invariant the code under test broke (an accepted file that does not survive a round trip,
// ...). Uncaught in the fuzzer, so libFuzzer records the input.
class FuzzFinding : public std::logic_error {
 public:
  using std::logic_error::logic_error;
};

// True when `f` ran, false when it threw E: the toolkit rejected the input.
template <class E = DataError, class F>
bool accepted(F&& f) {
  try {
    f();
    return true;
  } catch (const E&) {
    return false;
  }
}

inline std::string_view as_text(const std::uint8_t* data, std::size_t size) {
  return {reinterpret_cast<const char*>(data), size};
}

// A per-process scratch file for readers that take a path: /dev/shm (memory, not disk) or
// $GESTUREGRU_FUZZ_TMP.
inline std::string scratch_path(const char* suffix) {
  const char* dir = std::getenv("GESTUREGRU_FUZZ_TMP");
  return std::string(dir && *dir ? dir : "/dev/shm") + "/gesturegru-fuzz-" + std::to_string(::getpid()) + suffix;
}

inline void write_scratch(const std::string& path, std::string_view bytes) {
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (!f) throw std::runtime_error("cannot write scratch file " + path);
  const bool ok = bytes.empty() || std::fwrite(bytes.data(), 1, bytes.size(), f) == bytes.size();
  std::fclose(f);
  if (!ok) throw std::runtime_error("cannot write scratch file " + path);
}

// BVH text -> parse_bvh. Accepted files must survive format_bvh -> parse_bvh with identical
// skeleton size and values (the writer promises an exact round trip).
inline void run_bvh(const std::uint8_t* data, std::size_t size) {
  motion::BvhMotion m;
  if (!accepted([&] { m = motion::parse_bvh(as_text(data, size), "fuzz.bvh"); })) return;
  if (m.frames.size() > 100000) return;  // round trips of big inputs only slow the search
  motion::BvhMotion again;
  try {
    again = motion::parse_bvh(motion::format_bvh(m), "fuzz-roundtrip.bvh");
  } catch (const DataError& e) {
    throw FuzzFinding(std::string("written BVH does not read back: ") + e.what());
  }
  if (again.skeleton.joints.size() != m.skeleton.joints.size() || again.frames.rows() != m.frames.rows() ||
      again.frames.cols() != m.frames.cols() || !(again.frames.array() == m.frames.array()).all() ||
      again.frame_time != m.frame_time) {
    throw FuzzFinding("BVH round trip changed the motion");
  }
}

// C3D bytes -> parse_c3d. Accepted files are written back with format_c3d (which may refuse
// with DataError, e.g. a 128-character name) and must then read again with the same counts.
inline void run_c3d(const std::uint8_t* data, std::size_t size) {
  motion::c3d::File file;
  if (!accepted([&] { file = motion::c3d::parse_c3d(as_text(data, size), "fuzz.c3d"); })) return;
  if (static_cast<long long>(file.num_frames()) * (file.num_points() + 1) > 200000) return;
  std::string bytes;
  if (!accepted([&] { bytes = motion::c3d::format_c3d(file); })) return;
  try {
    const motion::c3d::File again = motion::c3d::parse_c3d(bytes, "fuzz-roundtrip.c3d");
    if (again.num_frames() != file.num_frames() || again.num_points() != file.num_points()) {
      throw FuzzFinding("C3D round trip changed the frame or point count");
    }
  } catch (const DataError& e) {
    throw FuzzFinding(std::string("written C3D does not read back: ") + e.what());
  }
}

// Sound-file bytes (through a scratch file: the readers take paths) -> probe_audio, read_audio
// and, for clips of a sane length, log-mel features (finite, or DataError for absurd
// amplitudes). ConfigError is an accepted outcome of the extractor (a sample rate too low for a
// 25 ms window of 2 samples).
inline void run_audio(const std::uint8_t* data, std::size_t size) {
  const std::string path = scratch_path(".wav");
  write_scratch(path, as_text(data, size));
  try {
    (void)audio::probe_audio(path);
    const audio::AudioClip clip = audio::read_audio(path);
    if (clip.samples.size() > 200000 || clip.sample_rate > 400000) return;
    audio::LogMelExtractor extractor(audio::LogMelOptions{}, clip.sample_rate);
    const audio::FeatureMatrix features = extractor.compute(clip.samples);
    if (static_cast<std::size_t>(features.rows()) != extractor.num_frames(clip.samples.size())) {
      throw FuzzFinding("log-mel frame count differs from num_frames()");
    }
    // Float files may hold any finite value; a frame whose float spectrum overflows (about 1e16
    // and more) is a DataError, so whatever compute() returns is finite.
    if (!features.allFinite()) throw FuzzFinding("non-finite log-mel feature returned");
  } catch (const DataError&) {
  } catch (const ConfigError&) {
  }
}

// JSON config text (through a scratch file, as --config reads it) -> ConfigLayers::add_file and
// resolve(). Only ConfigError may come out; a config that resolves must survive
// config_to_json -> config_from_json unchanged.
inline void run_config(const std::uint8_t* data, std::size_t size) {
  const std::string path = scratch_path(".json");
  write_scratch(path, as_text(data, size));
  config::Config config;
  config::ConfigLayers layers;
  if (!accepted<ConfigError>([&] { layers.add_file(path); config = layers.resolve(); })) return;
  const nlohmann::json j = config::config_to_json(config);
  try {
    if (config::config_to_json(config::config_from_json(j, "fuzz-roundtrip")) != j) {
      throw FuzzFinding("config JSON round trip changed a value");
    }
  } catch (const ConfigError& e) {
    throw FuzzFinding(std::string("resolved config does not read back: ") + e.what());
  }
}

// Checkpoint bytes -> decode_checkpoint and (through a scratch file) load_trained_model. When
// the first input byte is odd the trailing FNV-1a checksum is recomputed over the rest, so that
// mutations reach the header and tensor-table checks instead of all stopping at the checksum.
inline void run_checkpoint(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return;
  std::string bytes(reinterpret_cast<const char*>(data) + 1, size - 1);
  if ((data[0] & 1) != 0 && bytes.size() >= 8) {
    const std::uint64_t sum = fnv1a64(bytes.data(), bytes.size() - 8);
    for (int i = 0; i < 8; ++i) bytes[bytes.size() - 8 + i] = static_cast<char>((sum >> (8 * i)) & 0xff);
  }
  if (!accepted([&] { (void)model::decode_checkpoint(bytes, "fuzz.ckpt"); })) return;
  const std::string path = scratch_path(".ckpt");
  write_scratch(path, bytes);
  accepted([&] { (void)model::load_trained_model(path); });
}

}  // namespace gesturegru::fuzz

// A target's file defines GESTUREGRU_FUZZ_TARGET (run_bvh, ...) before including this header: the
// one libFuzzer entry point calls it.
#ifdef GESTUREGRU_FUZZ_TARGET
extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  gesturegru::fuzz::GESTUREGRU_FUZZ_TARGET(data, size);
  return 0;
}
#endif
