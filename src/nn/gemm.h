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

#include <memory>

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

}  // namespace gesturegru::nn::detail
