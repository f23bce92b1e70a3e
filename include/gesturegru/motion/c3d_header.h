// C3D header section (block 1, 512 bytes): counts, frame range, scale, rate, where the parameter
// and data sections start, and up to 18 header events. Words are 16-bit in the file's processor
// format; the word numbers in comments are the 1-based ones of the C3D manual.
#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include "gesturegru/motion/c3d_bytes.h"

namespace gesturegru::motion::c3d {

struct HeaderEvent {
  std::string label;     // 4 characters in the file, trailing spaces removed
  float time = 0.0f;     // seconds
  bool displayed = true;
};

class Header {
 public:
  // Byte offsets of fields, named in error messages and used by tests that corrupt them.
  static constexpr std::size_t kParameterBlockByte = 0;
  static constexpr std::size_t kKeyByte = 1;
  static constexpr std::size_t kPointsByte = 2;
  static constexpr std::size_t kAnalogWordsByte = 4;
  static constexpr std::size_t kFirstFrameByte = 6;
  static constexpr std::size_t kLastFrameByte = 8;
  static constexpr std::size_t kMaxGapByte = 10;
  static constexpr std::size_t kScaleByte = 12;
  static constexpr std::size_t kDataBlockByte = 16;
  static constexpr std::size_t kAnalogSamplesByte = 18;
  static constexpr std::size_t kFrameRateByte = 20;
  static constexpr std::size_t kLabelRangeKeyByte = 294;
  static constexpr std::size_t kFourCharKeyByte = 298;
  static constexpr std::size_t kEventCountByte = 300;
  static constexpr std::size_t kEventTimesByte = 304;
  static constexpr std::size_t kEventFlagsByte = 376;
  static constexpr std::size_t kEventLabelsByte = 396;
  static constexpr int kMaxEvents = 18;
  static constexpr int kKey = 12345;

  // Needs the processor already set on `in` (it lives in the parameter section).
  static Header read(const ByteReader& in);
  // Intel format, one 512-byte block.
  void write(ByteWriter& out) const;

  int parameter_block = 2;           // byte 1: 1-based block of the parameter section
  int num_points = 0;                // word 2
  int analog_words_per_frame = 0;    // word 3: analog channels x analog samples per point frame
  int first_frame = 1;               // word 4, 1-based
  int last_frame = 0;                // word 5, 1-based, inclusive (at most 65535)
  int max_gap = 0;                   // word 6: maximum interpolation gap, frames
  float scale = -1.0f;               // words 7-8: < 0 float storage, > 0 integer storage
  int data_block = 0;                // word 9: 1-based block of the data section
  int analog_samples_per_frame = 0;  // word 10
  float frame_rate = 0.0f;           // words 11-12, Hz
  int label_range_key = 0;           // word 148: 12345 when a label/range section exists
  int label_range_block = 0;         // word 149
  int four_char_key = kKey;          // word 150: 12345 when event labels have 4 characters
  std::vector<HeaderEvent> events;   // words 151-234

  // Frames the header announces (last - first + 1).
  long long frame_count() const { return static_cast<long long>(last_frame) - first_frame + 1; }
};

}  // namespace gesturegru::motion::c3d
