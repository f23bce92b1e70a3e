#include "gesturegru/motion/c3d_bytes.h"

#include <cstring>

#include "gesturegru/util/error.h"

namespace gesturegru::motion::c3d {

float decode_ieee_le(const unsigned char* p) {
  const std::uint32_t bits = std::uint32_t(p[0]) | (std::uint32_t(p[1]) << 8) | (std::uint32_t(p[2]) << 16) |
                             (std::uint32_t(p[3]) << 24);
  float f;
  std::memcpy(&f, &bits, 4);
  return f;
}

float decode_ieee_be(const unsigned char* p) {
  const unsigned char le[4] = {p[3], p[2], p[1], p[0]};
  return decode_ieee_le(le);
}

float decode_vax_f(const unsigned char* p) {
  // File bytes b0 b1 b2 b3 hold word1 = (b1 b0) with sign, exponent and high fraction, then
  // word2 = (b3 b2); IEEE little-endian wants the high word last.
  const unsigned char le[4] = {p[2], p[3], p[0], p[1]};
  return decode_ieee_le(le) / 4.0f;
}

ByteReader::ByteReader(std::string_view bytes, std::string path) : bytes_(bytes), path_(std::move(path)) {}

void ByteReader::fail(std::size_t offset, const std::string& message) const {
  throw DataError("'" + path_ + "': byte " + std::to_string(offset) + ": " + message);
}

void ByteReader::require(std::size_t offset, std::size_t count, const std::string& what) const {
  if (offset > bytes_.size() || count > bytes_.size() - offset) {
    fail(offset, "expected " + what + " (" + std::to_string(count) + " bytes) but the file ends at byte " +
                     std::to_string(bytes_.size()));
  }
}

std::uint8_t ByteReader::u8(std::size_t offset, const std::string& what) const {
  require(offset, 1, what);
  return static_cast<std::uint8_t>(bytes_[offset]);
}

std::int8_t ByteReader::i8(std::size_t offset, const std::string& what) const {
  return static_cast<std::int8_t>(u8(offset, what));
}

std::int16_t ByteReader::i16_at(std::size_t offset) const {
  const auto* p = reinterpret_cast<const unsigned char*>(bytes_.data() + offset);
  const std::uint16_t v = processor_ == Processor::kMips ? std::uint16_t((p[0] << 8) | p[1])
                                                         : std::uint16_t(p[0] | (p[1] << 8));
  return static_cast<std::int16_t>(v);
}

float ByteReader::f32_at(std::size_t offset) const {
  const auto* p = reinterpret_cast<const unsigned char*>(bytes_.data() + offset);
  switch (processor_) {
    case Processor::kDec: return decode_vax_f(p);
    case Processor::kMips: return decode_ieee_be(p);
    case Processor::kIntel: break;
  }
  return decode_ieee_le(p);
}

std::int16_t ByteReader::i16(std::size_t offset, const std::string& what) const {
  require(offset, 2, what);
  return i16_at(offset);
}

std::uint16_t ByteReader::u16(std::size_t offset, const std::string& what) const {
  return static_cast<std::uint16_t>(i16(offset, what));
}

float ByteReader::f32(std::size_t offset, const std::string& what) const {
  require(offset, 4, what);
  return f32_at(offset);
}

std::string ByteReader::chars(std::size_t offset, std::size_t count, const std::string& what) const {
  require(offset, count, what);
  return std::string(bytes_.substr(offset, count));
}

void ByteWriter::i16(std::int16_t v) {
  const auto u = static_cast<std::uint16_t>(v);
  out_.push_back(static_cast<char>(u & 0xff));
  out_.push_back(static_cast<char>(u >> 8));
}

void ByteWriter::f32(float v) {
  std::uint32_t bits;
  std::memcpy(&bits, &v, 4);
  for (int i = 0; i < 4; ++i) out_.push_back(static_cast<char>((bits >> (8 * i)) & 0xff));
}

void ByteWriter::pad_to_block() {
  const std::size_t rest = out_.size() % kBlockSize;
  if (rest) out_.append(kBlockSize - rest, '\0');
}

void ByteWriter::patch_i16(std::size_t offset, std::int16_t v) {
  const auto u = static_cast<std::uint16_t>(v);
  out_[offset] = static_cast<char>(u & 0xff);
  out_[offset + 1] = static_cast<char>(u >> 8);
}

}  // namespace gesturegru::motion::c3d
