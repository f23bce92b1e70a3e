// Speech onsets: spectral flux of the log-mel features (the FFT the log-mel extractor computes,
// pooled into mel bands) in dB and librosa-style peak picking (librosa's power_to_db,
// onset_strength and util.peak_pick, window lengths as librosa.onset.onset_detect converts them).
// Used by the beat-consistency metric (metrics/gesture_metrics.h). Definitions: docs/evaluation.md
// ("Speech onsets" under "Gesture metrics").
#pragma once

#include <vector>

#include <Eigen/Core>

#include "gesturegru/audio/logmel.h"
#include "gesturegru/util/options.h"

namespace gesturegru::audio {

// Config keys "onset.<field>"; defaults are librosa.onset.onset_detect's.
struct OnsetOptions {
  double pre_max_seconds = 0.03;   // an onset is the largest value since this long before it
  double post_max_seconds = 0.0;   // ... and until this long after it (+ one frame)
  double pre_avg_seconds = 0.10;   // it exceeds the mean over this long before it
  double post_avg_seconds = 0.10;  // ... and this long after it (+ one frame)
  double delta = 0.07;             // ... by this much (the strength is normalised to [0, 1])
  double wait_seconds = 0.03;      // minimum gap after the previous onset
  double range_db = 80.0;          // features floored this far below their maximum (librosa's top_db)

  static constexpr const char* kSection = "onset";
  static void register_options(util::OptionRegistry<OnsetOptions>& r);
  // The registered ranges (ConfigError naming the key); no check spans keys.
  void validate() const;
};

// Peak-picking windows in frames at `fps` (librosa's conversion, see above).
struct PeakWindows {
  int pre_max = 0, post_max = 1, pre_avg = 0, post_avg = 1, wait = 0;
  double delta = 0;
};
PeakWindows peak_windows(const OnsetOptions& options, double fps);

// T values: onset strength of T log-mel frames (natural-log features as LogMelExtractor writes
// them, computed with the exponent `power`, audio.power). Zeros without frames or bands.
Eigen::VectorXd onset_strength(const FeatureMatrix& logmel, double power, double range_db);

// Frames picked from `x` (as given; onset_frames normalises first), ascending.
std::vector<int> pick_peaks(const Eigen::VectorXd& x, const PeakWindows& windows);

// Onset frames of log-mel features at `fps` (strength, normalisation, peak picking).
std::vector<int> onset_frames(const FeatureMatrix& logmel, double fps, double power, const OnsetOptions& options);
// The same in seconds (frame i is centred at i / fps, logmel.h).
std::vector<double> onset_times(const FeatureMatrix& logmel, double fps, double power, const OnsetOptions& options);

}  // namespace gesturegru::audio
