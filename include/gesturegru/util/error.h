// Error kinds of the toolkit. The library throws them with a message that names the file and the
// place (line, byte offset, key, take, frame) and what was expected; only the executables' main()
// maps them to exit codes (see exit_code()).
#pragma once

#include <stdexcept>
#include <string>

namespace gesturegru {

// Exit codes documented in the README.
enum class ExitCode : int {
  kSuccess = 0,
  kUsage = 1,        // bad command line or config
  kBadData = 2,      // unreadable or invalid input file
  kRuntime = 3,      // training diverged, disk full, internal failure
  kInterrupted = 130 // SIGINT / SIGTERM
};

// Bad command line, config key or value.
class ConfigError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// An input file (WAV, BVH, C3D, checkpoint, corpus manifest) that cannot be read or is invalid.
class DataError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// A failure while running: non-finite loss, I/O failure while writing, ...
class RuntimeFailure : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// The run was interrupted by a signal after saving its state.
class Interrupted : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Maps an exception thrown by the library to the documented exit code.
int exit_code(const std::exception& e);

}  // namespace gesturegru
