// The bfloat16 recurrent product (bf16_product.h). Only this file is compiled for AVX512_BF16
// (the functions' target attribute); it is kept out of unity builds so that the attribute cannot
// reach another file's code.
#include "bf16_product.h"

#include <immintrin.h>

#include <cstring>

namespace gesturegru::nn::detail {

namespace {

// Round to nearest even (what vcvtne2ps2bf16 does); NaN stays a quiet NaN.
std::uint16_t to_bf16(float x) {
  std::uint32_t u;
  std::memcpy(&u, &x, sizeof u);
  if ((u & 0x7fffffffu) > 0x7f800000u) return static_cast<std::uint16_t>((u >> 16) | 0x40u);
  u += 0x7fffu + ((u >> 16) & 1u);
  return static_cast<std::uint16_t>(u >> 16);
}

#define GESTUREGRU_BF16_TARGET __attribute__((target("avx512f,avx512bw,avx512bf16")))

// One tile: R rows of hb times C blocks of W (R*C accumulators of 16 outputs each), over all P
// pairs; `valid` outputs of the last block are stored (16 = all).
template <int R, int C>
GESTUREGRU_BF16_TARGET void tile(float* out, long ldo, const std::uint16_t* hb, long ldh, const std::uint16_t* w,
                                 long block_stride, int pairs, int valid) {
  __m512 acc[R][C];
  for (int r = 0; r < R; ++r) {
    for (int c = 0; c < C; ++c) acc[r][c] = _mm512_setzero_ps();
  }
  for (int p = 0; p < pairs; ++p) {
    __m512i wv[C];
    for (int c = 0; c < C; ++c) wv[c] = _mm512_loadu_si512(w + c * block_stride + 32L * p);
    for (int r = 0; r < R; ++r) {
      std::int32_t pair;
      std::memcpy(&pair, hb + r * ldh + 2L * p, sizeof pair);
      const __m512i hv = _mm512_set1_epi32(pair);
      for (int c = 0; c < C; ++c) acc[r][c] = _mm512_dpbf16_ps(acc[r][c], (__m512bh)wv[c], (__m512bh)hv);
    }
  }
  const __mmask16 last = static_cast<__mmask16>((1u << valid) - 1u);
  for (int r = 0; r < R; ++r) {
    for (int c = 0; c < C; ++c) {
      float* o = out + r * ldo + 16 * c;
      if (c == C - 1 && valid < 16) {
        _mm512_mask_storeu_ps(o, last, acc[r][c]);
      } else {
        _mm512_storeu_ps(o, acc[r][c]);
      }
    }
  }
}

// tile<R, C> for count <= C blocks (the last group of a row of blocks may be shorter).
template <int R, int C>
GESTUREGRU_BF16_TARGET void tiles(int count, float* out, long ldo, const std::uint16_t* hb, long ldh,
                                  const std::uint16_t* w, long block_stride, int pairs, int valid) {
  if constexpr (C > 1) {
    if (count < C) return tiles<R, C - 1>(count, out, ldo, hb, ldh, w, block_stride, pairs, valid);
  }
  tile<R, C>(out, ldo, hb, ldh, w, block_stride, pairs, valid);
}

// Rows [0, rows) of hb (rows <= R) times `count` blocks of W starting at block b.
template <int R>
GESTUREGRU_BF16_TARGET void rows_times_blocks(int rows, int count, float* out, long ldo, const std::uint16_t* hb,
                                              long ldh, const PackedBf16& w, int b) {
  if constexpr (R > 1) {
    if (rows < R) return rows_times_blocks<R - 1>(rows, count, out, ldo, hb, ldh, w, b);
  }
  const int end_row = 16 * (b + count);
  const int valid = end_row > w.rows() ? 16 - (end_row - w.rows()) : 16;
  constexpr int kMaxBlocks = R <= 2 ? 6 : 3;  // R * C accumulators: at most 24 of the 32 registers
  tiles<R, kMaxBlocks>(count, out + 16L * b, ldo, hb, ldh, w.block(b), 32L * w.pairs(), w.pairs(), valid);
}

}  // namespace

bool cpu_has_bf16_dot() { return __builtin_cpu_supports("avx512bf16"); }

void PackedBf16::pack(const float* w, long ld, int rows, int cols) {
  rows_ = rows;
  cols_ = cols;
  const int P = pairs();
  data_.assign(static_cast<std::size_t>(blocks()) * P * 32, 0);
  for (int m = 0; m < rows; ++m) {
    std::uint16_t* dst = data_.data() + static_cast<long>(m / 16) * P * 32 + 2 * (m % 16);
    const float* src = w + m * ld;
    for (int k = 0; k < cols; ++k) dst[32L * (k / 2) + (k % 2)] = to_bf16(src[k]);
  }
}

void round_to_bf16(std::uint16_t* hb, const float* h, int N, int K, long ldh) {
  const int K2 = (K + 1) / 2 * 2;
  for (int n = 0; n < N; ++n) {
    for (int k = 0; k < K; ++k) hb[static_cast<long>(n) * K2 + k] = to_bf16(h[n * ldh + k]);
    if (K2 > K) hb[static_cast<long>(n) * K2 + K] = 0;
  }
}

void bf16_product(float* out, long ldo, const std::uint16_t* hb, int N, const PackedBf16& w, int block0, int block1) {
  const long ldh = 2L * w.pairs();
  // Blocks of W in groups that stay in L2 (3 blocks x P pairs x 64 bytes: 96 KB at K = 1024), each
  // group against all rows, 8 rows at a time (each weight vector loaded serves them from registers).
  const int group = N <= 2 ? 6 : 3;
  for (int b = block0; b < block1; b += group) {
    const int count = block1 - b < group ? block1 - b : group;
    for (int n = 0; n < N;) {
      const int R = N - n >= 8 ? 8 : N - n;
      rows_times_blocks<8>(R, count, out + n * ldo, ldo, hb + n * ldh, ldh, w, b);
      n += R;
    }
  }
}

}  // namespace gesturegru::nn::detail
