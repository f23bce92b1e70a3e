// Random training and validation windows: uniform over takes, start uniform over the positions
// where the whole window fits (Martinez's sampling), drawn from an RNG the caller seeds and owns.
#pragma once

#include <cstdint>
#include <iosfwd>
#include <string>
#include <vector>

namespace gesturegru::corpus {

// The frames a window covers, relative to its start s:
//   context (encoder input):      [s, s + context_frames)
//   predicted (decoder targets):  [p, p + predicted_frames), p = s + context_frames - predicted_frames
//                                 when predicted_inside_context (speech), else s + context_frames
//   known pose (decoder step 0):  p - 1
struct WindowShape {
  int context_frames = 200;   // encoder frames
  int predicted_frames = 20;  // decoder frames
  // Speech: the predicted motion frames are the last ones of the audio window. Motion: they
  // follow the seed frames.
  bool predicted_inside_context = true;

  // Frames a take needs for one window.
  int total_frames() const { return predicted_inside_context ? context_frames : context_frames + predicted_frames; }
  int predicted_offset() const {
    return predicted_inside_context ? context_frames - predicted_frames : context_frames;
  }
  // ConfigError naming `prefix`.context_frames / .predicted_frames for impossible shapes (the
  // known pose must lie inside the window).
  void validate(const std::string& prefix = "window") const;
};

// The paper's windows: 200 audio frames, the last 20 predicted; 200 seed frames, the next 15.
inline WindowShape speech_window(int context = 200, int predicted = 20) { return {context, predicted, true}; }
inline WindowShape motion_window(int seed = 200, int predicted = 15) { return {seed, predicted, false}; }

struct Window {
  int take = 0;   // index into the take lengths given to the sampler
  int start = 0;  // first context frame
  // Rows of the take (see WindowShape).
  int context_begin() const { return start; }
  int predicted_begin(const WindowShape& s) const { return start + s.predicted_offset(); }
  int known_pose(const WindowShape& s) const { return predicted_begin(s) - 1; }
};

class WindowSampler {
 public:
  // Takes shorter than shape.total_frames() are skipped with a warning on `log` naming them;
  // DataError (naming `what`, e.g. "training takes") when no take is long enough.
  WindowSampler(const std::vector<int>& take_lengths, const std::vector<std::string>& take_names,
                const WindowShape& shape, std::ostream& log, const std::string& what = "takes");

  // One window: take uniform over the usable takes, start uniform over [0, length - total].
  // Rng needs `uint64_t uniform_int(uint64_t n)` returning a uniform value in [0, n)
  // (gesturegru::Rng, util/rng.h, has it).
  template <class Rng>
  Window draw(Rng& rng) const {
    const int k = usable_[static_cast<std::size_t>(rng.uniform_int(static_cast<std::uint64_t>(usable_.size())))];
    const int positions = lengths_[static_cast<std::size_t>(k)] - shape_.total_frames() + 1;
    return {k, static_cast<int>(rng.uniform_int(static_cast<std::uint64_t>(positions)))};
  }
  template <class Rng>
  std::vector<Window> draw(Rng& rng, int count) const {
    std::vector<Window> out;
    out.reserve(static_cast<std::size_t>(count));
    for (int i = 0; i < count; ++i) out.push_back(draw(rng));
    return out;
  }

  const std::vector<int>& usable_takes() const { return usable_; }  // indices into take_lengths
  const std::vector<std::string>& warnings() const { return warnings_; }

 private:
  std::vector<int> lengths_;
  std::vector<int> usable_;
  WindowShape shape_;
  std::vector<std::string> warnings_;
};

}  // namespace gesturegru::corpus
