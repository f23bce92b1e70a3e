// The trainer's lines on its log stream: one per evaluation record, and progress lines (redrawn
// with '\r' on a terminal, else every train.progress_seconds) with the rate and the time left.
#pragma once

#include <chrono>
#include <iosfwd>
#include <string>

#include <nlohmann/json.hpp>

namespace gesturegru::train {

class TrainingReport {
 public:
  using Clock = std::chrono::steady_clock;
  // Nothing is written when `quiet`. `iterations` is the run's last step.
  TrainingReport(std::ostream& log, bool quiet, bool terminal, double progress_seconds, long long iterations);
  // One line (ends a progress line first).
  void info(const std::string& line);
  // The line of one train-log.jsonl record (fields: docs/training.md).
  void record(const nlohmann::json& r);
  // Progress after step `it` with its loss; the rate counts the steps since `first` at `start`.
  void progress(long long it, double loss, long long first, Clock::time_point start);
  // Ends a redrawn progress line with a newline.
  void end_progress();

 private:
  std::ostream& log_;
  bool quiet_, terminal_;
  double progress_seconds_;
  long long iterations_;
  Clock::time_point last_progress_;
  bool progress_shown_ = false;
};

}  // namespace gesturegru::train
