#include "gesturegru/nn/float_mode.h"

#include <algorithm>
#include <limits>

#include "gesturegru/nn/tensor.h"

#if defined(__SSE__) || defined(__x86_64__)
#include <xmmintrin.h>
#define GESTUREGRU_HAVE_MXCSR 1
#endif

#ifdef _OPENMP
#include <omp.h>
#endif

namespace gesturegru::nn {

void NumericsOptions::register_options(util::OptionRegistry<NumericsOptions>& r) {
  r.field("flush_denormals", &NumericsOptions::flush_denormals,
          "flush subnormal floats to zero (FTZ + DAZ) in every thread of training and prediction "
          "(off: Intel cores slow down 12-40x in training)");
}

namespace {

#ifdef GESTUREGRU_HAVE_MXCSR
constexpr unsigned kFlushToZero = 0x8000;       // MXCSR bit 15
constexpr unsigned kDenormalsAreZero = 0x0040;  // MXCSR bit 6
#endif

// Runs f(thread_index) on every thread of a team of `threads` (the caller is thread 0).
template <class F>
void on_team(int threads, F f) {
#ifdef _OPENMP
  if (threads > 1) {
#pragma omp parallel num_threads(threads)
    f(omp_get_thread_num());
    return;
  }
#endif
  (void)threads;
  f(0);
}

// The team asked for: the threads that will run the arithmetic (a later region of at most that many
// threads reuses the pool's first workers, set here), and no more: one thread starts no team.
int team_size(int threads) { return threads > 0 ? threads : num_threads(); }

}  // namespace

bool float_mode_supported() {
#ifdef GESTUREGRU_HAVE_MXCSR
  return true;
#else
  return false;
#endif
}

FloatMode float_mode() {
  FloatMode mode;
#ifdef GESTUREGRU_HAVE_MXCSR
  const unsigned csr = _mm_getcsr();
  mode.flush_to_zero = (csr & kFlushToZero) != 0;
  mode.denormals_are_zero = (csr & kDenormalsAreZero) != 0;
#endif
  return mode;
}

void set_float_mode(FloatMode mode) {
#ifdef GESTUREGRU_HAVE_MXCSR
  unsigned csr = _mm_getcsr() & ~(kFlushToZero | kDenormalsAreZero);
  if (mode.flush_to_zero) csr |= kFlushToZero;
  if (mode.denormals_are_zero) csr |= kDenormalsAreZero;
  _mm_setcsr(csr);
#else
  (void)mode;
#endif
}

std::vector<FloatMode> team_float_modes(int threads) {
  const int n = std::max(1, team_size(threads));
  std::vector<FloatMode> modes(static_cast<std::size_t>(n));
  on_team(n, [&](int t) {
    if (t < n) modes[static_cast<std::size_t>(t)] = float_mode();
  });
  return modes;
}

std::vector<bool> team_flushes_subnormals(int threads) {
  const int n = std::max(1, team_size(threads));
  std::vector<char> flushes(static_cast<std::size_t>(n), 0);
  on_team(n, [&](int t) {
    // volatile: the compiler must not fold the products at compile time (it would keep subnormals).
    volatile float subnormal = std::numeric_limits<float>::denorm_min() * 64.0f;
    volatile float one = 1.0f, small = 1e-20f;
    const float read = subnormal * one;  // DAZ: 0
    const float made = small * small;    // 1e-40 is subnormal; FTZ: 0
    if (t < n) flushes[static_cast<std::size_t>(t)] = read == 0.0f && made == 0.0f;
  });
  return std::vector<bool>(flushes.begin(), flushes.end());
}

ScopedFloatMode::ScopedFloatMode(bool flush, int threads)
    : previous_(float_mode()), threads_(std::max(1, team_size(threads))) {
  const FloatMode mode{flush, flush};
  on_team(threads_, [&](int) { set_float_mode(mode); });
}

ScopedFloatMode::~ScopedFloatMode() {
  const FloatMode mode = previous_;
  on_team(threads_, [&](int) { set_float_mode(mode); });
}

}  // namespace gesturegru::nn
