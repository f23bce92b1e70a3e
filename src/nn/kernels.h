// The hot kernels of the nn module behind a table of plain functions, one table per x86-64
// instruction-set level, chosen once per process from the CPU's features (kernel_level.h).
//
// Eigen picks its SIMD packets at compile time from the target macros (__SSE2__, __AVX2__,
// __AVX512F__), so a binary built for the baseline x86-64 would run every product at SSE2 speed.
// kernels_impl.cpp is therefore compiled once per level (CMakeLists.txt: the baseline with the
// module, x86-64-v2/v3/v4 as object files of their own). Each level's object is linked
// partially and every symbol but its table made local (ld -r --force-group-allocation, objcopy
// --keep-global-symbol), so the Eigen and standard-library code that it instantiates for AVX2 or
// AVX-512 can never be merged with the baseline's copies of the same templates.
//
// Only pointers and sizes cross the table (no Eigen object), so the levels need not agree on
// Eigen's alignment. Packed buffers (GEMM blocking, packed left operands) are owned by the caller
// but laid out by the level that packs them: one object keeps one table (tables() below) for its
// whole life.
#pragma once

#include <Eigen/Core>

#include <cstddef>
#include <new>
#include <vector>

namespace gesturegru::nn::detail {

// Allocator for buffers that a level's packing writes with aligned stores: 64 bytes, the widest
// packet (AVX-512), whatever alignment this translation unit's Eigen assumes.
template <class T>
struct PacketAllocator {
  using value_type = T;
  static constexpr std::align_val_t kAlignment{64};
  PacketAllocator() = default;
  template <class U>
  PacketAllocator(const PacketAllocator<U>&) noexcept {}
  T* allocate(std::size_t n) { return static_cast<T*>(::operator new(n * sizeof(T), kAlignment)); }
  void deallocate(T* p, std::size_t) noexcept { ::operator delete(p, kAlignment); }
  template <class U>
  bool operator==(const PacketAllocator<U>&) const noexcept {
    return true;
  }
  template <class U>
  bool operator!=(const PacketAllocator<U>&) const noexcept {
    return false;
  }
};
template <class T>
using PacketBuffer = std::vector<T, PacketAllocator<T>>;

// Operand storage orders of a product C = A * B (A's order, then B's).
enum class GemmOrder { kRowRow, kRowCol, kColRow };

template <int LhsOrder, int RhsOrder>
constexpr GemmOrder gemm_order() {
  static_assert(LhsOrder == Eigen::RowMajor || RhsOrder == Eigen::RowMajor,
                "no column-major x column-major product is used");
  return LhsOrder == Eigen::RowMajor ? (RhsOrder == Eigen::RowMajor ? GemmOrder::kRowRow : GemmOrder::kRowCol)
                                     : GemmOrder::kColRow;
}

// A level's kernels for scalar T. Letters: m, n, k the product's sizes; ld* leading dimensions.
template <class T>
struct KernelTable {
  // GEMM with packing buffers for products up to m x n x k, allocated by gemm_create (once per
  // reservation, never per product).
  void* (*gemm_create)(Eigen::Index m, Eigen::Index n, Eigen::Index k);
  void (*gemm_destroy)(void* plan);
  // C (m x n, row-major, ldc) += alpha * A (m x k) * B (k x n), A and B in `order`.
  void (*gemm_run)(void* plan, GemmOrder order, Eigen::Index m, Eigen::Index n, Eigen::Index k, const T* a,
                   Eigen::Index lda, const T* b, Eigen::Index ldb, T* c, Eigen::Index ldc, T alpha);

  // PackedLhs (gemm.h): rows [r0, r0 + nr) x depth [k2, k2 + kc) of L (row- or column-major,
  // leading dimension ldl) packed into GEBP panels at `packed` (nr * kc values).
  void (*pack_lhs)(T* packed, bool lhs_row_major, const T* l, Eigen::Index ldl, Eigen::Index r0, Eigen::Index nr,
                   Eigen::Index k2, Eigen::Index kc);
  // out^T rows [r0, r0 + nr) (+)= alpha * packed L * R over `blocks` depth blocks of kDepthBlock
  // (the last one shorter, up to `depth`); packed block b starts at packed + offsets[b]. R is
  // column-major (the activations row-major, cols x depth, leading dimension ldr); each block of R
  // is packed into rhs_buffer (kDepthBlock * round_up(cols, 8) values).
  void (*packed_product)(T* out, Eigen::Index ldo, Eigen::Index r0, Eigen::Index nr, const T* packed,
                         const Eigen::Index* offsets, Eigen::Index blocks, Eigen::Index depth, Eigen::Index depth_block,
                         const T* r, Eigen::Index ldr, Eigen::Index cols, T alpha, T* rhs_buffer);

  // The GRU step's gate arithmetic (gru_gates.h has the shapes and formulas).
  void (*gates_forward)(T* gates, T* h_next, const T* h_prev, const T* gh, const T* b_hn, int N, int C, int H);
  void (*gates_backward)(T* gates, T* d_h, T* dn, const T* h_prev, int N, int C, int H);

  // y (1 x n) (+)= x (1 x k) * W^T with W row-major n x k (batch-1 decoding: a dot product per
  // output, nothing packed).
  void (*row_times_transpose)(T* y, const T* x, const T* w, Eigen::Index n, Eigen::Index k, bool accumulate);
};

// One level's name and float kernels (double, used by the gradient checks, always runs the
// baseline: its speed does not matter).
struct KernelLevelTable {
  const char* name;
  KernelTable<float> float_kernels;
};

// The chosen level's kernels (kernel_dispatch.cpp).
template <class T>
const KernelTable<T>& kernels();

// The table of a level by name, or null when it is not built into this binary or the CPU lacks it.
const KernelLevelTable* kernel_level_table(const char* name);

}  // namespace gesturegru::nn::detail
