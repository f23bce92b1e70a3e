#include "gesturegru/audio/logmel_stream.h"

#include <algorithm>
#include <limits>

#include "gesturegru/util/error.h"

namespace gesturegru::audio {

namespace {
// The buffer keeps at least this many samples before dropping consumed ones, so the front is moved
// rarely (a few times a second at 48 kHz) and the vector's capacity stops growing after the start.
constexpr std::size_t kCompactSamples = 1 << 16;
}  // namespace

LogMelStream::LogMelStream(const LogMelOptions& options, int sample_rate)
    : extractor_(options, sample_rate), workspace_(extractor_) {
  if (options.padding != "zero") {
    throw ConfigError("config key 'audio.padding' is '" + options.padding +
                      "': streaming needs \"zero\" (a reflected start mirrors samples after it)");
  }
  emphasis_ = static_cast<float>(options.pre_emphasis);
  buffer_.reserve(2 * kCompactSamples + static_cast<std::size_t>(extractor_.window_length()));
}

void LogMelStream::push(const float* samples, std::size_t count) {
  if (finished_) throw ConfigError("LogMelStream::push after finish()");
  if (count == 0) return;
  // Drop the samples no later frame reads (frames start at increasing samples).
  const long long keep_from = std::max(0LL, extractor_.frame_start_sample(next_frame_));
  if (keep_from - offset_ >= static_cast<long long>(kCompactSamples)) {
    const auto drop = static_cast<std::size_t>(keep_from - offset_);
    buffer_.erase(buffer_.begin(), buffer_.begin() + static_cast<std::ptrdiff_t>(drop));
    offset_ = keep_from;
  }
  for (std::size_t n = 0; n < count; ++n) {
    // As compute_into: y[0] = x[0], y[n] = x[n] - k x[n-1].
    const float y = emphasis_ != 0.0f && received_ > 0 ? samples[n] - emphasis_ * previous_ : samples[n];
    previous_ = samples[n];
    buffer_.push_back(emphasis_ != 0.0f ? y : samples[n]);
    ++received_;
  }
}

void LogMelStream::finish() { finished_ = true; }

std::size_t LogMelStream::available() const {
  if (finished_) {
    const std::size_t total = extractor_.num_frames(static_cast<std::size_t>(received_));
    return total > next_frame_ ? total - next_frame_ : 0;
  }
  // Frames whose whole window has arrived and whose centre lies inside the signal so far.
  std::size_t n = next_frame_;
  const long long w = extractor_.window_length();
  while (extractor_.frame_start_sample(n) + w <= received_ && extractor_.frame_center_sample(n) < received_) ++n;
  return n - next_frame_;
}

void LogMelStream::next(float* row) {
  if (available() == 0) throw ConfigError("LogMelStream::next: no frame is computable yet");
  const long long length = finished_ ? received_ : std::numeric_limits<long long>::max() / 4;
  extractor_.compute_frames(buffer_.data(), offset_, static_cast<long long>(buffer_.size()), length, next_frame_, 1,
                            row, workspace_);
  ++next_frame_;
}

}  // namespace gesturegru::audio
