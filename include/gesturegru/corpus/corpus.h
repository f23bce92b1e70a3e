// A corpus: takes of speech audio and motion, paired by file stem (take.wav + take.bvh|take.c3d)
// or listed in a JSON manifest, split into training and validation takes, loaded as model-rate
// feature matrices (log-mel audio frames, motion representation frames) of equal length, with a
// per-take feature cache. Format of the manifest and the cache: docs/corpus.md.
#pragma once

#include <cstdint>
#include <iosfwd>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "gesturegru/audio/logmel.h"
#include "gesturegru/corpus/normalizer.h"
#include "gesturegru/corpus/windows.h"
#include "gesturegru/motion/representation.h"
#include "gesturegru/util/options.h"

namespace gesturegru::corpus {

// Config keys "corpus.<field>".
struct CorpusOptions {
  // corpus.folder: folder holding the takes (and by default the manifest and the cache).
  std::string folder;
  // corpus.manifest: JSON manifest listing the takes; empty: <folder>/corpus.json when it exists,
  // otherwise the folder's files paired by stem.
  std::string manifest;
  // corpus.validation_takes: names of the held-out takes; empty: the manifest's "split" fields,
  // or else the last num_validation_takes takes in sorted name order (the paper held out two).
  std::vector<std::string> validation_takes;
  // corpus.num_validation_takes: how many takes the default split holds out (paper: 2 of 23).
  int num_validation_takes = 2;
  // corpus.fps: model frame rate; motion is resampled to it and audio features use its hop (50).
  double fps = 50.0;
  // corpus.audio: false reads motion only (motion pretraining); takes need no audio file then.
  bool audio = true;
  // corpus.cache: reuse features computed by an earlier run (keyed by file content and config).
  bool cache = true;
  // corpus.cache_dir: where cached features live; empty: <folder>/.gesturegru-cache.
  std::string cache_dir;
  // corpus.max_length_difference: seconds by which audio and motion may differ in length before
  // a warning (both are trimmed to the shorter either way); a take's ends rarely match exactly.
  double max_length_difference = 1.0;

  static constexpr const char* kSection = "corpus";
  static void register_options(util::OptionRegistry<CorpusOptions>& r);
  // ConfigError naming the key "corpus.xxx" and what is accepted: the registered ranges, a folder
  // or manifest given, validation take names non-empty and distinct.
  void validate() const;
};

// One take's files, before decoding.
struct TakeFiles {
  std::string name;         // file stem or the manifest's "name"
  std::string audio_path;   // empty for motion-only takes (or when corpus.audio is false)
  std::string motion_path;  // .bvh or .c3d
  bool validation = false;
};

// The takes of a corpus in sorted name order, with the split applied. Pairing and manifest
// problems that do not stop loading (a WAV without motion, ...) are written to `log` as
// "warning: ..." lines and kept in `warnings`.
struct CorpusListing {
  std::vector<TakeFiles> takes;
  std::vector<std::string> warnings;
  std::string manifest_path;  // empty when the folder was paired by stem
};
// DataError when no take remains (naming the folder or manifest) or the manifest is invalid
// (naming the manifest and the JSON place); ConfigError for unknown corpus.validation_takes names
// or a split that leaves no training take.
CorpusListing list_corpus(const CorpusOptions& options, std::ostream& log);

// A loaded take: audio features and motion frames at the model rate, row i of both = time i/fps.
struct Take {
  std::string name;
  bool validation = false;
  std::string audio_path, motion_path;
  audio::FeatureMatrix audio;   // T x A log-mel frames; 0 x 0 when the corpus has no audio
  motion::FrameMatrix motion;   // T x D representation frames (not normalised)
  int num_frames() const { return static_cast<int>(motion.rows()); }
};

// What a load did, for logs and tests.
struct LoadStats {
  int audio_computed = 0, audio_cached = 0;
  int motion_computed = 0, motion_cached = 0;
  int trimmed = 0;  // takes whose audio and motion lengths differed
};

class Corpus {
 public:
  // Lists and loads every take. The representation is built from the first training take's
  // motion file with `representation_options` (create_representation). Warnings go to `log`.
  static Corpus load(const CorpusOptions& options, const audio::LogMelOptions& audio_options,
                     const motion::RepresentationOptions& representation_options, std::ostream& log);
  // Same with a given representation (e.g. rebuilt from a pretrained checkpoint), so that the
  // motion columns match the checkpoint's.
  static Corpus load(const CorpusOptions& options, const audio::LogMelOptions& audio_options,
                     std::shared_ptr<const motion::MotionRepresentation> representation, std::ostream& log);

  const motion::MotionRepresentation& representation() const { return *representation_; }
  const std::vector<Take>& takes() const { return takes_; }
  std::vector<const Take*> training_takes() const;
  std::vector<const Take*> validation_takes() const;
  bool has_audio() const { return options_.audio; }
  int audio_dim() const { return has_audio() ? audio_options_.num_bands : 0; }
  int motion_dim() const { return representation_->dim(); }
  const LoadStats& stats() const { return stats_; }
  const std::vector<std::string>& warnings() const { return warnings_; }
  // Column names of the audio features ("mel_00" ...).
  std::vector<std::string> audio_columns() const;

 private:
  CorpusOptions options_;
  audio::LogMelOptions audio_options_;
  std::shared_ptr<const motion::MotionRepresentation> representation_;
  std::vector<Take> takes_;
  LoadStats stats_;
  std::vector<std::string> warnings_;
  friend struct CorpusLoader;
};

// Audio and motion of one take trimmed to the same length: returns the common length, warns on
// `log` when they differ by more than max_difference_seconds, DataError naming the take when
// either is empty. Exposed for tests and for tools that pair files themselves.
int reconcile_lengths(const std::string& take, audio::FeatureMatrix& audio, motion::FrameMatrix& motion,
                      double fps, double max_difference_seconds, std::ostream& log,
                      std::vector<std::string>* warnings = nullptr);

// DataError "<what> of take '<take>': non-finite value (nan) at frame F, column C (<column name>)"
// for the first NaN or infinity; `columns` may be empty.
void check_finite(const float* data, long rows, long cols, const std::string& take, const std::string& what,
                  const std::vector<std::string>& columns = {});

// Martinez statistics over the training takes' motion / audio frames (ConfigError for audio when
// the corpus was loaded without audio).
Normalizer fit_motion_normalizer(const Corpus& corpus, double min_std = 1e-4);
Normalizer fit_audio_normalizer(const Corpus& corpus, double min_std = 1e-4);

// A sampler over `takes` (Window::take indexes this vector); warnings for short takes on `log`.
inline WindowSampler make_window_sampler(const std::vector<const Take*>& takes, const WindowShape& shape,
                                         std::ostream& log, const std::string& what = "takes") {
  std::vector<int> lengths;
  std::vector<std::string> names;
  for (const Take* t : takes) {
    lengths.push_back(t->num_frames());
    names.push_back(t->name);
  }
  return WindowSampler(lengths, names, shape, log, what);
}

}  // namespace gesturegru::corpus
