#include "gesturegru/train/training_report.h"

#include <cmath>
#include <cstdio>
#include <iomanip>
#include <ostream>
#include <sstream>

namespace gesturegru::train {

namespace {

// "45s", "3m07s", "2h05m"; "?" for a negative or non-finite duration.
std::string format_duration(double seconds) {
  if (!std::isfinite(seconds) || seconds < 0) return "?";
  const long long s = static_cast<long long>(seconds + 0.5);
  char text[32];
  if (s >= 3600) std::snprintf(text, sizeof text, "%lldh%02lldm", s / 3600, (s / 60) % 60);
  else if (s >= 60) std::snprintf(text, sizeof text, "%lldm%02llds", s / 60, s % 60);
  else std::snprintf(text, sizeof text, "%llds", s);
  return text;
}

}  // namespace

TrainingReport::TrainingReport(std::ostream& log, bool quiet, bool terminal, double progress_seconds,
                               long long iterations)
    : log_(log), quiet_(quiet), terminal_(terminal), progress_seconds_(progress_seconds), iterations_(iterations),
      last_progress_(Clock::now() - std::chrono::hours(1)) {}

void TrainingReport::info(const std::string& line) {
  if (quiet_) return;
  end_progress();
  log_ << line << "\n";
}

void TrainingReport::record(const nlohmann::json& r) {
  if (quiet_) return;
  std::ostringstream line;
  line << std::setprecision(4) << "iter " << r["iteration"].get<long long>() << "  lr "
       << r["learning_rate"].get<double>() << "  train mse " << r["train_mse"].get<double>() << " angle "
       << r["train_angle_loss"].get<double>() << "  val mse " << r["validation_mse"].get<double>() << " angle "
       << r["validation_angle_loss"].get<double>() << "  (zero-velocity " << r["zero_velocity_mse"].get<double>()
       << "/" << r["zero_velocity_angle_loss"].get<double>() << ", mean pose " << r["mean_pose_mse"].get<double>()
       << "/" << r["mean_pose_angle_loss"].get<double>() << ")  ";
  if (r.contains("validation_whole_takes")) {  // train.best_by whole_takes
    const nlohmann::json& w = r["validation_whole_takes"];
    auto number = [](const nlohmann::json& v) { return v.is_number() ? v.get<double>() : std::nan(""); };
    line << "whole takes: in range " << 100 * number(w["in_range_rate"]) << " %, speed "
         << number(w["speed_ratio"]) << "x, Hellinger " << number(w["speed_hellinger"]) << "  ";
  }
  line << std::setprecision(3) << r["sequences_per_second"].get<double>() << " seq/s"
       << (r["best"].get<bool>() ? "  *best" : "");
  info(line.str());
}

void TrainingReport::progress(long long it, double loss, long long first, Clock::time_point start) {
  if (quiet_) return;
  const auto now = Clock::now();
  const double since = std::chrono::duration<double>(now - last_progress_).count();
  const bool last = it == iterations_;
  if (!(terminal_ ? since >= 0.2 || last : since >= progress_seconds_)) return;
  last_progress_ = now;
  const double run_seconds = std::chrono::duration<double>(now - start).count();
  const double rate = run_seconds > 0 ? static_cast<double>(it - first) / run_seconds : 0.0;
  std::ostringstream line;
  line << "iter " << it << "/" << iterations_ << "  loss " << std::setprecision(4) << loss << "  "
       << std::setprecision(3) << rate << " it/s  ETA "
       << format_duration(rate > 0 ? static_cast<double>(iterations_ - it) / rate : -1);
  if (terminal_) {
    log_ << "\r" << line.str() << "\033[K" << std::flush;
    progress_shown_ = true;
  } else {
    log_ << line.str() << "\n";
  }
}

void TrainingReport::end_progress() {
  if (progress_shown_) {
    log_ << "\n";
    progress_shown_ = false;
  }
}

}  // namespace gesturegru::train
