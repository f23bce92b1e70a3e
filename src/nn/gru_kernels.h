// The per-thread packing buffers of a GRU's time loop (gru_loop.cpp), owned by the layer (gru.cpp).
#pragma once

#include "gemm.h"
#include "gesturegru/nn/gru.h"

#include <algorithm>
#include <vector>

namespace gesturegru::nn {

namespace detail {
template <class T>
struct GruKernels {
  // One per chunk of hidden units (= per thread of the team).
  struct PerChunk {
    PackedLhs<T, Eigen::RowMajor> forward[3];  // rows g*H + [j0, j1) of W_hh (3H x H), one per gate
    PackedLhs<T, Eigen::ColMajor> backward;    // rows [j0, j1) of W_hh^T (H x 3H)
  };
  std::vector<PerChunk> chunks;
  std::vector<ThreadGemms<T>> sequence;                      // whole-sequence products, per thread
  // Batch-split time loop: each thread's packed R blocks (the packed weights are shared) and its
  // small input products (the first thread's also serve step() and backward_step()).
  std::vector<PacketBuffer<T>> row_buffers;
  struct RowGemms {
    Gemm<T, Eigen::RowMajor, Eigen::ColMajor> input_step;  // x_t (B x D) * W_ih^T (D x 3H)
    Gemm<T, Eigen::RowMajor, Eigen::RowMajor> input_grad;  // dGi part (B x 2H) * W_ih rows (2H x D)
  };
  std::vector<RowGemms> row_gemms;
  int batch = 0;

  void reserve(int team, int B, int D, int H) {
    if (static_cast<int>(chunks.size()) >= team && batch == B) return;
    chunks.resize(std::max<size_t>(chunks.size(), team));
    row_buffers.resize(chunks.size());
    row_gemms.resize(chunks.size());
    for (auto& g : row_gemms) {
      g.input_step.reserve(B, 3 * H, D);
      g.input_grad.reserve(B, D, 2 * H);
    }
    for (auto& b : row_buffers) b.resize(PackedLhs<T, Eigen::RowMajor>::kDepthBlock * ((B + 7) / 8 * 8));
    for (auto& c : chunks) {
      for (auto& f : c.forward) f.reserve_rhs(B);
      c.backward.reserve_rhs(B);
    }
    batch = B;
  }
};
}  // namespace detail

}  // namespace gesturegru::nn
