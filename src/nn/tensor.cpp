#include "gesturegru/nn/tensor.h"

#include "common.h"
#include "gemm.h"
#include "gesturegru/util/error.h"

#ifdef _OPENMP
#include <omp.h>
#endif

namespace gesturegru::nn {

namespace {
int g_num_threads = 1;
bool g_threads_set = false;
}  // namespace

template <class T>
const NamedTensor<T>& find_tensor(const std::vector<NamedTensor<T>>& tensors, const std::string& name,
                                  const std::string& what) {
  for (const auto& t : tensors) {
    if (t.name == name) return t;
  }
  throw ConfigError(what + ": no tensor named '" + name + "'");
}

void set_num_threads(int n) {
#ifdef _OPENMP
  if (n <= 0) n = omp_get_num_procs();
#else
  n = 1;
#endif
  g_num_threads = n;
  g_threads_set = true;
  Eigen::setNbThreads(n);
}

int num_threads() {
  if (!g_threads_set) set_num_threads(0);
  return g_num_threads;
}

template <class T>
void matrix_product(const Matrix<T>& a, const Matrix<T>& b, Matrix<T>* c, int threads) {
  detail::check_shape("matrix_product: b", b, a.cols(), b.cols(), " (a's columns x b's)");
  c->resize(a.rows(), b.cols());
  std::vector<detail::ThreadGemms<T>> plans;  // packing buffers of this one product
  detail::parallel_gemm<T, Eigen::RowMajor, Eigen::RowMajor>(plans, threads > 0 ? threads : num_threads(), a.rows(),
                                                             b.cols(), a.cols(), a.data(), a.cols(), b.data(),
                                                             b.cols(), c->data(), c->cols(), T(1), false);
}

template void matrix_product(const Matrix<float>&, const Matrix<float>&, Matrix<float>*, int);
template void matrix_product(const Matrix<double>&, const Matrix<double>&, Matrix<double>*, int);

template const NamedTensor<float>& find_tensor(const std::vector<NamedTensor<float>>&, const std::string&,
                                               const std::string&);
template const NamedTensor<double>& find_tensor(const std::vector<NamedTensor<double>>&,
                                                const std::string&, const std::string&);

}  // namespace gesturegru::nn
