// The kernels of kernels.h for one instruction-set level. This file is compiled once with the
// module (the baseline, named "x86-64" or "native", with double kernels too) and once more per x86-64 level
// by CMakeLists.txt with -march=x86-64-vN and GESTUREGRU_KERNEL_LEVEL=vN, each level's object made
// self-contained (kernels.h says how and why).
//
// Eigen version: the GEMM and GEBP calls use Eigen 3.4's internal interface (general_matrix_
// matrix_product, gemm_blocking_space, gebp_traits, gebp_kernel, gemm_pack_lhs / gemm_pack_rhs,
// blas_data_mapper), which changes between versions: CMakeLists.txt accepts only Eigen 3.4.x and
// the static_assert repeats the check.
#include "gru_gates.h"
#include "kernels.h"

#include <Eigen/Core>

static_assert(EIGEN_WORLD_VERSION == 3 && EIGEN_MAJOR_VERSION == 4,
              "src/nn/kernels_impl.cpp uses Eigen 3.4's internal GEMM interface; adapt it to this Eigen version");

#define GESTUREGRU_EXPORT __attribute__((visibility("default")))

namespace gesturegru::nn::detail {
namespace {

using Eigen::Index;

template <class T>
using Blocking = Eigen::internal::gemm_blocking_space<Eigen::RowMajor, T, T, Eigen::Dynamic, Eigen::Dynamic,
                                                      Eigen::Dynamic, 1, false>;

template <class T>
void* gemm_create(Index m, Index n, Index k) {
  auto* blocking = new Blocking<T>(m, n, k, 1, true);
  blocking->allocateAll();
  return blocking;
}

template <class T>
void gemm_destroy(void* plan) {
  delete static_cast<Blocking<T>*>(plan);
}

template <class T, int LhsOrder, int RhsOrder>
void gemm_run_orders(Blocking<T>& blocking, Index m, Index n, Index k, const T* a, Index lda, const T* b, Index ldb,
                     T* c, Index ldc, T alpha) {
  Eigen::internal::general_matrix_matrix_product<Index, T, LhsOrder, false, T, RhsOrder, false, Eigen::RowMajor,
                                                 1>::run(m, n, k, a, lda, b, ldb, c, 1, ldc, alpha, blocking, nullptr);
}

template <class T>
void gemm_run(void* plan, GemmOrder order, Index m, Index n, Index k, const T* a, Index lda, const T* b, Index ldb,
              T* c, Index ldc, T alpha) {
  auto& blocking = *static_cast<Blocking<T>*>(plan);
  switch (order) {
    case GemmOrder::kRowRow:
      return gemm_run_orders<T, Eigen::RowMajor, Eigen::RowMajor>(blocking, m, n, k, a, lda, b, ldb, c, ldc, alpha);
    case GemmOrder::kRowCol:
      return gemm_run_orders<T, Eigen::RowMajor, Eigen::ColMajor>(blocking, m, n, k, a, lda, b, ldb, c, ldc, alpha);
    case GemmOrder::kColRow:
      return gemm_run_orders<T, Eigen::ColMajor, Eigen::RowMajor>(blocking, m, n, k, a, lda, b, ldb, c, ldc, alpha);
  }
}

// GEBP pieces of PackedLhs: L packed once, the small R block per product.
template <class T>
struct Gebp {
  using Traits = Eigen::internal::gebp_traits<T, T>;
  template <int Order>
  using LhsMapper = Eigen::internal::const_blas_data_mapper<T, Index, Order>;
  template <int Order>
  using PackLhs = Eigen::internal::gemm_pack_lhs<T, Index, LhsMapper<Order>, Traits::mr, Traits::LhsProgress,
                                                 typename Traits::LhsPacket4Packing, Order>;
  using RhsMapper = Eigen::internal::const_blas_data_mapper<T, Index, Eigen::ColMajor>;
  using ResMapper = Eigen::internal::blas_data_mapper<T, Index, Eigen::ColMajor, Eigen::Unaligned, 1>;
  using PackRhs = Eigen::internal::gemm_pack_rhs<T, Index, RhsMapper, Traits::nr, Eigen::ColMajor>;
  using Kernel = Eigen::internal::gebp_kernel<T, T, Index, ResMapper, Traits::mr, Traits::nr, false, false>;
  // kernels.h sizes each packed R block for up to 8 columns of padding.
  static_assert(Traits::nr <= 8, "the packed R block holds round_up(cols, 8) columns");
};

template <class T>
void pack_lhs(T* packed, bool lhs_row_major, const T* l, Index ldl, Index r0, Index nr, Index k2, Index kc) {
  using G = Gebp<T>;
  if (lhs_row_major) {
    typename G::template PackLhs<Eigen::RowMajor>()(packed, typename G::template LhsMapper<Eigen::RowMajor>(l, ldl)
                                                                .getSubMapper(r0, k2), kc, nr);
  } else {
    typename G::template PackLhs<Eigen::ColMajor>()(packed, typename G::template LhsMapper<Eigen::ColMajor>(l, ldl)
                                                                .getSubMapper(r0, k2), kc, nr);
  }
}

template <class T>
void packed_product(T* out, Index ldo, Index r0, Index nr, const T* packed, const Index* offsets, Index blocks,
                    Index depth, Index depth_block, const T* r, Index ldr, Index cols, T alpha, T* rhs_buffer) {
  using G = Gebp<T>;
  typename G::RhsMapper rhs(r, ldr);
  typename G::ResMapper res(out, ldo, 1);
  typename G::PackRhs pack_rhs;
  typename G::Kernel gebp;
  for (Index b = 0; b < blocks; ++b) {
    const Index k2 = b * depth_block;
    const Index kc = std::min(depth_block, depth - k2);
    pack_rhs(rhs_buffer, rhs.getSubMapper(k2, 0), kc, cols);
    gebp(res.getSubMapper(r0, 0), packed + offsets[b], rhs_buffer, nr, kc, cols, alpha);
  }
}

template <class T>
void row_times_transpose(T* y, const T* x, const T* w, Index n, Index k, bool accumulate) {
  Eigen::Map<RowVector<T>> out(y, n);
  const Eigen::Map<const RowVector<T>> in(x, k);
  const Eigen::Map<const Matrix<T>> weights(w, n, k);
  if (accumulate) {
    out.noalias() += in * weights.transpose();
  } else {
    out.noalias() = in * weights.transpose();
  }
}

template <class T>
constexpr KernelTable<T> table() {
  return KernelTable<T>{&gemm_create<T>,     &gemm_destroy<T>,          &gemm_run<T>,
                        &pack_lhs<T>,        &packed_product<T>,        &gru_gates_forward<T>,
                        &gru_gates_backward<T>, &row_times_transpose<T>};
}

}  // namespace
}  // namespace gesturegru::nn::detail

