#include "gesturegru/corpus/windows.h"

#include <ostream>

#include "gesturegru/util/error.h"

namespace gesturegru::corpus {

void WindowShape::validate(const std::string& prefix) const {
  if (context_frames < 1) {
    throw ConfigError(prefix + ".context_frames: expected at least 1, got " + std::to_string(context_frames));
  }
  if (predicted_frames < 1) {
    throw ConfigError(prefix + ".predicted_frames: expected at least 1, got " + std::to_string(predicted_frames));
  }
  if (predicted_inside_context && predicted_frames >= context_frames) {
    // The known pose just before the predicted frames must be inside the window.
    throw ConfigError(prefix + ".predicted_frames: expected fewer than the " + std::to_string(context_frames) +
                      " context frames (" + prefix + ".context_frames), got " + std::to_string(predicted_frames));
  }
}

WindowSampler::WindowSampler(const std::vector<int>& take_lengths, const std::vector<std::string>& take_names,
                             const WindowShape& shape, std::ostream& log, const std::string& what)
    : lengths_(take_lengths), shape_(shape) {
  shape_.validate();
  const int need = shape_.total_frames();
  for (std::size_t i = 0; i < lengths_.size(); ++i) {
    if (lengths_[i] >= need) {
      usable_.push_back(static_cast<int>(i));
      continue;
    }
    const std::string name = i < take_names.size() ? take_names[i] : "#" + std::to_string(i);
    const std::string message = "take '" + name + "' has " + std::to_string(lengths_[i]) +
                                " frames, fewer than one window (" + std::to_string(need) + "): skipped";
    log << "warning: " << message << "\n";
    warnings_.push_back(message);
  }
  if (usable_.empty()) {
    throw DataError("no " + what + " long enough for a window of " + std::to_string(need) + " frames (" +
                    std::to_string(lengths_.size()) + " takes checked)");
  }
}

}  // namespace gesturegru::corpus
