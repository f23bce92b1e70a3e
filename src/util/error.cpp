#include "gesturegru/util/error.h"

namespace gesturegru {

int exit_code(const std::exception& e) {
  if (dynamic_cast<const ConfigError*>(&e)) return static_cast<int>(ExitCode::kUsage);
  if (dynamic_cast<const DataError*>(&e)) return static_cast<int>(ExitCode::kBadData);
  if (dynamic_cast<const Interrupted*>(&e)) return static_cast<int>(ExitCode::kInterrupted);
  return static_cast<int>(ExitCode::kRuntime);
}

}  // namespace gesturegru
