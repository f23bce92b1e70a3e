// Finite-difference gradient checking for the nn tests (double precision).
//
// For every element v of every checked tensor the numerical derivative is the central difference
//   n = (L(v + eps) - L(v - eps)) / (2 eps),  eps = 1e-5,
// compared with the analytic gradient a of the same tensor. The error of one tensor is the norm
// form  ||a - n||_2 / max(||a||_2, ||n||_2, 1e-12); a tensor passes when it is below the tolerance
// (kGradientTolerance). The worst element-wise |a_i - n_i| / max(|a_i|, |n_i|, 1e-3) is reported too.
#pragma once

#include "gesturegru/nn/tensor.h"
#include "gesturegru/util/rng.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <sstream>
#include <string>
#include <vector>

namespace gesturegru::nn::testing {

// The norm-form relative error every checked tensor must stay below.
constexpr double kGradientTolerance = 1e-6;

// rows x cols, each element uniform in [-scale, scale) from `rng` (the checks' inputs and weights).
inline Matrix<double> random_matrix(Rng& rng, Eigen::Index rows, Eigen::Index cols, double scale = 1.0) {
  Matrix<double> m(rows, cols);
  for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = rng.uniform(-scale, scale);
  return m;
}

struct TensorCheck {
  std::string name;
  double relative_error = 0;   // norm form
  double worst_element = 0;    // element-wise form (floor 1e-3)
  double analytic_norm = 0;
};

struct CheckedTensor {
  std::string name;
  double* value = nullptr;           // perturbed in place
  const double* gradient = nullptr;  // analytic gradient, same layout
  Eigen::Index size = 0;
};

// `loss` must recompute the scalar loss from the current values (forward only).
inline std::vector<TensorCheck> check_gradients(const std::vector<CheckedTensor>& tensors,
                                                const std::function<double()>& loss,
                                                double eps = 1e-5) {
  std::vector<TensorCheck> out;
  for (const auto& t : tensors) {
    double diff2 = 0, a2 = 0, n2 = 0, worst = 0;
    for (Eigen::Index i = 0; i < t.size; ++i) {
      const double saved = t.value[i];
      t.value[i] = saved + eps;
      const double plus = loss();
      t.value[i] = saved - eps;
      const double minus = loss();
      t.value[i] = saved;
      const double n = (plus - minus) / (2 * eps);
      const double a = t.gradient[i];
      diff2 += (a - n) * (a - n);
      a2 += a * a;
      n2 += n * n;
      worst = std::max(worst, std::abs(a - n) / std::max({std::abs(a), std::abs(n), 1e-3}));
    }
    TensorCheck c;
    c.name = t.name;
    c.analytic_norm = std::sqrt(a2);
    c.relative_error = std::sqrt(diff2) / std::max({std::sqrt(a2), std::sqrt(n2), 1e-12});
    c.worst_element = worst;
    out.push_back(c);
  }
  return out;
}

inline std::string describe(const std::vector<TensorCheck>& checks) {
  std::ostringstream s;
  for (const auto& c : checks) {
    s << "  " << c.name << ": rel " << c.relative_error << ", worst element " << c.worst_element
      << ", |grad| " << c.analytic_norm << "\n";
  }
  return s.str();
}

inline double worst_relative_error(const std::vector<TensorCheck>& checks) {
  double w = 0;
  for (const auto& c : checks) w = std::max(w, c.relative_error);
  return w;
}

// Pairs named parameters with their gradients (same order and names).
inline std::vector<CheckedTensor> pair_tensors(const std::vector<NamedTensor<double>>& params,
                                               const std::vector<NamedTensor<double>>& grads) {
  std::vector<CheckedTensor> out;
  for (size_t i = 0; i < params.size(); ++i) {
    out.push_back({params[i].name, params[i].data, grads[i].data, params[i].size()});
  }
  return out;
}

}  // namespace gesturegru::nn::testing
