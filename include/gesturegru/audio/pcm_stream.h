// Speech from a pipe: a WAV stream of unknown length (as `espeak-ng --stdout` or `sox ... -t wav -`
// write it, the RIFF and data sizes being placeholders) or headerless PCM, read from a file
// descriptor as it arrives and mixed down to mono float exactly as read_audio does (integer PCM
// scaled by 2^-(bits-1), the mean of the channels), so that a stream and the same bytes read as a
// file give the same samples.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace gesturegru::audio {

enum class PcmEncoding { kU8, kS16le, kS24le, kS32le, kF32le, kF64le };

// "s16le" / "f32le" (the headerless forms of --raw); ConfigError otherwise.
PcmEncoding parse_raw_encoding(const std::string& text);

struct PcmFormat {
  PcmEncoding encoding = PcmEncoding::kS16le;
  int sample_rate = 0;
  int channels = 0;
  int bytes_per_frame() const;
};

class PcmStreamReader {
 public:
  // WAV from `fd`: the header is read by the first read() (DataError for a stream that is not
  // RIFF/WAVE, a format other than PCM 8/16/24/32-bit or float 32/64, or a header cut short).
  // A data size of 0 or of 0x7FFF0000 and more is a placeholder: samples run to the end of the
  // stream; a real size ends the samples there (the rest of the stream is not read) and a stream
  // that ends before it is truncated.
  PcmStreamReader(int fd, std::string name);
  // Headerless PCM in `format` (ConfigError for a rate or channel count below 1).
  PcmStreamReader(int fd, std::string name, const PcmFormat& format);

  // Waits for input and appends the mono samples of every whole frame that arrived (at most
  // max_frames) to `mono`. Returns false at the end of the stream (after its last whole frame);
  // true otherwise, also when a signal interrupted the wait and nothing was added. DataError,
  // naming the stream and the byte offset, for a malformed or truncated stream (a stream ending
  // inside a frame, or before the header's data size) and for a NaN or infinite float sample;
  // the samples before it are in `mono` (earlier calls and this one's, appended before the throw).
  bool read(std::vector<float>& mono, std::size_t max_frames = 4096);

  bool header_read() const { return header_read_; }
  const PcmFormat& format() const { return format_; }

 private:
  // Reads up to `count` bytes into buffer_ (appending); returns the count, 0 at EOF, -1 on EINTR.
  long fill(std::size_t count);
  void read_header();
  [[noreturn]] void fail(const std::string& what) const;

  int fd_;
  std::string name_;
  PcmFormat format_;
  bool header_read_ = false;
  bool ended_ = false;
  long long data_left_ = -1;  // bytes of samples the header announces still to come; -1: to the end
  long long frames_read_ = 0;
  long long bytes_read_ = 0;  // stream offset of buffer_'s end
  std::vector<unsigned char> buffer_;  // bytes read and not yet consumed (< one frame between calls)
  std::vector<float> frame_;           // C: one frame's channel values
};

}  // namespace gesturegru::audio
