// Subnormal floats (|x| < 2^-126 in single precision) in the model's arithmetic: Intel cores run
// every operation that reads or produces one through a slow microcode assist, which training hits
// routinely (docs/nn.md, "Subnormal floats"). MXCSR's FTZ and DAZ bits remove it; they are per
// thread, so they must be set in every thread doing the model's arithmetic: the calling thread,
// the OpenMP workers and any helper thread. The library sets them for run_training() and
// Predictor::predict() (config key nn.flush_denormals, default on); the gradient checks run in
// double and keep subnormals.
#pragma once

#include <vector>

#include "gesturegru/util/options.h"

namespace gesturegru::nn {

// Options of the model's floating-point environment (config keys "nn.*").
struct NumericsOptions {
  // FTZ + DAZ in every thread doing the model's arithmetic (off only to study the slow path).
  bool flush_denormals = true;

  static constexpr const char* kSection = "nn";
  static void register_options(util::OptionRegistry<NumericsOptions>& r);
};

// One thread's denormal handling.
struct FloatMode {
  bool flush_to_zero = false;       // results that would be subnormal become 0 (MXCSR FTZ)
  bool denormals_are_zero = false;  // subnormal inputs are read as 0 (MXCSR DAZ)
  bool flushing() const { return flush_to_zero && denormals_are_zero; }
  bool operator==(const FloatMode& o) const {
    return flush_to_zero == o.flush_to_zero && denormals_are_zero == o.denormals_are_zero;
  }
};

// Whether this build can set the mode (x86 with SSE: MXCSR); elsewhere the setters do nothing.
bool float_mode_supported();

// The calling thread's mode, and setting it.
FloatMode float_mode();
void set_float_mode(FloatMode mode);

// The mode of each thread of an OpenMP team of `threads` threads (index = omp_get_thread_num(),
// 0 = the calling thread); the OpenMP workers that the model's parallel regions use are the
// members of such teams.
std::vector<FloatMode> team_float_modes(int threads);

// Whether the arithmetic of each thread of such a team actually flushes: a subnormal input times
// one gives 0 (DAZ) and the product of two small normal floats gives 0 (FTZ). Observes the effect,
// not the register, so it also holds where the mode is set by other means.
std::vector<bool> team_flushes_subnormals(int threads);

// Sets FTZ + DAZ (flush = true) or clears them (false) on the calling thread and on every thread
// of an OpenMP team of `threads` (0: nn::num_threads(); 1: the calling thread alone, no team is
// started; threads created later by the OpenMP runtime or std::thread inherit the creating
// thread's mode); the destructor puts back the calling thread's previous mode on the same threads.
class ScopedFloatMode {
 public:
  ScopedFloatMode(bool flush, int threads = 0);
  ~ScopedFloatMode();
  ScopedFloatMode(const ScopedFloatMode&) = delete;
  ScopedFloatMode& operator=(const ScopedFloatMode&) = delete;

 private:
  FloatMode previous_;
  int threads_;
};

}  // namespace gesturegru::nn
