#include "gesturegru/audio/audio_file.h"

#include <sndfile.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <limits>
#include <memory>
#include <system_error>
#include <type_traits>

#include "gesturegru/util/atomic_file.h"
#include "gesturegru/util/error.h"

namespace gesturegru::audio {

namespace {

struct SndfileCloser {
  void operator()(SNDFILE* f) const { sf_close(f); }
};
using SndfileHandle = std::unique_ptr<SNDFILE, SndfileCloser>;

std::string quoted(const std::string& path) { return "'" + path + "'"; }

// Opens `path` for reading with checks that give each kind of bad file its own message.
SndfileHandle open_for_reading(const std::string& path, SF_INFO& info) {
  std::error_code ec;
  const auto status = std::filesystem::status(path, ec);
  if (ec || !std::filesystem::exists(status)) {
    throw DataError(quoted(path) + ": audio file not found");
  }
  if (std::filesystem::is_directory(status)) {
    throw DataError(quoted(path) + ": is a directory, expected an audio file");
  }
  const auto bytes = std::filesystem::file_size(path, ec);
  if (!ec && bytes == 0) {
    throw DataError(quoted(path) + ": empty file (0 bytes), expected an audio file");
  }
  std::memset(&info, 0, sizeof info);
  SNDFILE* raw = sf_open(path.c_str(), SFM_READ, &info);
  if (!raw) {
    // libsndfile's reason says which part failed, e.g. "Format not recognised." for garbage or
    // "Error in WAV file. No 'data' chunk marker." for a header cut short.
    throw DataError(quoted(path) + ": not a readable audio file (" + std::to_string(bytes) +
                    " bytes; libsndfile: " + sf_strerror(nullptr) + ")");
  }
  SndfileHandle file(raw);
  if (info.channels < 1) {
    throw DataError(quoted(path) + ": header gives " + std::to_string(info.channels) +
                    " channels, expected at least 1");
  }
  if (info.samplerate < 1) {
    throw DataError(quoted(path) + ": header gives sample rate " + std::to_string(info.samplerate) +
                    " Hz, expected a positive rate");
  }
  if (info.frames <= 0) {
    throw DataError(quoted(path) + ": contains no samples (0 frames after the header)");
  }
  return file;
}

std::string format_name(int format) {
  auto name_of = [](int code) -> std::string {
    SF_FORMAT_INFO fi;
    std::memset(&fi, 0, sizeof fi);
    fi.format = code;
    if (sf_command(nullptr, SFC_GET_FORMAT_INFO, &fi, sizeof fi) != 0 || !fi.name) {
      return "format 0x" + [](int v) { char b[16]; std::snprintf(b, sizeof b, "%x", v); return std::string(b); }(code);
    }
    return fi.name;
  };
  return name_of(format & SF_FORMAT_TYPEMASK) + ", " + name_of(format & SF_FORMAT_SUBMASK);
}

// libsndfile virtual I/O over a growing in-memory byte buffer, so that a file is encoded
// completely before anything reaches the destination path.
struct MemoryFile {
  std::string bytes;
  sf_count_t position = 0;

