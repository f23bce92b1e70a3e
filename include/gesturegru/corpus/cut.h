// Cutting one paired recording (a sound file and the BVH of the same take) into paired takes of
// equal length for a corpus, with a corpus.json manifest (docs/corpus.md) that later cuts into the
// same folder merge into. docs/tools.md ("gesture-data cut").
#pragma once

#include <string>
#include <vector>

namespace gesturegru::corpus {

struct CutOptions {
  double min_seconds = 10.0;  // every piece lasts between these two
  double max_seconds = 20.0;
  int validation_takes = 2;   // the last N takes of the merged manifest (name order) are "validation"
  // corpus.max_length_difference: audio and motion may differ by this many seconds (the longer is
  // trimmed to the shorter, as the corpus loader does); more is a DataError.
  double max_length_difference = 1.0;
  std::string manifest_name = "corpus.json";

  // ConfigError naming the flag (--min-seconds, --max-seconds, --validation).
  void validate() const;
};

// The number of equal pieces a take of `seconds` is cut into: of the counts whose piece length
// lies in [min_seconds, max_seconds], the one whose length is nearest the middle of that range.
// DataError when the take is shorter than min_seconds or no count fits (possible only when
// max_seconds < 2 min_seconds).
int piece_count(double seconds, const CutOptions& options, const std::string& take);

struct CutPiece {
  std::string name;           // <stem>_<k>, k zero-padded to two or more digits (name order = time order)
  long first_frame = 0;       // motion frames [first_frame, first_frame + frames) of the source
  long frames = 0;
  long first_sample = 0;      // audio samples [first_sample, first_sample + samples) of the source
  long samples = 0;
  double seconds = 0;         // frames / the motion's frame rate
};

struct CutResult {
  std::vector<CutPiece> pieces;
  double source_seconds = 0;               // the take's length cut (the shorter of audio and motion)
  std::vector<std::string> manifest_takes;  // every take of the merged manifest, name order
  int validation = 0;                       // how many of them are "validation"
};

// Cuts `audio_path` + `motion_path` (BVH) into out_dir/<stem>_<k>.wav and .bvh, where stem is the
// motion file's stem, and writes out_dir/<manifest_name>: the takes already listed there (except
// earlier pieces of the same stem, which are replaced) plus the new ones, in name order, the last
// validation_takes of them "validation" and the others "train". Pieces start on motion frames;
// each piece's audio starts at the sample nearest its first frame's time. Audio is written mono
// (the loader's mixdown), 16-bit PCM when the source is integer PCM of at most 16 bits (the same
// samples), else 32-bit float. Every file is written atomically, the manifest last.
// DataError naming the files for unreadable input, a length mismatch or a too-short take.
CutResult cut_paired_take(const std::string& audio_path, const std::string& motion_path,
                          const std::string& out_dir, const CutOptions& options);

}  // namespace gesturegru::corpus
