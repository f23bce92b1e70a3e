#include "gesturegru/motion/c3d_data.h"

#include <cmath>
#include <limits>
#include <string>

#include "gesturegru/util/error.h"

namespace gesturegru::motion::c3d {

void PointData::resize(int frames, int points) {
  positions.resize(frames, 3 * points);
  residuals.resize(frames, points);
  camera_masks.resize(frames, points);
}

Data Data::read(const ByteReader& in, const DataLayout& layout, const AnalogData& analog_scaling) {
  Data d;
  const int F = layout.num_frames;
  const int P = layout.num_points;
  const int C = layout.analog_channels;
  const int S = layout.analog_samples_per_frame;
  const std::size_t frame_bytes = layout.frame_bytes();
  in.require(layout.start, frame_bytes * static_cast<std::size_t>(F),
             std::to_string(F) + " frames of " + std::to_string(frame_bytes) + " bytes");

  d.points.resize(F, P);
  d.analogs = analog_scaling;
  d.analogs.samples_per_frame = S;
  d.analogs.values.resize(static_cast<Eigen::Index>(F) * S, C);

  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double residual_scale = std::abs(layout.point_scale);
  const std::size_t word = layout.float_storage ? 4 : 2;
  for (int f = 0; f < F; ++f) {
    std::size_t at = layout.start + static_cast<std::size_t>(f) * frame_bytes;
    for (int p = 0; p < P; ++p, at += 4 * word) {
      double xyz[3];
      int residual_word;
      bool valid;
      if (layout.float_storage) {
        for (int k = 0; k < 3; ++k) xyz[k] = in.f32_at(at + 4 * k);
        const float r = in.f32_at(at + 12);
        // The float holds the integer residual word: camera mask in bits 8-15, residual in 0-7.
        valid = r >= 0.0f && std::isfinite(r);
        residual_word = valid && r < 65536.0f ? static_cast<int>(r) : 0;
      } else {
        for (int k = 0; k < 3; ++k) xyz[k] = in.i16_at(at + 2 * k) * layout.point_scale;
        residual_word = in.i16_at(at + 6);
        valid = residual_word >= 0;
      }
      if (valid) {
        for (int k = 0; k < 3; ++k) d.points.positions(f, 3 * p + k) = xyz[k];
        d.points.residuals(f, p) = (residual_word & 0xff) * residual_scale;
        d.points.camera_masks(f, p) = static_cast<std::uint8_t>((residual_word >> 8) & 0xff);
      } else {
        for (int k = 0; k < 3; ++k) d.points.positions(f, 3 * p + k) = nan;
        d.points.residuals(f, p) = -1.0;
        d.points.camera_masks(f, p) = 0;
      }
    }
    for (int s = 0; s < S; ++s) {
      const Eigen::Index row = static_cast<Eigen::Index>(f) * S + s;
      for (int c = 0; c < C; ++c, at += word) {
        double raw;
        if (layout.float_storage) {
          raw = in.f32_at(at);
        } else {
          const std::int16_t v = in.i16_at(at);
          raw = d.analogs.unsigned_integers ? static_cast<double>(static_cast<std::uint16_t>(v)) : v;
        }
        d.analogs.values(row, c) = (raw - d.analogs.offsets[c]) * d.analogs.scales[c] * d.analogs.gen_scale;
      }
    }
  }
  return d;
}

void Data::write(ByteWriter& out, double scale) const {
  const int F = points.num_frames();
  const int P = points.num_points();
  const int C = analogs.num_channels();
  const int S = analogs.samples_per_frame;
  if (C > 0 && analogs.num_samples() != static_cast<Eigen::Index>(F) * S) {
    throw DataError("C3D writer: " + std::to_string(analogs.num_samples()) + " analog samples, expected " +
                    std::to_string(F) + " frames x " + std::to_string(S) + " samples per frame");
  }
  if (static_cast<int>(analogs.scales.size()) < C || static_cast<int>(analogs.offsets.size()) < C) {
    throw DataError("C3D writer: analog scales/offsets must have one entry per channel");
  }
  const double residual_scale = std::abs(scale);
  for (int f = 0; f < F; ++f) {
    for (int p = 0; p < P; ++p) {
      const Eigen::Vector3d x = points.position(f, p);
      const bool valid = points.residuals(f, p) >= 0.0 && x.allFinite();
      if (!valid) {
        for (int k = 0; k < 3; ++k) out.f32(0.0f);
        out.f32(-1.0f);
        continue;
      }
      for (int k = 0; k < 3; ++k) out.f32(static_cast<float>(x[k]));
      long residual_byte = residual_scale > 0 ? std::lround(points.residuals(f, p) / residual_scale) : 0;
      residual_byte = residual_byte < 0 ? 0 : (residual_byte > 255 ? 255 : residual_byte);
      out.f32(static_cast<float>(points.camera_masks(f, p) * 256 + residual_byte));
    }
    for (int s = 0; s < S; ++s) {
      const Eigen::Index row = static_cast<Eigen::Index>(f) * S + s;
      for (int c = 0; c < C; ++c) {
        // Stores raw = value / (scale x gen_scale) + offset so that the scaling parameters are
        // kept and integer-valued raw samples survive exactly.
        const double factor = analogs.scales[c] * analogs.gen_scale;
        const double raw = factor != 0.0 ? analogs.values(row, c) / factor + analogs.offsets[c] : analogs.offsets[c];
        out.f32(static_cast<float>(raw));
      }
    }
  }
}

}  // namespace gesturegru::motion::c3d
