// Byte-level access to a C3D file: the three processor formats (Intel, DEC, MIPS/SGI) and checked
// reads that throw DataError naming the file, the byte offset and what was expected there.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

namespace gesturegru::motion::c3d {

// Byte 4 of the parameter section. The value sets the byte order of every 16-bit word and the
// float encoding of the whole file (header included).
enum class Processor : std::uint8_t {
  kIntel = 84,  // little-endian words, IEEE floats
  kDec = 85,    // little-endian words, VAX F-floating floats
  kMips = 86,   // big-endian words, IEEE floats (MIPS/SGI)
};

// Decoders of one 4-byte float in each encoding (exposed for tests).
float decode_ieee_le(const unsigned char* p);
float decode_ieee_be(const unsigned char* p);
// VAX F-floating: the two 16-bit words are swapped relative to IEEE little-endian and the
// exponent is biased by one more (x4), so swap words, read as IEEE, divide by 4.
float decode_vax_f(const unsigned char* p);

// Read-only view of the whole file with bounds-checked reads. Every read names what it expected
// so that a truncated or corrupted file reports "<path>: byte <offset>: expected <what>".
class ByteReader {
 public:
  ByteReader(std::string_view bytes, std::string path);

  std::size_t size() const { return bytes_.size(); }
  const std::string& path() const { return path_; }
  void set_processor(Processor p) { processor_ = p; }

  // Throws unless [offset, offset + count) lies inside the file.
  void require(std::size_t offset, std::size_t count, const std::string& what) const;
  [[noreturn]] void fail(std::size_t offset, const std::string& message) const;

  std::uint8_t u8(std::size_t offset, const std::string& what) const;
  std::int8_t i8(std::size_t offset, const std::string& what) const;
  // 16-bit words and floats in the file's processor format.
  std::int16_t i16(std::size_t offset, const std::string& what) const;
  std::uint16_t u16(std::size_t offset, const std::string& what) const;
  float f32(std::size_t offset, const std::string& what) const;
  std::string chars(std::size_t offset, std::size_t count, const std::string& what) const;

  // Unchecked decoders for bulk data whose range the caller has already required.
  std::int16_t i16_at(std::size_t offset) const;
  float f32_at(std::size_t offset) const;

 private:
  std::string_view bytes_;
  std::string path_;
  Processor processor_ = Processor::kIntel;
};

// Appends Intel-format values (the only format the writer produces).
class ByteWriter {
 public:
  void u8(std::uint8_t v) { out_.push_back(static_cast<char>(v)); }
  void i8(std::int8_t v) { out_.push_back(static_cast<char>(v)); }
  void i16(std::int16_t v);
  void u16(std::uint16_t v) { i16(static_cast<std::int16_t>(v)); }
  void f32(float v);
  void chars(std::string_view s) { out_.append(s.data(), s.size()); }
  // Pads with zeros to the next multiple of 512 (C3D blocks).
  void pad_to_block();
  // Overwrites a 16-bit word written earlier (record offsets, DATA_START).
  void patch_i16(std::size_t offset, std::int16_t v);
  void patch_u8(std::size_t offset, std::uint8_t v) { out_[offset] = static_cast<char>(v); }
  std::size_t size() const { return out_.size(); }
  std::string& bytes() { return out_; }

 private:
  std::string out_;
};

constexpr std::size_t kBlockSize = 512;

// `s` without the trailing spaces and NULs that pad C3D strings.
inline std::string trim_padding(std::string s) {
  while (!s.empty() && (s.back() == ' ' || s.back() == '\0')) s.pop_back();
  return s;
}

}  // namespace gesturegru::motion::c3d