#define GESTUREGRU_CONCAT2(a, b) a##b
#define GESTUREGRU_CONCAT(a, b) GESTUREGRU_CONCAT2(a, b)

#ifdef GESTUREGRU_KERNEL_LEVEL
// One x86-64 level: its table is the object's only global symbol (kernel_dispatch.cpp names it).
#define GESTUREGRU_STRINGIFY2(x) #x
#define GESTUREGRU_STRINGIFY(x) GESTUREGRU_STRINGIFY2(x)
extern "C" GESTUREGRU_EXPORT const gesturegru::nn::detail::KernelLevelTable GESTUREGRU_CONCAT(
    gesturegru_kernels_x86_64_, GESTUREGRU_KERNEL_LEVEL) = {"x86-64-" GESTUREGRU_STRINGIFY(GESTUREGRU_KERNEL_LEVEL),
                                                            gesturegru::nn::detail::table<float>()};
#else
// The baseline: what the module itself is compiled for (x86-64, i.e. SSE2, or -march=native).
#ifdef GESTUREGRU_NATIVE_BUILD
#define GESTUREGRU_BASELINE_NAME "native"
#else
#define GESTUREGRU_BASELINE_NAME "x86-64"
#endif
extern "C" const gesturegru::nn::detail::KernelLevelTable gesturegru_kernels_baseline = {
    GESTUREGRU_BASELINE_NAME, gesturegru::nn::detail::table<float>()};
extern "C" const gesturegru::nn::detail::KernelTable<double> gesturegru_kernels_baseline_double =
    gesturegru::nn::detail::table<double>();
#endif
