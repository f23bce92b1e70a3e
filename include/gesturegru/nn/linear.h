// Parameters of a fully connected layer y = x W^T + b (the residual decoder's output projection,
// residual_decoder.h, which runs the products itself inside its time loop).
#pragma once

#include "gesturegru/util/rng.h"
#include "gesturegru/nn/tensor.h"

#include <string>
#include <vector>

namespace gesturegru::nn {

template <class T>
struct LinearParams {
  Matrix<T> W;     // out x in
  RowVector<T> b;  // 1 x out

  LinearParams() = default;
  LinearParams(int in, int out);
  void set_zero();
  std::vector<NamedTensor<T>> named(const std::string& prefix, const std::string& module);
};

template <class T>
class Linear {
 public:
  Linear(int in, int out);
  int out() const { return static_cast<int>(params_.W.rows()); }
  LinearParams<T>& params() { return params_; }
  const LinearParams<T>& params() const { return params_; }
  LinearParams<T>& grads() { return grads_; }
  const LinearParams<T>& grads() const { return grads_; }

  // W and b uniform in [-limit, limit), drawn W then b, row-major.
  void initialize_uniform(Rng& rng, double limit);
  void zero_grad() { grads_.set_zero(); }

 private:
  LinearParams<T> params_;
  LinearParams<T> grads_;
};

}  // namespace gesturegru::nn
