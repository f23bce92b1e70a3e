// Broken input files, generated rather than committed: small valid BVH, C3D and WAV files and the
// ways they break in practice (cut short, bits flipped, braces missing, wrong counts, non-finite
// values, absurd sizes, offsets past the end). Each broken case says where the reader should
// report the problem, so tests check the message names the place and not only that it failed.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace gesturegru::testing::hostile {

struct BrokenFile {
  std::string name;   // what is wrong, for test messages ("missing '{' of Spine")
  std::string bytes;  // the whole file
  std::string place;  // text the reader's DataError must contain besides the path ("line 8", "byte 515")
};

// ---- BVH: Hips (6 channels) > Spine (3) > Head (3) > End Site, frame lines from line 24 on.
inline constexpr int kBvhChannels = 12;
inline constexpr int kBvhFirstFrameLine = 24;
std::string valid_bvh(int frames = 4);
std::vector<BrokenFile> broken_bvh();
// ROOT with `depth` nested JOINTs (the reader refuses more than 1000 levels instead of
// overflowing the stack).
std::string deeply_nested_bvh(int depth);

// ---- C3D: Intel float storage, parameter section at block 2 (byte 512, processor byte 515).
inline constexpr std::size_t kC3dProcessorByte = 515;
std::string valid_c3d(int frames = 4, int points = 2);
std::vector<BrokenFile> broken_c3d();
// Byte offset of the record of GROUP:NAME in the parameter section of an Intel file; throws
// std::runtime_error when absent (a test-setup error, not a reader error).
std::size_t c3d_parameter_record(const std::string& bytes, const std::string& group, const std::string& name);
// Offset of that parameter's first data byte.
std::size_t c3d_parameter_data(const std::string& bytes, const std::string& group, const std::string& name);

// ---- WAV (RIFF, little-endian), hand-assembled so every header field can be set.
struct WavFields {
  int channels = 1;
  int sample_rate = 16000;
  int bits = 16;                 // 16 (PCM) or 32 (IEEE float when format == 3)
  int format = 1;                // 1 = PCM, 3 = IEEE float
  long long data_size = -1;      // the data chunk's declared size; -1 = the real size
  long long riff_size = -1;      // the RIFF chunk's declared size; -1 = the real size
};
std::string wav_bytes(const std::vector<float>& interleaved, const WavFields& fields = {});
std::string valid_wav(int frames = 800, int sample_rate = 16000);
std::vector<BrokenFile> broken_wav();
// Float WAVs that read (every sample finite) but whose log-mel features cannot be computed:
// absurd amplitudes whose float spectrum overflows. `place` is the frame the extractor names.
std::vector<BrokenFile> unfeaturable_wav();

// ---- generic damage
std::string truncated(const std::string& bytes, std::size_t size);
// `flips` single-bit flips at positions drawn from `seed` (same seed, same damage).
std::string bit_flipped(const std::string& bytes, std::uint64_t seed, int flips);
// Replaces line `line` (1-based) of a text file.
std::string with_line(const std::string& text, int line, const std::string& replacement);
void write_bytes(const std::string& path, const std::string& bytes);

}  // namespace gesturegru::testing::hostile
