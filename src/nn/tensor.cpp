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

int all_cores() {
#ifdef _OPENMP
  return omp_get_num_procs();
#else
  return 1;
#endif
}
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
  n = n > 0 ? n : all_cores();
#ifndef _OPENMP
  n = 1;
#endif
  g_num_threads = n;
  g_threads_set = true;
  Eigen::setNbThreads(n);
}

int num_threads() { return g_threads_set ? g_num_threads : all_cores(); }

ScopedThreadCount::ScopedThreadCount(int n) : previous_(g_num_threads), previous_set_(g_threads_set) {
  set_num_threads(n);
}

ScopedThreadCount::~ScopedThreadCount() {
  if (previous_set_) {
    set_num_threads(previous_);
  } else {
    g_num_threads = previous_;
    g_threads_set = false;
    Eigen::setNbThreads(-1);  // Eigen's own default again (it had not been set)
  }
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
