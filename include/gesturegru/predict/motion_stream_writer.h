// Motion frames written to a pipe as they are predicted (predict --stream), flushed after every
// write so that a reader sees each window's frames at once. Formats (docs/predict.md,
// "Streaming"): "bvh" (the header with "Frames: " kBvhUnknownFrames, the count not being known
// while the speech arrives, then one MOTION line per frame with the digits of predict's BVH
// files), "jsonl" (a header line, then one line per frame, 9 significant digits: a float reads
// back exactly) and "raw-f32" (frames x dims float32, little-endian, no header).
#pragma once

#include <ostream>
#include <string>

#include "gesturegru/motion/expmap_representation.h"
#include "gesturegru/predict/stream_predictor.h"

namespace gesturegru::predict {

// The "Frames:" value of a streamed BVH header: the largest 32-bit count, like the WAV size
// placeholders of piped audio. A reader that trusts it reads until the end of the stream.
inline constexpr const char* kBvhUnknownFrames = "2147483647";

class MotionStreamWriter : public MotionSink {
 public:
  // ConfigError for a format other than the three above, or "bvh" with a model whose
  // representation has no BVH skeleton. `name` names the output in errors. Writes the header
  // (bvh, jsonl) at once.
  MotionStreamWriter(std::ostream& out, std::string name, const std::string& format, const model::TrainedModel& model);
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

}  // namespace gesturegru::predict
