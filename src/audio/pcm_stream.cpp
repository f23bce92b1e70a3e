#include "gesturegru/audio/pcm_stream.h"

#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstring>
#include <iterator>

#include "gesturegru/audio/audio_file.h"
#include "gesturegru/util/error.h"

namespace gesturegru::audio {

namespace {

// WAV data sizes from here on are taken as "unknown length" placeholders (espeak-ng writes
// 0x7FFFF000, as does sox 14.4; 0xFFFFFFFF is treated alike); a 2 GB speech WAV is not streamed.
constexpr std::uint32_t kPlaceholderSize = 0x7FFF0000u;
// A header longer than this (fmt + LIST/INFO chunks before "data") is refused rather than buffered.
constexpr std::size_t kMaxHeaderBytes = 1 << 20;

std::uint32_t le32(const unsigned char* p) {
  return static_cast<std::uint32_t>(p[0]) | static_cast<std::uint32_t>(p[1]) << 8 |
         static_cast<std::uint32_t>(p[2]) << 16 | static_cast<std::uint32_t>(p[3]) << 24;
}
std::uint16_t le16(const unsigned char* p) {
  return static_cast<std::uint16_t>(p[0] | p[1] << 8);
}

int sample_bytes(PcmEncoding e) {
  constexpr int kBytes[] = {1, 2, 3, 4, 4, 8};  // in PcmEncoding order
  static_assert(std::size(kBytes) == static_cast<std::size_t>(PcmEncoding::kF64le) + 1, "one size per encoding");
  return kBytes[static_cast<int>(e)];
}

// One sample as libsndfile returns it with SFC_SET_NORM_FLOAT: integers times 2^-(bits-1) (exact
// powers of two, so the product is the correctly rounded quotient), floats as stored.
float decode_sample(PcmEncoding e, const unsigned char* p) {
  switch (e) {
    case PcmEncoding::kU8: return static_cast<float>(static_cast<int>(p[0]) - 128) * (1.0f / 128.0f);
    case PcmEncoding::kS16le: return static_cast<float>(static_cast<std::int16_t>(le16(p))) * (1.0f / 32768.0f);
    case PcmEncoding::kS24le: {
      const std::int32_t v = static_cast<std::int32_t>(static_cast<std::uint32_t>(p[0]) << 8 |
                                                       static_cast<std::uint32_t>(p[1]) << 16 |
                                                       static_cast<std::uint32_t>(p[2]) << 24);  // top 24 bits
      return static_cast<float>(v) * (1.0f / 2147483648.0f);
    }
    case PcmEncoding::kS32le: return static_cast<float>(static_cast<std::int32_t>(le32(p))) * (1.0f / 2147483648.0f);
    case PcmEncoding::kF32le: {
      const std::uint32_t bits = le32(p);
      float v;
      std::memcpy(&v, &bits, sizeof v);
      return v;
    }
    case PcmEncoding::kF64le: {
      const std::uint64_t bits = static_cast<std::uint64_t>(le32(p)) | static_cast<std::uint64_t>(le32(p + 4)) << 32;
      double v;
      std::memcpy(&v, &bits, sizeof v);
      return static_cast<float>(v);
    }
  }
  return 0.0f;
}

}  // namespace

PcmEncoding parse_raw_encoding(const std::string& text) {
  if (text == "s16le") return PcmEncoding::kS16le;
  if (text == "f32le") return PcmEncoding::kF32le;
  throw ConfigError("--raw '" + text + "': expected s16le (16-bit signed little-endian) or f32le (32-bit float)");
}

int PcmFormat::bytes_per_frame() const { return sample_bytes(encoding) * channels; }

PcmStreamReader::PcmStreamReader(int fd, std::string name) : fd_(fd), name_(std::move(name)) {}

PcmStreamReader::PcmStreamReader(int fd, std::string name, const PcmFormat& format)
    : fd_(fd), name_(std::move(name)), format_(format), header_read_(true) {
  if (format.sample_rate < 1) throw ConfigError("--rate " + std::to_string(format.sample_rate) + ": expected >= 1 Hz");
  if (format.channels < 1) throw ConfigError("--channels " + std::to_string(format.channels) + ": expected >= 1");
  frame_.resize(static_cast<std::size_t>(format.channels));
}

void PcmStreamReader::fail(const std::string& what) const {
  throw DataError("'" + name_ + "': " + what);
}

long PcmStreamReader::fill(std::size_t count) {
  const std::size_t used = buffer_.size();
  buffer_.resize(used + count);
  const ssize_t got = ::read(fd_, buffer_.data() + used, count);
  if (got < 0) {
    buffer_.resize(used);
    if (errno == EINTR) return -1;
    throw RuntimeFailure("'" + name_ + "': reading failed at byte " + std::to_string(bytes_read_) + ": " +
                         std::strerror(errno));
  }
  buffer_.resize(used + static_cast<std::size_t>(got));
  bytes_read_ += got;
  return static_cast<long>(got);
}

// Parses the header from buffer_ when it is all there; otherwise leaves buffer_ as it is.
void PcmStreamReader::read_header() {
  const unsigned char* b = buffer_.data();
  const std::size_t n = buffer_.size();
  if (n < 12) return;
  if (std::memcmp(b, "RIFF", 4) != 0 || std::memcmp(b + 8, "WAVE", 4) != 0) {
    fail("not a WAV stream (bytes 0-11 are not 'RIFF....WAVE'); for headerless PCM give --raw s16le|f32le "
         "--rate R --channels C");
  }
  std::size_t pos = 12;
  bool have_fmt = false;
  while (true) {
    if (pos + 8 > n) return;
    const std::uint32_t size = le32(b + pos + 4);
    if (std::memcmp(b + pos, "data", 4) == 0) {
      if (!have_fmt) fail("'data' chunk at byte " + std::to_string(pos) + " before the 'fmt ' chunk");
      const bool placeholder = size == 0 || size >= kPlaceholderSize;
      data_left_ = placeholder ? -1 : static_cast<long long>(size);
      buffer_.erase(buffer_.begin(), buffer_.begin() + static_cast<std::ptrdiff_t>(pos + 8));
      header_read_ = true;
      frame_.resize(static_cast<std::size_t>(format_.channels));
      return;
    }
    const std::size_t padded = static_cast<std::size_t>(size) + (size & 1u);
    if (pos + 8 + padded > kMaxHeaderBytes) {
      fail("chunk '" + std::string(reinterpret_cast<const char*>(b + pos), 4) + "' at byte " + std::to_string(pos) +
           " of " + std::to_string(size) + " bytes: no 'data' chunk within the first " +
           std::to_string(kMaxHeaderBytes) + " bytes");
    }
    if (pos + 8 + padded > n) return;
    if (std::memcmp(b + pos, "fmt ", 4) == 0) {
      if (size < 16) fail("'fmt ' chunk at byte " + std::to_string(pos) + " has " + std::to_string(size) + " bytes, expected >= 16");
      const unsigned char* f = b + pos + 8;
      std::uint16_t tag = le16(f);
      const int channels = le16(f + 2);
      const std::uint32_t rate = le32(f + 4);
      const int bits = le16(f + 14);
      if (tag == 0xFFFE && size >= 40) tag = le16(f + 24);  // WAVE_FORMAT_EXTENSIBLE: the sub-format GUID
      if (channels < 1) fail("'fmt ' chunk gives " + std::to_string(channels) + " channels, expected at least 1");
      if (rate < 1 || rate > 10000000) fail("'fmt ' chunk gives sample rate " + std::to_string(rate) + " Hz");
      if (tag == 1 && bits == 8) format_.encoding = PcmEncoding::kU8;
      else if (tag == 1 && bits == 16) format_.encoding = PcmEncoding::kS16le;
      else if (tag == 1 && bits == 24) format_.encoding = PcmEncoding::kS24le;
      else if (tag == 1 && bits == 32) format_.encoding = PcmEncoding::kS32le;
      else if (tag == 3 && bits == 32) format_.encoding = PcmEncoding::kF32le;
      else if (tag == 3 && bits == 64) format_.encoding = PcmEncoding::kF64le;
      else {
        fail("WAV format tag " + std::to_string(tag) + " with " + std::to_string(bits) +
             " bits per sample: expected PCM (tag 1) of 8/16/24/32 bits or float (tag 3) of 32/64 bits");
      }
      format_.channels = channels;
      format_.sample_rate = static_cast<int>(rate);
      have_fmt = true;
    }
    pos += 8 + padded;
  }
}

bool PcmStreamReader::read(std::vector<float>& mono, std::size_t max_frames) {
  if (ended_) return false;
  while (!header_read_) {
    const long got = fill(4096);
    if (got < 0) return true;
    read_header();
    if (header_read_) break;
    if (got == 0) {
      fail(buffer_.empty() ? std::string("empty stream (no WAV header)")
                           : "the stream ended inside the WAV header after " + std::to_string(bytes_read_) + " bytes");
    }
  }
  if (data_left_ == 0) {  // the header's data size is consumed
    ended_ = true;
    return false;
  }
  const std::size_t frame_bytes = static_cast<std::size_t>(format_.bytes_per_frame());
  std::size_t want = max_frames * frame_bytes;
  if (data_left_ >= 0) want = static_cast<std::size_t>(std::min<long long>(static_cast<long long>(want), data_left_));
  bool at_end = false;
  if (buffer_.size() < frame_bytes || buffer_.empty()) {
    const long got = fill(want > buffer_.size() ? want - buffer_.size() : frame_bytes);
    if (got < 0) return true;
    if (got == 0) at_end = true;
  }
  // Whole frames in buffer_ (within the data size).
  std::size_t usable = buffer_.size();
  if (data_left_ >= 0) usable = static_cast<std::size_t>(std::min<long long>(static_cast<long long>(usable), data_left_));
  const std::size_t frames = std::min(usable / frame_bytes, max_frames);
  const int channels = format_.channels;
  const int bytes = sample_bytes(format_.encoding);
  for (std::size_t f = 0; f < frames; ++f) {
    const unsigned char* p = buffer_.data() + f * frame_bytes;
    for (int c = 0; c < channels; ++c) {
      frame_[static_cast<std::size_t>(c)] = decode_sample(format_.encoding, p + c * bytes);
      if (!std::isfinite(frame_[static_cast<std::size_t>(c)])) {
        const long long index = frames_read_ + static_cast<long long>(f);
        fail("sample at frame " + std::to_string(index) + ", channel " + std::to_string(c) + " (t = " +
             std::to_string(static_cast<double>(index) / format_.sample_rate) + " s) is " +
             (std::isnan(frame_[static_cast<std::size_t>(c)]) ? "NaN" : "infinite") + ", expected a finite value");
      }
    }
    mono.push_back(mix_to_mono(frame_.data(), channels));
  }
  const std::size_t consumed = frames * frame_bytes;
  buffer_.erase(buffer_.begin(), buffer_.begin() + static_cast<std::ptrdiff_t>(consumed));
  frames_read_ += static_cast<long long>(frames);
  if (data_left_ >= 0) data_left_ -= static_cast<long long>(consumed);
  if (frames > 0 || !at_end) return true;
  ended_ = true;
  if (data_left_ > 0) {
    fail("truncated: the WAV header announces " + std::to_string(data_left_ + frames_read_ * static_cast<long long>(frame_bytes)) +
         " bytes of samples but the stream ended after " + std::to_string(frames_read_) + " frames (byte " +
         std::to_string(bytes_read_) + ")");
  }
  if (data_left_ < 0 && !buffer_.empty()) {  // (with a data size, bytes after it are other chunks)
    fail("the stream ended inside a frame: " + std::to_string(buffer_.size()) + " bytes after frame " +
         std::to_string(frames_read_) + " (byte " + std::to_string(bytes_read_) + "), expected whole frames of " +
         std::to_string(frame_bytes) + " bytes");
  }
  return false;
}

}  // namespace gesturegru::audio
