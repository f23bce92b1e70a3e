#include "gesturegru/motion/c3d_header.h"

#include <cmath>

namespace gesturegru::motion::c3d {

Header Header::read(const ByteReader& in) {
  in.require(0, kBlockSize, "the 512-byte header");
  Header h;
  h.parameter_block = in.u8(kParameterBlockByte, "parameter block number");
  const int key = in.u8(kKeyByte, "C3D key byte");
  if (key != 0x50) in.fail(kKeyByte, "expected the C3D key 0x50 (80), found " + std::to_string(key));
  h.num_points = in.u16(kPointsByte, "number of points");
  h.analog_words_per_frame = in.u16(kAnalogWordsByte, "analog words per frame");
  h.first_frame = in.u16(kFirstFrameByte, "first frame");
  h.last_frame = in.u16(kLastFrameByte, "last frame");
  h.max_gap = in.u16(kMaxGapByte, "maximum interpolation gap");
  h.scale = in.f32(kScaleByte, "point scale");
  h.data_block = in.u16(kDataBlockByte, "data block number");
  h.analog_samples_per_frame = in.u16(kAnalogSamplesByte, "analog samples per frame");
  h.frame_rate = in.f32(kFrameRateByte, "frame rate");
  h.label_range_key = in.u16(kLabelRangeKeyByte, "label/range key");
  h.label_range_block = in.u16(kLabelRangeKeyByte + 2, "label/range block");
  h.four_char_key = in.u16(kFourCharKeyByte, "event label key");

  if (!std::isfinite(h.frame_rate) || h.frame_rate <= 0.0f) {
    in.fail(kFrameRateByte, "expected a positive frame rate, found " + std::to_string(h.frame_rate));
  }
  if (!std::isfinite(h.scale)) in.fail(kScaleByte, "expected a finite point scale");
  if (h.first_frame < 1) {
    in.fail(kFirstFrameByte, "expected a 1-based first frame (>= 1), found " + std::to_string(h.first_frame));
  }
  // last == first - 1 is an empty take; anything below is a corrupt frame range.
  if (h.frame_count() < 0) {
    in.fail(kLastFrameByte, "expected last frame >= first frame - 1 (first " + std::to_string(h.first_frame) +
                                "), found " + std::to_string(h.last_frame));
  }

  const int num_events = in.i16(kEventCountByte, "number of header events");
  if (num_events < 0 || num_events > kMaxEvents) {
    in.fail(kEventCountByte, "expected 0..18 header events, found " + std::to_string(num_events));
  }
  const std::size_t label_chars = h.four_char_key == kKey ? 4 : 2;
  for (int e = 0; e < num_events; ++e) {
    HeaderEvent event;
    event.time = in.f32(kEventTimesByte + 4 * e, "header event time");
    event.displayed = in.u8(kEventFlagsByte + e, "header event display flag") != 0;
    event.label = trim_padding(in.chars(kEventLabelsByte + label_chars * e, label_chars, "header event label"));
    if (!std::isfinite(event.time)) in.fail(kEventTimesByte + 4 * e, "expected a finite event time");
    h.events.push_back(std::move(event));
  }
  return h;
}

void Header::write(ByteWriter& out) const {
  const std::size_t start = out.size();
  out.u8(static_cast<std::uint8_t>(parameter_block));
  out.u8(0x50);
  out.u16(static_cast<std::uint16_t>(num_points));
  out.u16(static_cast<std::uint16_t>(analog_words_per_frame));
  out.u16(static_cast<std::uint16_t>(first_frame));
  out.u16(static_cast<std::uint16_t>(last_frame));
  out.u16(static_cast<std::uint16_t>(max_gap));
  out.f32(scale);
  out.u16(static_cast<std::uint16_t>(data_block));
  out.u16(static_cast<std::uint16_t>(analog_samples_per_frame));
  out.f32(frame_rate);
  while (out.size() - start < kLabelRangeKeyByte) out.u8(0);
  out.u16(static_cast<std::uint16_t>(label_range_key));
  out.u16(static_cast<std::uint16_t>(label_range_block));
  out.u16(kKey);  // 4-character event labels
  const int n = static_cast<int>(events.size() < std::size_t(kMaxEvents) ? events.size() : kMaxEvents);
  out.i16(static_cast<std::int16_t>(n));
  out.u16(0);
  for (int e = 0; e < kMaxEvents; ++e) out.f32(e < n ? events[e].time : 0.0f);
  for (int e = 0; e < kMaxEvents; ++e) out.u8(e < n && events[e].displayed ? 1 : 0);
  out.u16(0);
  for (int e = 0; e < kMaxEvents; ++e) {
    std::string label = e < n ? events[e].label.substr(0, 4) : std::string();
    label.resize(4, ' ');
    out.chars(label);
  }
  out.pad_to_block();
}

}  // namespace gesturegru::motion::c3d
