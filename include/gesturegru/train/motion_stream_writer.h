// Motion frames written to a pipe as they are predicted (predict --stream), flushed after every
// write so that a reader sees each window's frames at once. Formats:
//   "bvh"     the training skeleton's BVH: the header first, with "Frames: " followed by
//             kBvhUnknownFrames (the count is not known while the speech arrives), then one
//             MOTION line per frame, formatted as predict's BVH files (same digits);
//   "jsonl"   a header line {"format": "gesturegru-motion-stream", "version": 1, "fps", "columns",
//             "representation", "model", "iteration"} then one line per frame
//             {"frame": i, "time": i / fps, "values": [...]} in the representation's columns
//             (as predict's npy: root positions in the BVH's unit, exponential maps in radians),
//             each value with 9 significant digits (a float read back exactly);
//   "raw-f32" frames x dims float32, little-endian, no header (the columns as jsonl's; for programs).
#pragma once

#include <ostream>
#include <string>

#include "gesturegru/motion/expmap_representation.h"
#include "gesturegru/train/stream_predictor.h"

namespace gesturegru::train {

// The "Frames:" value of a streamed BVH header: the largest 32-bit count, like the WAV size
// placeholders of piped audio. A reader that trusts it reads until the end of the stream.
inline constexpr const char* kBvhUnknownFrames = "2147483647";

class MotionStreamWriter : public MotionSink {
 public:
  // ConfigError for a format other than the three above, or "bvh" with a model whose
  // representation has no BVH skeleton. `name` names the output in errors. Writes the header
  // (bvh, jsonl) at once.
  MotionStreamWriter(std::ostream& out, std::string name, const std::string& format, const TrainedModel& model);
  // RuntimeFailure naming the output when writing fails (e.g. the reader closed the pipe).
  void write(const motion::FrameMatrix& frames, long long first) override;

 private:
  void flush();

  std::ostream& out_;
  std::string name_;
  std::string format_;
  double fps_ = 50.0;
  const motion::ExpmapRepresentation* expmap_ = nullptr;
  motion::ExpmapRepresentation::DecodeState state_;
  Eigen::MatrixXd channels_;  // F x C: BVH channel values of one write
  std::string text_;          // one write's bytes
};

}  // namespace gesturegru::train
