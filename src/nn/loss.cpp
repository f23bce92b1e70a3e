#include "gesturegru/nn/loss.h"

#include "gesturegru/util/error.h"

#include <cmath>
#include <string>

namespace gesturegru::nn {

template <class T>
T mse_loss(const Matrix<T>& prediction, const Matrix<T>& target, Matrix<T>* d_prediction) {
  if (prediction.rows() != target.rows() || prediction.cols() != target.cols() || prediction.size() == 0) {
    throw ConfigError("mse_loss: prediction is " + std::to_string(prediction.rows()) + " x " +
                      std::to_string(prediction.cols()) + " but target is " + std::to_string(target.rows()) +
                      " x " + std::to_string(target.cols()));
  }
  const double n = static_cast<double>(prediction.size());
  const auto diff = (prediction - target).array();
  const double loss = diff.template cast<double>().square().sum() / n;
  // L = sum (p - t)^2 / N:  dL/dp = 2 (p - t) / N
  if (d_prediction) *d_prediction = (static_cast<T>(2.0 / n) * diff).matrix();
  return static_cast<T>(loss);
}

template float mse_loss(const Matrix<float>&, const Matrix<float>&, Matrix<float>*);
template double mse_loss(const Matrix<double>&, const Matrix<double>&, Matrix<double>*);

}  // namespace gesturegru::nn
