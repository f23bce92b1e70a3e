// Single-threaded matrix product with packing buffers that are allocated once.
//
// Eigen's `C.noalias() = A * B` allocates its packing buffers on every call when they exceed
// EIGEN_STACK_ALLOCATION_LIMIT (128 KiB) and starts its own OpenMP team when it thinks the product
// is large enough. Inside the recurrent time loop both are unwanted: the loop's products are small
// (B = 16 rows), split across threads by us, and run once per step. This wrapper runs Eigen 3.4's
// GEMM kernel (general_matrix_matrix_product) through the chosen instruction-set level's kernel
// table (kernels.h) with a blocking object allocated by reserve(), so run() never allocates and
// never forks.
#pragma once

#include "common.h"
#include "kernels.h"

#include <Eigen/Core>

#include <algorithm>
#include <memory>
#include <vector>

namespace gesturegru::nn::detail {

// C (m x n, row-major, leading dimension ldc) += alpha * A (m x k) * B (k x n); A and B are
// row-major (Eigen::RowMajor) or column-major (Eigen::ColMajor) with leading dimensions lda, ldb.
template <class T, int LhsOrder, int RhsOrder>
class Gemm {
 public:
  Gemm() = default;
  Gemm(Gemm&& o) noexcept { *this = std::move(o); }
  Gemm& operator=(Gemm&& o) noexcept {
    std::swap(plan_, o.plan_);
    std::swap(kernels_, o.kernels_);
    std::swap(m_, o.m_);
    std::swap(n_, o.n_);
    std::swap(k_, o.k_);
    return *this;
  }
  ~Gemm() {
    if (plan_) kernels_->gemm_destroy(plan_);
  }

  // Sizes the packing buffers for products up to m x n x k (smaller ones reuse them).
  void reserve(Eigen::Index m, Eigen::Index n, Eigen::Index k) {
    if (plan_ && m <= m_ && n <= n_ && k <= k_) return;
    m_ = std::max(m, m_);
    n_ = std::max(n, n_);
    k_ = std::max(k, k_);
    if (plan_) kernels_->gemm_destroy(plan_);
    plan_ = nullptr;
    plan_ = kernels_->gemm_create(m_, n_, k_);
  }

  void run(Eigen::Index m, Eigen::Index n, Eigen::Index k, const T* a, Eigen::Index lda, const T* b,
           Eigen::Index ldb, T* c, Eigen::Index ldc, T alpha) {
    if (m == 0 || n == 0 || k == 0) return;
    eigen_assert(plan_ && m <= m_ && n <= n_ && k <= k_);
    kernels_->gemm_run(plan_, gemm_order<LhsOrder, RhsOrder>(), m, n, k, a, lda, b, ldb, c, ldc, alpha);
  }

 private:
  void* plan_ = nullptr;  // the level's blocking object (its packing buffers)
  const KernelTable<T>* kernels_ = &kernels<T>();
  Eigen::Index m_ = 0, n_ = 0, k_ = 0;
};

// Helpers for Eigen blocks / maps of row-major matrices: C (+)= alpha * A * B.
template <class T, class GemmT, class A, class B, class C>
void gemm_rm(GemmT& gemm, const A& a, const B& b, C&& c, T alpha, bool accumulate) {
  eigen_assert(a.cols() == b.rows() && c.rows() == a.rows() && c.cols() == b.cols());
  if (!accumulate) c.setZero();
  gemm.run(a.rows(), b.cols(), a.cols(), a.data(), a.outerStride(), b.data(), b.outerStride(), c.data(),
           c.outerStride(), alpha);
}

// One thread's GEMMs for the three operand-order combinations used by the whole-sequence products.
template <class T>
struct ThreadGemms {
  Gemm<T, Eigen::RowMajor, Eigen::RowMajor> rr;
  Gemm<T, Eigen::RowMajor, Eigen::ColMajor> rc;
  Gemm<T, Eigen::ColMajor, Eigen::RowMajor> cr;

