// Recurrent products in bfloat16 for inference (Gru::set_arithmetic, docs/nn.md "bfloat16"):
//   out (N x M) = h (N x K) W^T (W: M x K)
// with W and h rounded to bfloat16 (round to nearest even) and float accumulation, on the
// AVX512_BF16 dot-product instruction (vdpbf16ps: 32 multiply-adds per instruction, twice the
// float FMA's 16). No Eigen here: the kernels are compiled for AVX512_BF16 while the rest of the
// library is not, and an inline Eigen function compiled for it could be the copy the linker keeps.
// Letters: N rows of h, K their length (hidden units), M outputs (rows of W), P = ceil(K / 2)
// pairs of K.
#pragma once

#include <cstdint>
#include <vector>

namespace gesturegru::nn::detail {

// Whether this CPU executes vdpbf16ps (AVX512_BF16: e.g. AMD Zen 4 and later, Intel Cooper Lake
// and Sapphire Rapids and later; not Skylake / Cascade Lake / Ice Lake servers).
bool cpu_has_bf16_dot();

// W (M x K, row-major, leading dimension ld) rounded to bfloat16, in blocks of 16 rows: block b
// holds, for each pair p < P, the 16 rows' elements (2p, 2p + 1) interleaved, i.e. the operand
// of one vdpbf16ps. Rows past M and the odd column past K are zero.
class PackedBf16 {
 public:
  void pack(const float* w, long ld, int rows, int cols);
  int rows() const { return rows_; }
  int cols() const { return cols_; }
  int blocks() const { return (rows_ + 15) / 16; }
  int pairs() const { return (cols_ + 1) / 2; }
  const std::uint16_t* block(int b) const { return data_.data() + static_cast<long>(b) * pairs() * 32; }

 private:
  int rows_ = 0, cols_ = 0;
  std::vector<std::uint16_t> data_;  // blocks() x P x 32
};

// A GRU's W_hh (3H x H) in bfloat16, one PackedBf16 per gate (H x H), and the workspace of the
// step's states: B x 2P bfloat16.
struct Bf16Recurrent {
  PackedBf16 gate[3];
  std::vector<std::uint16_t> states;
};

// hb (N x 2P, leading dimension 2P, the odd tail zero) = h (N x K, leading dimension ldh)
// rounded to bfloat16.
void round_to_bf16(std::uint16_t* hb, const float* h, int N, int K, long ldh);

// out[n][16 b + i] = sum_k hb[n][k] W[16 b + i][k] for the row blocks b in [block0, block1) of W
// (outputs past W's rows are not written); out has leading dimension ldo, hb leading dimension
// 2 * W.pairs(). Needs cpu_has_bf16_dot().
void bf16_product(float* out, long ldo, const std::uint16_t* hb, int N, const PackedBf16& w, int block0, int block1);

}  // namespace gesturegru::nn::detail
