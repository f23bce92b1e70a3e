// The JSON keys that the metrics write (realism_json, gesture_metrics_json, KinematicsPool and
// kinematics_json), that evaluate writes around them (evaluate/evaluation.h, feature_encoder.h)
// and that the Markdown reports (report.h) read back: each key named once here. The model block's
// field names are nn::Seq2SeqConfig's keys (nn/seq2seq.h). Fields: docs/evaluation.md.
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

// RealismOptions' fields (realism.h): config keys evaluate.<field> and a report's realism "options".
inline constexpr const char* kRangeMargin = "range_margin";
inline constexpr const char* kSegmentSeconds = "segment_seconds";
inline constexpr const char* kEnvelopeSeconds = "envelope_seconds";
inline constexpr const char* kMaxLagSeconds = "max_lag_seconds";

// The evaluation report's blocks (evaluate/evaluation.h).
inline constexpr const char* kModel = "model";  // the model evaluated: path, iteration, fps, model keys
inline constexpr const char* kCorpus = "corpus";
inline constexpr const char* kWindows = "windows";
inline constexpr const char* kLosses = "losses";
inline constexpr const char* kEulerError = "euler_error";
inline constexpr const char* kEulerErrorSkipped = "euler_error_skipped";
inline constexpr const char* kWholeTakes = "whole_takes";
inline constexpr const char* kRealism = "realism";
inline constexpr const char* kGestureMetrics = "gesture_metrics";
inline constexpr const char* kLearnedFgd = "learned_fgd";  // in gesture_metrics

// Sources compared with the truth besides those above: the model's prediction and the mean pose held.
inline constexpr const char* kModelSource = "model";
inline constexpr const char* kMeanPose = "mean_pose";

// "model" and "corpus".
inline constexpr const char* kPath = "path";
inline constexpr const char* kFps = "fps";
inline constexpr const char* kIteration = "iteration";
inline constexpr const char* kFolder = "folder";

// "windows" and "losses".
inline constexpr const char* kSeed = "seed";
inline constexpr const char* kMse = "mse";
inline constexpr const char* kAngleLoss = "angle_loss";

// "euler_error".
inline constexpr const char* kHorizons = "horizons";
inline constexpr const char* kMs = "ms";
inline constexpr const char* kMeanOverFrames = "mean_over_frames";

// "whole_takes".
inline constexpr const char* kPrediction = "prediction";
inline constexpr const char* kHellingerDistance = "hellinger_distance";
inline constexpr const char* kHistogram = "histogram";
inline constexpr const char* kEdges = "edges";
inline constexpr const char* kOverflowFrom = "overflow_from";
inline constexpr const char* kSpeed = "speed";

// "realism" and its "speech_dependence".
inline constexpr const char* kNote = "note";
inline constexpr const char* kOverall = "overall";
inline constexpr const char* kSpeechDependence = "speech_dependence";
inline constexpr const char* kPairing = "pairing";
inline constexpr const char* kOwn = "own";          // each take predicted from its own audio,
inline constexpr const char* kOther = "other";      // from another take's,
inline constexpr const char* kSilence = "silence";  // from silence
inline constexpr const char* kOtherAudio = "other_audio";
inline constexpr const char* kOwnFollowsTruthBetter = "own_follows_truth_better";
inline constexpr const char* kHeardBestLagCorrelation = "heard_best_lag_correlation";
inline constexpr const char* kOwnFollowsTruthBetterOnEveryTake = "own_follows_truth_better_on_every_take";

// "learned_fgd" (evaluate/feature_encoder.h).
inline constexpr const char* kEncoder = "encoder";
inline constexpr const char* kEncoderHash = "encoder_hash";
inline constexpr const char* kFeatures = "features";
inline constexpr const char* kClipFrames = "clip_frames";

}  // namespace gesturegru::metrics::key