  template <int LhsOrder, int RhsOrder>
  Gemm<T, LhsOrder, RhsOrder>& get() {
    if constexpr (LhsOrder == Eigen::RowMajor && RhsOrder == Eigen::RowMajor) {
      return rr;
    } else if constexpr (LhsOrder == Eigen::RowMajor) {
      return rc;
    } else {
      static_assert(RhsOrder == Eigen::RowMajor, "no column-major x column-major product is used");
      return cr;
    }
  }
};

// Products below this many multiply-adds run on one thread (a fork/join costs more).
constexpr double kMinParallelMacs = 4e6;

// C (m x n, row-major, ldc) (+)= alpha * A (m x k) * B (k x n), the larger of C's two dimensions
// divided among `team` threads in chunks aligned to 16. Call outside any parallel region; each
// thread uses its own packing buffers from `plans` (grown on first use, then reused).
template <class T, int LhsOrder, int RhsOrder>
void parallel_gemm(std::vector<ThreadGemms<T>>& plans, int team, Eigen::Index m, Eigen::Index n, Eigen::Index k,
                   const T* a, Eigen::Index lda, const T* b, Eigen::Index ldb, T* c, Eigen::Index ldc, T alpha,
                   bool accumulate) {
  if (m == 0 || n == 0) return;
  if (static_cast<double>(m) * n * k < kMinParallelMacs) team = 1;
  if (static_cast<int>(plans.size()) < team) plans.resize(team);
  const bool split_rows = m >= n;
  const Eigen::Index extent = split_rows ? m : n;
  auto work = [&](int i, int parts) {
    Eigen::Index per = (extent + parts - 1) / parts;
    per = (per + 15) / 16 * 16;
    const Eigen::Index begin = std::min(extent, i * per), end = std::min(extent, begin + per);
    if (begin >= end) return;
    const Eigen::Index len = end - begin;
    const Eigen::Index mm = split_rows ? len : m, nn = split_rows ? n : len;
    const T* aa = a;
    const T* bb = b;
    T* cc = c;
    if (split_rows) {
      aa += LhsOrder == Eigen::RowMajor ? begin * lda : begin;
      cc += begin * ldc;
    } else {
      bb += RhsOrder == Eigen::RowMajor ? begin : begin * ldb;
      cc += begin;
    }
    if (!accumulate) {
      for (Eigen::Index r = 0; r < mm; ++r) std::fill(cc + r * ldc, cc + r * ldc + nn, T(0));
    }
    if (k == 0) return;
    auto& gemm = plans[i].template get<LhsOrder, RhsOrder>();
    gemm.reserve(mm, nn, k);
    gemm.run(mm, nn, k, aa, lda, bb, ldb, cc, ldc, alpha);
  };
  if (team <= 1) {
    work(0, 1);
    return;
  }
#pragma omp parallel num_threads(team)
  work(thread_index(), team_count());
}

// A fixed left operand packed once for many products (the recurrent weights during one forward or
// backward pass). In Eigen's column-major terms the product is
//   out^T (N x M) (+)= alpha * L (N x K) * R (K x M),
// where L is the weight matrix (storage order LhsOrder, leading dimension ldl), R = activations^T
// (column-major, i.e. the activations row-major M x K with leading dimension ldr) and out^T is
// column-major (the output row-major M x N with leading dimension ldo). Only rows [r0, r0 + nr) of
// L are packed (one thread's hidden units); per product only the small R block is packed, so the
// weights are not re-packed every time step as a plain GEMM call would do.
template <class T, int LhsOrder>
class PackedLhs {
 public:
  static constexpr Eigen::Index kDepthBlock = 256;  // k-block: R's packed block (kc x M) stays in L1

  void pack(const T* l, Eigen::Index ldl, Eigen::Index r0, Eigen::Index nr, Eigen::Index depth) {
    r0_ = r0;
    nr_ = nr;
    depth_ = depth;
    offsets_.clear();
    Eigen::Index total = 0;
    for (Eigen::Index k2 = 0; k2 < depth; k2 += kDepthBlock) {
      offsets_.push_back(total);
      const Eigen::Index kc = std::min(kDepthBlock, depth - k2);
      total += (nr * kc + 15) / 16 * 16;  // keep every block 64-byte aligned
    }
    if (static_cast<Eigen::Index>(packed_.size()) < total) packed_.resize(total);
    if (nr == 0) return;
    for (size_t b = 0; b < offsets_.size(); ++b) {
      const Eigen::Index k2 = static_cast<Eigen::Index>(b) * kDepthBlock;
      kernels_->pack_lhs(packed_.data() + offsets_[b], LhsOrder == Eigen::RowMajor, l, ldl, r0, nr, k2,
                         std::min(kDepthBlock, depth - k2));
    }
  }

  // Sizes the R packing buffer for up to `max_cols` columns (M: the batch rows).
  void reserve_rhs(Eigen::Index max_cols) {
    const Eigen::Index need = kDepthBlock * ((max_cols + 7) / 8 * 8);
    if (static_cast<Eigen::Index>(rhs_.size()) < need) rhs_.resize(need);
  }

  // rhs_buffer: kDepthBlock * round_up(cols, 8) values for the packed R block, or null for this
  // object's own buffer (reserve_rhs); threads sharing one PackedLhs pass their own.
  void multiply(const T* r, Eigen::Index ldr, Eigen::Index cols, T* out, Eigen::Index ldo, T alpha,
                bool accumulate, T* rhs_buffer = nullptr) {
    if (!accumulate) {
      for (Eigen::Index b = 0; b < cols; ++b) std::fill(out + b * ldo + r0_, out + b * ldo + r0_ + nr_, T(0));
    }
    if (nr_ == 0 || cols == 0) return;
    T* block_b = rhs_buffer;
    if (!block_b) {
      eigen_assert(static_cast<Eigen::Index>(rhs_.size()) >= kDepthBlock * cols);
      block_b = rhs_.data();
    }
    kernels_->packed_product(out, ldo, r0_, nr_, packed_.data(), offsets_.data(),
                             static_cast<Eigen::Index>(offsets_.size()), depth_, kDepthBlock, r, ldr, cols, alpha,
                             block_b);
  }

 private:
  const KernelTable<T>* kernels_ = &kernels<T>();  // the level that lays out packed_
  PacketBuffer<T> packed_;
  PacketBuffer<T> rhs_;
  std::vector<Eigen::Index> offsets_;
  Eigen::Index r0_ = 0, nr_ = 0, depth_ = 0;
};

}  // namespace gesturegru::nn::detail
