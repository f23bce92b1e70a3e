// Basic types of the nn module: row-major Eigen matrices, named views of parameter / gradient /
// optimiser-state tensors (so that other modules can write checkpoints without knowing the model's
// internals), and the thread count used by the matrix products.
#pragma once

#include "gesturegru/util/rng.h"

#include <Eigen/Core>

#include <string>
#include <vector>

namespace gesturegru::nn {

// The layers draw their initial weights from the toolkit's Rng (util/rng.h); nn::Rng is the same
// class.
using gesturegru::Rng;

// Row-major so that one time step of a sequence batch (B rows) is one contiguous block and so that
// the tensors have the same memory order as PyTorch's.
template <class T>
using Matrix = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
// Biases are 1 x N row vectors, so `rowwise() += b` adds them to every row of a batch.
template <class T>
using RowVector = Eigen::Matrix<T, 1, Eigen::Dynamic>;

// A non-owning view of one tensor of a model (parameter, gradient or optimiser state).
// `data` points at rows*cols values in row-major order; it stays valid as long as the owning object
// lives and its shape is not changed. Biases have rows == 1.
template <class T>
struct NamedTensor {
  std::string name;    // full name, e.g. "decoder.gru.W_hh", "encoder.gru.b_ih", "decoder.out.W"
  std::string module;  // first component of the name: "encoder", "middle" or "decoder"
  int rows = 0;
  int cols = 0;
  T* data = nullptr;

  Eigen::Index size() const { return static_cast<Eigen::Index>(rows) * cols; }
  Eigen::Map<Matrix<T>> map() const { return Eigen::Map<Matrix<T>>(data, rows, cols); }
};

// Finds a tensor by name; ConfigError naming `name` (and `what`, e.g. "model parameters") if absent.
template <class T>
const NamedTensor<T>& find_tensor(const std::vector<NamedTensor<T>>& tensors, const std::string& name,
                                  const std::string& what);

// c (m x n) = a (m x k) * b (k x n) through the model's GEMM kernel at the chosen instruction-set
// level (kernel_level.h), on `threads` threads (0: num_threads()); c is resized. For measuring and
// for callers outside the layers (the layers run their products on their own workspaces).
template <class T>
void matrix_product(const Matrix<T>& a, const Matrix<T>& b, Matrix<T>* c, int threads = 0);

// The process's default thread count of the matrix products and the split recurrent kernels
// (Eigen::setNbThreads and the OpenMP team size of the nn kernels), used by every layer whose own
// count is not set (Gru / ResidualDecoder / Seq2Seq::set_threads). n <= 0 means "all cores".
// Executables set it once from their options; the library itself never changes it.
void set_num_threads(int n);
// The count set last, or every core when none was set (reading it sets nothing).
int num_threads();

// set_num_threads(n) for the lifetime of the scope; the destructor puts back the previous count
// (or "none set"). Tests use it, so that a failing assertion cannot leave its count to later tests.
class ScopedThreadCount {
 public:
  explicit ScopedThreadCount(int n);
  ~ScopedThreadCount();
  ScopedThreadCount(const ScopedThreadCount&) = delete;
  ScopedThreadCount& operator=(const ScopedThreadCount&) = delete;

 private:
  int previous_;
  bool previous_set_;
};

}  // namespace gesturegru::nn
