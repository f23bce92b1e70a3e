// Reading and writing sound files through libsndfile: WAV (PCM 8/16/24/32-bit, float, double),
// FLAC, OGG/Vorbis, AIFF and the other formats libsndfile knows, at any sample rate and channel
// count. Reading mixes all channels down to one float signal (the mean of the channels), which is
// what the feature extractor consumes.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace gesturegru::audio {

// One sound file, mixed down to mono.
struct AudioClip {
  std::string path;            // the file it was read from (for error messages downstream)
  int sample_rate = 0;         // Hz, as stored in the file (no resampling)
  int source_channels = 0;     // channel count of the file before the mixdown
  std::vector<float> samples;  // mono, mean of the channels; integer PCM scaled to [-1, 1)

  double duration_seconds() const {
    return sample_rate > 0 ? static_cast<double>(samples.size()) / sample_rate : 0.0;
  }
};

// Reads `path` and mixes it down to mono float.
// DataError naming the file when it is missing, not a sound file libsndfile recognises, empty
// (0 bytes or 0 samples), has a truncated header, cannot be read to the end, or holds a NaN or
// infinite sample (float files; the message names the frame, channel and time).
// WAV headers whose RIFF/data sizes are placeholders larger than the file (as written by
// `espeak-ng --stdout`: RIFF 0x7FFFF024, data 0x7FFFF000) are read up to the end of the file.
AudioClip read_audio(const std::string& path);

// The mono sample of one frame of `channels` finite values: the mean of the channels (the value
// itself for one channel), taken in double when the float sum overflows. read_audio and the
// stream reader (pcm_stream.h) mix down with it.
float mix_to_mono(const float* frame, int channels);

// Sample rate, channels and frame count without decoding the samples (DataError as above, except
// that NaN samples are not detected).
struct AudioInfo {
  int sample_rate = 0;
  int channels = 0;
  long long frames = 0;  // samples per channel
  std::string format;    // libsndfile's names of container and encoding, e.g.
                         // "WAV (Microsoft), Signed 16 bit PCM"
};
AudioInfo probe_audio(const std::string& path);

// File type and sample encoding for writing.
enum class AudioEncoding {
  kWavPcm16,    // 16-bit signed PCM WAV (values clipped to [-1, 1])
  kWavFloat32,  // 32-bit float WAV (values stored as they are)
  kFlacPcm16,   // FLAC, 16-bit
  kOggVorbis,   // OGG/Vorbis (lossy; quality libsndfile's default)
  kAiffPcm16,   // AIFF, 16-bit big-endian PCM
};

// Writes `interleaved` (frames x channels, frame-major) to `path` atomically (the file is
// encoded in memory and then renamed into place, so a failure never leaves a partial file).
// ConfigError for channels < 1, sample_rate < 1 or a sample count that is not a multiple of
// `channels`; RuntimeFailure naming the path when encoding or writing fails.
void write_audio(const std::string& path, const std::vector<float>& interleaved, int channels,
                 int sample_rate, AudioEncoding encoding);
// write_audio for samples already quantised to 16 bits (written through libsndfile's short
// interface), for a caller with its own rounding; ConfigError for an encoding that is not 16-bit
// PCM (kWavPcm16, kFlacPcm16, kAiffPcm16).
void write_audio_pcm16(const std::string& path, const std::vector<std::int16_t>& interleaved, int channels,
                       int sample_rate, AudioEncoding encoding);

// Mono WAV, 16-bit PCM (default) or 32-bit float; atomic as write_audio.
void write_wav(const std::string& path, const std::vector<float>& mono, int sample_rate,
               AudioEncoding encoding = AudioEncoding::kWavPcm16);

}  // namespace gesturegru::audio
