// A synthetic speech-and-gesture corpus for end-to-end tests and demos: speech-like WAV audio and a
// Trinity-like upper-body BVH per take, whose gestures follow the audio's energy and pitch with a
// short lag. Fully determined by the options (same options -> byte-identical files).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "gesturegru/motion/bvh.h"

namespace gesturegru::corpus {

struct SyntheticCorpusOptions {
  std::string out_dir;            // created when missing; existing take files are overwritten
  int takes = 10;                 // paper-like split needs at least 3 (two go to validation)
  double seconds = 60.0;          // per take; long enough for many 4 s training windows
  std::uint64_t seed = 1;         // every random draw derives from it
  int sample_rate = 44100;        // the Trinity recordings' rate
  double motion_fps = 59.94;      // the Trinity capture rate (resampled to 50 fps on loading)
  double lag_seconds = 0.15;      // motion follows the speech envelope this much later
  int validation_takes = 2;       // last N takes marked "validation" in the manifest (paper: 2)
  std::string manifest_name = "corpus.json";  // written into out_dir
  // Pauses as live speech has them (off: every pause 0.3-1 s over the same -59 dBFS background,
  // the corpus of the golden curves). On: a quarter of the pauses last 2-6 s, and each pause has
  // its own background: digital silence (a third of them, as a gated microphone or the padding
  // before a stream gives) or noise from -100 to -46 dBFS; the speaker rests in them. Without
  // such pauses a model has never seen silence and drifts when the speech stops (docs/realism.md).
  bool varied_pauses = false;

  // ConfigError naming the key "synthetic.xxx".
  void validate() const;
};

// The per-take signals that drive both the audio and the motion, sampled at `control_rate` Hz.
struct SyntheticDrive {
  double control_rate = 1000.0;
  std::vector<float> envelope;  // syllable-level amplitude in [0, 1]; 0 in pauses
  std::vector<float> f0;        // fundamental frequency in Hz (meaningful where envelope > 0)
  std::vector<float> left_weight, right_weight;  // per-utterance arm use in [0, 1]
  std::vector<float> background;  // amplitude of the background noise (0: digital silence)
  double base_f0 = 120.0;       // the speaker's mean pitch
};

// The upper-body skeleton the generator writes (Hips with 6 channels, other joints Z X Y).
motion::Skeleton synthetic_skeleton();

// One take: the drive signals, the audio samples (mono, [-1, 1]) and the motion.
struct SyntheticTake {
  SyntheticDrive drive;
  std::vector<float> audio;
  motion::BvhMotion motion;
};
SyntheticTake synthesize_take(const SyntheticCorpusOptions& options, int take_index);

// Writes take_000.wav/.bvh ... and the manifest; returns the take names.
std::vector<std::string> write_synthetic_corpus(const SyntheticCorpusOptions& options);

}  // namespace gesturegru::corpus
