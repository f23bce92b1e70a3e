// Single-threaded matrix product with packing buffers that are allocated once.
//
// Eigen's `C.noalias() = A * B` allocates its packing buffers on every call when they exceed
// EIGEN_STACK_ALLOCATION_LIMIT (128 KiB) and starts its own OpenMP team when it thinks the product
// is large enough. Inside the recurrent time loop both are unwanted: the loop's products are small
// (B = 16 rows), split across threads by us, and run once per step. This wrapper calls Eigen 3.4's
// GEMM kernel (internal::general_matrix_matrix_product) directly with a blocking object whose
// buffers are allocated by reserve(), so run() never allocates and never forks.
#pragma once

#include <Eigen/Core>

#include <algorithm>
#include <memory>
#include <vector>

#ifdef _OPENMP
#include <omp.h>
#endif

namespace gesturegru::nn::detail {

// C (m x n, row-major, leading dimension ldc) += alpha * A (m x k) * B (k x n); A and B are
// row-major (Eigen::RowMajor) or column-major (Eigen::ColMajor) with leading dimensions lda, ldb.
template <class T, int LhsOrder, int RhsOrder>
class Gemm {
 public:
  // Sizes the packing buffers for products up to m x n x k (smaller ones reuse them).
  void reserve(Eigen::Index m, Eigen::Index n, Eigen::Index k) {
    if (blocking_ && m <= m_ && n <= n_ && k <= k_) return;
    m_ = std::max(m, m_);
    n_ = std::max(n, n_);
    k_ = std::max(k, k_);
    blocking_ = std::make_unique<Blocking>(m_, n_, k_, 1, true);
    blocking_->allocateAll();
  }

  void run(Eigen::Index m, Eigen::Index n, Eigen::Index k, const T* a, Eigen::Index lda, const T* b,
           Eigen::Index ldb, T* c, Eigen::Index ldc, T alpha) {
    if (m == 0 || n == 0 || k == 0) return;
    eigen_assert(blocking_ && m <= m_ && n <= n_ && k <= k_);
    Eigen::internal::general_matrix_matrix_product<Eigen::Index, T, LhsOrder, false, T, RhsOrder, false,
                                                   Eigen::RowMajor, 1>::run(m, n, k, a, lda, b, ldb, c, 1, ldc,
                                                                            alpha, *blocking_, nullptr);
  }

 private:
  using Blocking = Eigen::internal::gemm_blocking_space<Eigen::RowMajor, T, T, Eigen::Dynamic, Eigen::Dynamic,
                                                        Eigen::Dynamic, 1, false>;
  std::unique_ptr<Blocking> blocking_;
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
  {
#ifdef _OPENMP
    work(omp_get_thread_num(), omp_get_num_threads());
#else
    work(0, 1);
#endif
  }
}

}  // namespace gesturegru::nn::detail
