#include "gesturegru/predict/motion_stream_writer.h"

#include <cstdio>

#include <nlohmann/json.hpp>

#include "gesturegru/motion/bvh.h"
#include "gesturegru/util/error.h"

namespace gesturegru::predict {

namespace {
void append_number(std::string& out, double v, const char* format) {
  char buf[32];
  const int n = std::snprintf(buf, sizeof buf, format, v);
  out.append(buf, static_cast<std::size_t>(n));
}
}  // namespace

MotionStreamWriter::MotionStreamWriter(std::ostream& out, std::string name, const std::string& format,
                                       const model::TrainedModel& model)
    : out_(out), name_(std::move(name)), format_(format), fps_(model.config.corpus.fps) {
  const motion::MotionRepresentation& rep = *model.representation;
  if (format_ == "bvh") {
    expmap_ = dynamic_cast<const motion::ExpmapRepresentation*>(&rep);
    if (!expmap_) {
      throw ConfigError("--format bvh: the model's " + rep.kind() + " representation has no BVH skeleton; use jsonl or raw-f32");
    }
    state_ = expmap_->initial_decode_state();
    text_ = motion::format_bvh_header(expmap_->skeleton(), 1.0 / fps_, kBvhUnknownFrames);
  } else if (format_ == "jsonl") {
    const nlohmann::json header = {{"format", "gesturegru-motion-stream"},
                                   {"version", 1},
                                   {"fps", fps_},
                                   {"columns", rep.column_names()},
                                   {"representation", rep.kind()},
                                   {"model", model.path},
                                   {"iteration", model.iteration}};
    text_ = header.dump() + "\n";
  } else if (format_ != "raw-f32") {
    throw ConfigError("--format '" + format_ + "' cannot be streamed: expected " +
                      config::format_list(config::motion_stream_formats()));
  }
  flush();
}

void MotionStreamWriter::write(const motion::FrameMatrix& frames, long long first) {
  text_.clear();
  if (format_ == "bvh") {
    expmap_->decode_channels(frames, state_, channels_);
    motion::append_bvh_frames(text_, channels_);
  } else if (format_ == "jsonl") {
    for (Eigen::Index r = 0; r < frames.rows(); ++r) {
      const long long index = first + r;
      text_ += "{\"frame\":" + std::to_string(index) + ",\"time\":";
      append_number(text_, index / fps_, "%.10g");
      text_ += ",\"values\":[";
      for (Eigen::Index c = 0; c < frames.cols(); ++c) {
        if (c) text_ += ',';
        append_number(text_, frames(r, c), "%.9g");  // a float reads back exactly
      }
      text_ += "]}\n";
    }
  } else {
    static_assert(sizeof(float) == 4, "raw-f32 writes 4-byte floats");
    // Row-major floats are already frames x dims; written as little-endian (the host order here).
    text_.append(reinterpret_cast<const char*>(frames.data()), static_cast<std::size_t>(frames.size()) * sizeof(float));
  }
  flush();
}

void MotionStreamWriter::flush() {
  out_.write(text_.data(), static_cast<std::streamsize>(text_.size()));
  out_.flush();
  if (!out_) throw RuntimeFailure("writing the motion to '" + name_ + "' failed (the reader closed it, or the disk is full)");
}

}  // namespace gesturegru::predict
