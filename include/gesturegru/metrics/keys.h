// The JSON keys that the metrics write (realism_json, gesture_metrics_json, KinematicsPool and
// kinematics_json) and the Markdown reports (report.h) read back: each key named once here.
// Fields: docs/evaluation.md.
#pragma once

namespace gesturegru::metrics::key {

// Every metric block: null, or why the block was skipped.
inline constexpr const char* kSkipped = "skipped";
inline constexpr const char* kOptions = "options";
inline constexpr const char* kName = "name";
inline constexpr const char* kJoints = "joints";

// Kinematics (statistics.h: KinematicsPool::to_json, kinematics_json; gesture_metrics_json).
inline constexpr const char* kMeanSpeed = "mean_speed";
inline constexpr const char* kMeanAcceleration = "mean_acceleration";
inline constexpr const char* kMeanJerk = "mean_jerk";
inline constexpr const char* kAcceleration = "acceleration";
inline constexpr const char* kJerk = "jerk";

// realism_json (realism.h).
inline constexpr const char* kFrames = "frames";
inline constexpr const char* kInRangeRate = "in_range_rate";
inline constexpr const char* kWorstSegment = "worst_segment";
inline constexpr const char* kIndex = "index";
inline constexpr const char* kTake = "take";
inline constexpr const char* kStartSeconds = "start_seconds";
inline constexpr const char* kSeconds = "seconds";
inline constexpr const char* kSegments = "segments";
inline constexpr const char* kSpeedRatio = "speed_ratio";
inline constexpr const char* kSpeedHellinger = "speed_hellinger";
inline constexpr const char* kEnergySpeedCorrelation = "energy_speed_correlation";
inline constexpr const char* kBestLagCorrelation = "best_lag_correlation";
inline constexpr const char* kBestLagSeconds = "best_lag_seconds";
inline constexpr const char* kEnvelopeCorrelation = "envelope_correlation";

// gesture_metrics_json (gesture_metrics.h).
inline constexpr const char* kFgdClipFrames = "fgd_clip_frames";  // in "options"
inline constexpr const char* kPositions = "positions";
inline constexpr const char* kMismatchedPairing = "mismatched";  // the pairing's description
inline constexpr const char* kReferenceTakes = "reference_takes";
inline constexpr const char* kOnsets = "onsets";
inline constexpr const char* kCount = "count";
inline constexpr const char* kPerSecond = "per_second";
inline constexpr const char* kSources = "sources";
inline constexpr const char* kTruth = "truth";                  // sources made here: the truth,
inline constexpr const char* kZeroVelocity = "zero_velocity";   // its first frame held,
inline constexpr const char* kMismatched = "mismatched";        // the cyclic partner's truth
inline constexpr const char* kFgd = "fgd";
inline constexpr const char* kBeatConsistency = "beat_consistency";
inline constexpr const char* kOnsetToBeat = "onset_to_beat";
inline constexpr const char* kBeatToOnset = "beat_to_onset";
inline constexpr const char* kBeatsPerSecond = "beats_per_second";
inline constexpr const char* kDiversity = "diversity";
inline constexpr const char* kL1Deviation = "l1_deviation";
inline constexpr const char* kKinematics = "kinematics";
inline constexpr const char* kCca = "cca";
inline constexpr const char* kFirst = "first";
inline constexpr const char* kMean = "mean";
inline constexpr const char* kTakes = "takes";

}  // namespace gesturegru::metrics::key
