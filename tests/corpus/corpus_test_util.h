// Small corpora written on the fly for the corpus tests.
#pragma once

#include <cmath>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "gesturegru/audio/audio_file.h"
#include "gesturegru/corpus/synthetic.h"
#include "gesturegru/motion/bvh.h"
#include "gesturegru/motion/representation.h"

namespace gesturegru::testing {

// A tone with a slow amplitude change (so log-mel values vary), `seconds` long at 16 kHz.
inline void write_test_wav(const std::string& path, double seconds, int sample_rate = 16000, double freq = 220.0) {
  const std::size_t n = static_cast<std::size_t>(std::lround(seconds * sample_rate));
  std::vector<float> x(n);
  for (std::size_t i = 0; i < n; ++i) {
    const double t = static_cast<double>(i) / sample_rate;
    x[i] = static_cast<float>(0.3 * (0.6 + 0.4 * std::sin(2 * M_PI * 0.5 * t)) * std::sin(2 * M_PI * freq * t));
  }
  audio::write_wav(path, x, sample_rate);
}

// The synthetic skeleton with `seconds` of smooth motion at `fps`; `phase` varies the content.
inline motion::BvhMotion make_test_motion(double seconds, double fps = 50.0, double phase = 0.0) {
  motion::BvhMotion m;
  m.skeleton = corpus::synthetic_skeleton();
  m.frame_time = 1.0 / fps;
  const int frames = static_cast<int>(std::lround(seconds * fps));
  const int channels = m.skeleton.num_channels();
  m.frames.resize(frames, channels);
  for (int f = 0; f < frames; ++f) {
    for (int c = 0; c < channels; ++c) {
      m.frames(f, c) = 10.0 * std::sin(0.05 * f * (1 + c % 5) + c + phase);
    }
  }
  m.frames.col(1).array() += 95.0;
  return m;
}

inline void write_test_bvh(const std::string& path, double seconds, double fps = 50.0, double phase = 0.0) {
  motion::write_bvh(path, make_test_motion(seconds, fps, phase));
}

// Raw BVH channels resampled linearly to the requested rate: lets the corpus tests run without
// depending on the exponential-map representation's details.
class RawChannelRepresentation : public motion::MotionRepresentation {
 public:
  explicit RawChannelRepresentation(int dim) : dim_(dim) {
    for (int c = 0; c < dim; ++c) names_.push_back("ch" + std::to_string(c));
  }
  std::string kind() const override { return "raw-test"; }
  int dim() const override { return dim_; }
  const std::vector<std::string>& column_names() const override { return names_; }
  motion::FrameMatrix load(const std::string& path, double fps) const override {
    ++loads;
    const motion::BvhMotion m = motion::read_bvh(path);
    const double duration = m.num_frames() * m.frame_time;
    const int out_frames = static_cast<int>(std::floor(duration * fps + 1e-9));
    motion::FrameMatrix out(out_frames, m.frames.cols());
    for (int f = 0; f < out_frames; ++f) {
      const double pos = f / fps / m.frame_time;
      const int i = std::min(static_cast<int>(pos), m.num_frames() - 1);
      const int j = std::min(i + 1, m.num_frames() - 1);
      const double a = pos - i;
      out.row(f) = ((1 - a) * m.frames.row(i) + a * m.frames.row(j)).cast<float>();
    }
    return out;
  }
  void save(const motion::FrameMatrix&, double, const std::string&, const std::string&) const override {}
  std::vector<std::string> formats() const override { return {}; }
  nlohmann::json to_json() const override { return {{"kind", kind()}, {"dim", dim_}}; }

  mutable int loads = 0;

 private:
  int dim_;
  std::vector<std::string> names_;
};

inline std::shared_ptr<RawChannelRepresentation> raw_representation() {
  return std::make_shared<RawChannelRepresentation>(corpus::synthetic_skeleton().num_channels());
}

// Minimal RNG with the interface WindowSampler needs (splitmix64 + rejection).
class TestRng {
 public:
  explicit TestRng(std::uint64_t seed) : s_(seed) {}
  std::uint64_t next() {
    std::uint64_t z = (s_ += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  }
  std::uint64_t uniform_int(std::uint64_t n) {
    const std::uint64_t limit = ~0ull - (~0ull % n);
    for (;;) {
      const std::uint64_t v = next();
      if (v < limit) return v % n;
    }
  }

 private:
  std::uint64_t s_;
};

}  // namespace gesturegru::testing
