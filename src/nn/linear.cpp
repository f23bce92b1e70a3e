// Parameters of the fully connected layer.
#include "gesturegru/nn/linear.h"

#include "common.h"
#include "gesturegru/util/error.h"

#include <string>

namespace gesturegru::nn {

using detail::shape;

template <class T>
LinearParams<T>::LinearParams(int in, int out) : W(out, in), b(out) {
  set_zero();
}

template <class T>
void LinearParams<T>::set_zero() {
  W.setZero();
  b.setZero();
}

template <class T>
std::vector<NamedTensor<T>> LinearParams<T>::named(const std::string& prefix, const std::string& module) {
  return {NamedTensor<T>{prefix + "W", module, static_cast<int>(W.rows()), static_cast<int>(W.cols()), W.data()},
          NamedTensor<T>{prefix + "b", module, 1, static_cast<int>(b.size()), b.data()}};
}

template <class T>
Linear<T>::Linear(int in, int out) {
  if (in <= 0 || out <= 0) {
    throw ConfigError("Linear: sizes must be positive, got " + shape(out, in));
  }
  params_ = LinearParams<T>(in, out);
  grads_ = LinearParams<T>(in, out);
}

template <class T>
void Linear<T>::initialize_uniform(Rng& rng, double limit) {
  for (const auto& t : params_.named("", "")) {  // W, b
    for (Eigen::Index i = 0; i < t.size(); ++i) t.data[i] = static_cast<T>(rng.uniform(-limit, limit));
  }
}

template struct LinearParams<float>;
template struct LinearParams<double>;
template class Linear<float>;
template class Linear<double>;

}  // namespace gesturegru::nn
