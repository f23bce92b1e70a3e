// C3D data section: per frame, every point's x, y, z and residual word, then the frame's analog
// samples (channel fastest). Integer storage (POINT:SCALE > 0) multiplies int16 coordinates by
// the scale; float storage (scale < 0) stores floats and uses |scale| only for residuals.
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "gesturegru/motion/c3d_bytes.h"

namespace gesturegru::motion::c3d {

class PointData {
 public:
  // F x 3P: x, y, z of point p in columns 3p..3p+2, file units; NaN where the point is invalid.
  Eigen::MatrixXd positions;
  // F x P: residual (residual byte x |scale|), >= 0 for valid samples, -1 for invalid ones.
  Eigen::MatrixXd residuals;
  // F x P: bit c set when camera c+1 saw the point (high byte of the residual word).
  Eigen::Matrix<std::uint8_t, Eigen::Dynamic, Eigen::Dynamic> camera_masks;

  void resize(int frames, int points);
  int num_frames() const { return static_cast<int>(positions.rows()); }
  int num_points() const { return static_cast<int>(positions.cols() / 3); }
  bool valid(int frame, int point) const { return residuals(frame, point) >= 0.0; }
  Eigen::Vector3d position(int frame, int point) const {
    return positions.block<1, 3>(frame, 3 * point).transpose();
  }
};

class AnalogData {
 public:
  int samples_per_frame = 0;     // analog samples per point frame
  Eigen::MatrixXd values;        // (F x samples_per_frame) x C, (raw - offset) x scale x gen_scale
  // The conversion read from ANALOG:SCALE, OFFSET, GEN_SCALE, FORMAT; the writer inverts it.
  std::vector<double> scales;    // C
  std::vector<double> offsets;   // C
  double gen_scale = 1.0;
  bool unsigned_integers = false;  // ANALOG:FORMAT "UNSIGNED": raw int16 words read as 0..65535

  int num_channels() const { return static_cast<int>(values.cols()); }
  int num_samples() const { return static_cast<int>(values.rows()); }
};

// Everything the data section's layout depends on, worked out from header and parameters.
struct DataLayout {
  std::size_t start = 0;          // byte of frame 0
  int num_frames = 0;
  int num_points = 0;
  int analog_channels = 0;
  int analog_samples_per_frame = 0;
  bool float_storage = true;
  double point_scale = -1.0;      // signed POINT:SCALE
  std::size_t frame_bytes() const {
    const std::size_t words = 4 * static_cast<std::size_t>(num_points) +
                              static_cast<std::size_t>(analog_channels) * analog_samples_per_frame;
    return words * (float_storage ? 4 : 2);
  }
};

class Data {
 public:
  // `analog_scaling` supplies scales/offsets/gen_scale/unsigned_integers (its values are filled).
  // The caller has bounded layout.num_frames by the file size; this still checks every range.
  static Data read(const ByteReader& in, const DataLayout& layout, const AnalogData& analog_scaling);
  // Intel float storage; invalid points get xyz 0 and residual -1. `scale` is the negative
  // POINT:SCALE written to the header, whose magnitude quantises residuals.
  void write(ByteWriter& out, double scale) const;

  PointData points;
  AnalogData analogs;
};

}  // namespace gesturegru::motion::c3d
