// Starting the toolkit's executables from tests: run to completion (exit code and output), or
// start in the background and kill with a signal. Header-only so that every test executable can
// use it.
#pragma once

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

#include "common/test_util.h"

extern char** environ;

namespace gesturegru::testing {

struct ProcessResult {
  int exit_code = -1;   // -1 when killed by a signal
  int signal = 0;       // the signal that ended it, 0 when it exited
  std::string output;   // stdout (and stderr unless it went to its own file)
};

// Path of a built executable (bin_dir()/name); "" when it is not built.
inline std::string executable(const std::string& name) {
  const std::string path = bin_dir() + "/" + name;
  return std::filesystem::exists(path) ? path : "";
}

class Process {
 public:
  // Starts argv[0] (a path, or the name of an executable in bin_dir()) with stdout going to
  // `output_file` and stderr to `error_file` (empty: the output file too); stdin is /dev/null.
  Process(const std::vector<std::string>& argv, const std::string& output_file, const std::string& error_file = "")
      : output_file_(output_file) {
    const std::string& first = argv.at(0);
    const std::string program = first.find('/') != std::string::npos ? first : bin_dir() + "/" + first;
    std::vector<char*> args;
    for (const auto& a : argv) args.push_back(const_cast<char*>(a.c_str()));
    args.push_back(nullptr);
    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_addopen(&actions, STDOUT_FILENO, output_file.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (error_file.empty()) {
      posix_spawn_file_actions_adddup2(&actions, STDOUT_FILENO, STDERR_FILENO);
    } else {
      posix_spawn_file_actions_addopen(&actions, STDERR_FILENO, error_file.c_str(), O_WRONLY | O_CREAT | O_TRUNC,
                                       0644);
    }
    posix_spawn_file_actions_addopen(&actions, STDIN_FILENO, "/dev/null", O_RDONLY, 0);
    const int rc = posix_spawn(&pid_, program.c_str(), &actions, nullptr, args.data(), environ);
    posix_spawn_file_actions_destroy(&actions);
    if (rc != 0) throw std::runtime_error("posix_spawn " + program + " failed (" + std::to_string(rc) + ")");
  }
  // Kills (SIGKILL) and reaps a process still running.
  ~Process() {
    if (pid_ > 0 && !reaped_) {
      ::kill(pid_, SIGKILL);
      ::waitpid(pid_, &status_, 0);
    }
  }
  Process(const Process&) = delete;
  Process& operator=(const Process&) = delete;

  pid_t pid() const { return pid_; }
  // True once it has ended (reaps it).
  bool finished() {
    if (!reaped_ && ::waitpid(pid_, &status_, WNOHANG) == pid_) reaped_ = true;
    return reaped_;
  }
  void kill(int signal) {
    if (!reaped_) ::kill(pid_, signal);
  }
  // Waits for the end and returns its result (output read from the file).
  ProcessResult wait() {
    if (!reaped_) {
      while (::waitpid(pid_, &status_, 0) < 0 && errno == EINTR) {
      }
      reaped_ = true;
    }
    ProcessResult result;
    if (WIFEXITED(status_)) result.exit_code = WEXITSTATUS(status_);
    if (WIFSIGNALED(status_)) result.signal = WTERMSIG(status_);
    result.output = slurp(output_file_);
    return result;
  }

 private:
  pid_t pid_ = -1;
  bool reaped_ = false;
  int status_ = 0;
  std::string output_file_;
};

// Runs to completion.
inline ProcessResult run_process(const std::vector<std::string>& argv, const std::string& output_file,
                                 const std::string& error_file = "") {
  Process p(argv, output_file, error_file);
  return p.wait();
}

// Runs a /bin/sh command line (for pipes such as `espeak-ng --stdout ... | predict --stream`) to
// completion, stdout into `output_file` ("/dev/null" to discard) and stderr into `error_file`
// (empty: the output file too).
inline ProcessResult run_shell(const std::string& command, const std::string& output_file = "/dev/null",
                               const std::string& error_file = "") {
  return run_process({"/bin/sh", "-c", command}, output_file, error_file);
}

// True when `program` is on the PATH (optional tools such as espeak-ng or ffprobe).
inline bool have_program(const std::string& program) {
  return run_shell("command -v " + program).exit_code == 0;
}

}  // namespace gesturegru::testing
