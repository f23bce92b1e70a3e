// Log-mel frames of a signal that arrives piece by piece (speech from a pipe): the same frames,
// bit for bit, as LogMelExtractor::compute on the whole signal, each computed as soon as its
// analysis window has arrived (frame i needs samples up to frame_start_sample(i) + W, i.e. about
// half a window, 12.5 ms, after its centre time), the last ones at finish() with the end's padding.
#pragma once

#include <cstddef>
#include <vector>

#include "gesturegru/audio/logmel.h"

namespace gesturegru::audio {

class LogMelStream {
 public:
  // ConfigError as LogMelExtractor; also for audio.padding "reflect", whose first frames mirror
  // samples that a stream has not yet kept apart (only "zero" padding streams).
  LogMelStream(const LogMelOptions& options, int sample_rate);

  // Appends mono samples (after the channel mixdown).
  void push(const float* samples, std::size_t count);
  // The end of the signal: the frames up to num_frames(total) become computable.
  void finish();
  bool finished() const { return finished_; }

  // Frames computable now and not yet taken.
  std::size_t available() const;
  // Computes the next frame into `row` (num_bands values); available() must be > 0.
  void next(float* row);

  std::size_t frames_taken() const { return next_frame_; }
  long long samples_received() const { return received_; }
  const LogMelExtractor& extractor() const { return extractor_; }

 private:
  LogMelExtractor extractor_;
  LogMelWorkspace workspace_;
  float emphasis_ = 0.0f;        // pre-emphasis k
  float previous_ = 0.0f;        // last raw sample (pre-emphasis)
  std::vector<float> buffer_;    // samples [offset_, offset_ + buffer_.size()) after pre-emphasis
  long long offset_ = 0;
  long long received_ = 0;
  std::size_t next_frame_ = 0;
  bool finished_ = false;
};

}  // namespace gesturegru::audio