  static sf_count_t get_length(void* self) {
    return static_cast<sf_count_t>(static_cast<MemoryFile*>(self)->bytes.size());
  }
  static sf_count_t seek(sf_count_t offset, int whence, void* self) {
    auto* m = static_cast<MemoryFile*>(self);
    sf_count_t base = 0;
    if (whence == SEEK_CUR) base = m->position;
    if (whence == SEEK_END) base = static_cast<sf_count_t>(m->bytes.size());
    const sf_count_t target = base + offset;
    if (target < 0) return -1;
    m->position = target;
    return m->position;
  }
  static sf_count_t read(void* ptr, sf_count_t count, void* self) {
    auto* m = static_cast<MemoryFile*>(self);
    const sf_count_t size = static_cast<sf_count_t>(m->bytes.size());
    if (m->position >= size || count <= 0) return 0;
    const sf_count_t n = std::min(count, size - m->position);
    std::memcpy(ptr, m->bytes.data() + m->position, static_cast<size_t>(n));
    m->position += n;
    return n;
  }
  static sf_count_t write(const void* ptr, sf_count_t count, void* self) {
    auto* m = static_cast<MemoryFile*>(self);
    if (count <= 0) return 0;
    const size_t end = static_cast<size_t>(m->position + count);
    if (end > m->bytes.size()) m->bytes.resize(end, '\0');
    std::memcpy(m->bytes.data() + m->position, ptr, static_cast<size_t>(count));
    m->position += count;
    return count;
  }
  static sf_count_t tell(void* self) { return static_cast<MemoryFile*>(self)->position; }
};

int sndfile_format(AudioEncoding encoding) {
  switch (encoding) {
    case AudioEncoding::kWavPcm16: return SF_FORMAT_WAV | SF_FORMAT_PCM_16;
    case AudioEncoding::kWavFloat32: return SF_FORMAT_WAV | SF_FORMAT_FLOAT;
    case AudioEncoding::kFlacPcm16: return SF_FORMAT_FLAC | SF_FORMAT_PCM_16;
    case AudioEncoding::kOggVorbis: return SF_FORMAT_OGG | SF_FORMAT_VORBIS;
    case AudioEncoding::kAiffPcm16: return SF_FORMAT_AIFF | SF_FORMAT_PCM_16;
  }
  throw ConfigError("unknown audio encoding " + std::to_string(static_cast<int>(encoding)));
}

}  // namespace

float mix_to_mono(const float* frame, int channels) {
  float sum = 0.0f;
  for (int c = 0; c < channels; ++c) sum += frame[c];
  if (!std::isfinite(sum)) {
    // Finite samples near the float limit (e.g. 3e38 in both channels) overflow the float sum;
    // their mean is finite and is taken in double.
    double wide = 0.0;
    for (int c = 0; c < channels; ++c) wide += frame[c];
    return static_cast<float>(wide / channels);
  }
  return channels == 1 ? sum : sum * (1.0f / static_cast<float>(channels));
}

AudioInfo probe_audio(const std::string& path) {
  SF_INFO info;
  SndfileHandle file = open_for_reading(path, info);
  return {info.samplerate, info.channels, static_cast<long long>(info.frames), format_name(info.format)};
}

AudioClip read_audio(const std::string& path) {
  SF_INFO info;
  SndfileHandle file = open_for_reading(path, info);
  // Integer PCM is scaled to [-1, 1) (libsndfile's default normalisation); float files are
  // returned as stored.
  sf_command(file.get(), SFC_SET_NORM_FLOAT, nullptr, SF_TRUE);

  AudioClip clip;
  clip.path = path;
  clip.sample_rate = info.samplerate;
  clip.source_channels = info.channels;
  const int channels = info.channels;
  const sf_count_t expected = info.frames;
  clip.samples.reserve(static_cast<size_t>(expected));

  constexpr sf_count_t kBlockFrames = 16384;
  std::vector<float> block(static_cast<size_t>(kBlockFrames * channels));  // [frame][channel]
  sf_count_t done = 0;
  while (done < expected) {
    const sf_count_t want = std::min(kBlockFrames, expected - done);
    const sf_count_t got = sf_readf_float(file.get(), block.data(), want);
    if (got <= 0) break;
    // One vectorised pass over the block (|x| <= FLT_MAX is false for NaN and infinities); the
    // sample is located only when there is one.
    const std::size_t values = static_cast<std::size_t>(got) * static_cast<std::size_t>(channels);
    bool finite = true;
    for (std::size_t i = 0; i < values; ++i) finite &= std::abs(block[i]) <= std::numeric_limits<float>::max();
    if (finite && channels == 1) {
      clip.samples.insert(clip.samples.end(), block.begin(), block.begin() + got);
      done += got;
      continue;
    }
    for (sf_count_t f = 0; f < got; ++f) {
      const float* frame = block.data() + f * channels;
      for (int c = 0; c < channels && !finite; ++c) {
        if (!std::isfinite(frame[c])) {
          const long long index = static_cast<long long>(done + f);
          throw DataError(quoted(path) + ": sample at frame " + std::to_string(index) +
                          ", channel " + std::to_string(c) + " (t = " +
                          std::to_string(static_cast<double>(index) / info.samplerate) +
                          " s) is " + (std::isnan(frame[c]) ? "NaN" : "infinite") +
                          ", expected a finite value");
        }
      }
      clip.samples.push_back(mix_to_mono(frame, channels));
    }
    done += got;
  }
  if (done < expected) {
    throw DataError(quoted(path) + ": truncated: the header announces " + std::to_string(expected) +
                    " frames but only " + std::to_string(done) + " could be read (libsndfile: " +
                    sf_strerror(file.get()) + ")");
  }
  return clip;
}

namespace {

// write_audio for float samples (quantised here for 16-bit PCM) and for 16-bit integers (written
// as they are).
template <class Sample>
void encode_audio(const std::string& path, const std::vector<Sample>& interleaved, int channels, int sample_rate,
                  AudioEncoding encoding) {
  if (channels < 1) {
    throw ConfigError("write_audio " + quoted(path) + ": channels = " + std::to_string(channels) +
                      ", expected >= 1");
  }
  if (sample_rate < 1) {
    throw ConfigError("write_audio " + quoted(path) + ": sample rate = " +
                      std::to_string(sample_rate) + ", expected >= 1");
  }
  if (interleaved.size() % static_cast<size_t>(channels) != 0) {
    throw ConfigError("write_audio " + quoted(path) + ": " + std::to_string(interleaved.size()) +
                      " samples is not a multiple of " + std::to_string(channels) + " channels");
  }
  SF_INFO info;
  std::memset(&info, 0, sizeof info);
  info.samplerate = sample_rate;
  info.channels = channels;
  info.format = sndfile_format(encoding);
  if (!sf_format_check(&info)) {
    throw ConfigError("write_audio " + quoted(path) + ": libsndfile cannot write " +
                      format_name(info.format) + " with " + std::to_string(channels) +
                      " channels at " + std::to_string(sample_rate) + " Hz");
  }
  if (std::is_same_v<Sample, std::int16_t> && (info.format & SF_FORMAT_SUBMASK) != SF_FORMAT_PCM_16) {
    throw ConfigError("write_audio_pcm16 " + quoted(path) + ": " + format_name(info.format) +
                      " is not a 16-bit PCM encoding");
  }
  MemoryFile memory;
  SF_VIRTUAL_IO io{&MemoryFile::get_length, &MemoryFile::seek, &MemoryFile::read,
                   &MemoryFile::write, &MemoryFile::tell};
  {
    SNDFILE* raw = sf_open_virtual(&io, SFM_WRITE, &info, &memory);
    if (!raw) {
      throw RuntimeFailure("write_audio " + quoted(path) + ": libsndfile cannot start encoding: " +
                           sf_strerror(nullptr));
    }
    SndfileHandle file(raw);
    const sf_count_t frames = static_cast<sf_count_t>(interleaved.size() / channels);
    sf_count_t written = 0;
    if constexpr (std::is_same_v<Sample, std::int16_t>) {
      if (frames > 0) written = sf_writef_short(file.get(), interleaved.data(), frames);
    } else if ((info.format & SF_FORMAT_SUBMASK) == SF_FORMAT_PCM_16) {
      // Quantised here rather than by libsndfile: its clipping float-to-short path rounds down
      // (libsndfile issue #362, fixed only after 1.2.2), and without clipping it wraps around.
      // round(x * 32768) clipped to the int16 range is exactly undone by the reader's q / 32768.
      std::vector<short> pcm(interleaved.size());
      for (size_t i = 0; i < interleaved.size(); ++i) {
        const float scaled = std::nearbyint(interleaved[i] * 32768.0f);
        pcm[i] = static_cast<short>(std::max(-32768.0f, std::min(32767.0f, scaled)));
      }
      if (frames > 0) written = sf_writef_short(file.get(), pcm.data(), frames);
    } else if (frames > 0) {
      written = sf_writef_float(file.get(), interleaved.data(), frames);
    }
    if (written != frames) {
      throw RuntimeFailure("write_audio " + quoted(path) + ": encoding failed: " +
                           sf_strerror(file.get()));
    }
    // sf_close flushes the encoder and writes the final header sizes (into memory).
    if (const int rc = sf_close(file.release()); rc != 0) {
      throw RuntimeFailure("write_audio " + quoted(path) + ": finishing the encoding failed: " +
                           sf_error_number(rc));
    }
  }
  write_file_atomically(path, memory.bytes);
}

}  // namespace

void write_audio(const std::string& path, const std::vector<float>& interleaved, int channels,
                 int sample_rate, AudioEncoding encoding) {
  encode_audio(path, interleaved, channels, sample_rate, encoding);
}

void write_audio_pcm16(const std::string& path, const std::vector<std::int16_t>& interleaved, int channels,
                       int sample_rate, AudioEncoding encoding) {
  encode_audio(path, interleaved, channels, sample_rate, encoding);
}

void write_wav(const std::string& path, const std::vector<float>& mono, int sample_rate,
               AudioEncoding encoding) {
  if (encoding != AudioEncoding::kWavPcm16 && encoding != AudioEncoding::kWavFloat32) {
    throw ConfigError("write_wav " + quoted(path) +
                      ": encoding must be kWavPcm16 or kWavFloat32 (use write_audio for others)");
  }
  write_audio(path, mono, 1, sample_rate, encoding);
}

}  // namespace gesturegru::audio
