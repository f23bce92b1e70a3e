// Starting the toolkit's executables from tests: run to completion (exit code and output), or
// start in the background and kill with a signal.
#pragma once

#include <sys/types.h>

#include <string>
#include <vector>

namespace gesturegru::testing {

struct ProcessResult {
  int exit_code = -1;   // -1 when killed by a signal
  int signal = 0;       // the signal that ended it, 0 when it exited
  std::string output;   // stdout and stderr, interleaved
};

// Path of a built executable (bin_dir()/name); "" when it is not built.
std::string executable(const std::string& name);

class Process {
 public:
  // Starts bin_dir()/argv[0] with stdout and stderr going to `output_file`.
  Process(const std::vector<std::string>& argv, const std::string& output_file);
  ~Process();  // kills (SIGKILL) and reaps a process still running
  Process(const Process&) = delete;
  Process& operator=(const Process&) = delete;

  pid_t pid() const { return pid_; }
  // True once it has ended (reaps it).
  bool finished();
  void kill(int signal);
  // Waits for the end and returns its result (output read from the file).
  ProcessResult wait();

 private:
  pid_t pid_ = -1;
  bool reaped_ = false;
  int status_ = 0;
  std::string output_file_;
};

// Runs to completion.
ProcessResult run_process(const std::vector<std::string>& argv, const std::string& output_file);

}  // namespace gesturegru::testing
