#include "gesturegru/nn/loss.h"

#include "common.h"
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

template <class T>
T velocity_loss(const Matrix<T>& prediction, const Matrix<T>& target, int steps, T weight, Matrix<T>* d_prediction) {
  const Eigen::Index rows = prediction.rows(), D = prediction.cols();
  if (target.rows() != rows || target.cols() != D || steps < 2 || rows == 0 || rows % steps != 0) {
    throw ConfigError("velocity_loss: prediction " + std::to_string(rows) + " x " + std::to_string(D) + ", target " +
                      std::to_string(target.rows()) + " x " + std::to_string(target.cols()) + ", " +
                      std::to_string(steps) + " frames per window (expected equal shapes, rows a multiple of the "
                      "frames, at least 2 frames)");
  }
  if (d_prediction) detail::check_shape("velocity_loss: gradient", *d_prediction, rows, D);
  const Eigen::Index windows = rows / steps;
  const double n = static_cast<double>(windows) * (steps - 1) * D;
  const T scale = static_cast<T>(2.0 / n) * weight;
  double loss = 0;
  for (Eigen::Index w = 0; w < windows; ++w) {
    for (int j = 1; j < steps; ++j) {
      const Eigen::Index r = w * steps + j;
      // e_j = v_j(p) - v_j(t);  dL/dp_j += 2 e_j / n,  dL/dp_{j-1} -= 2 e_j / n
      const auto e = (prediction.row(r) - prediction.row(r - 1)) - (target.row(r) - target.row(r - 1));
      loss += e.template cast<double>().squaredNorm();
      if (d_prediction) {
        d_prediction->row(r) += scale * e;
        d_prediction->row(r - 1) -= scale * e;
      }
    }
  }
  return static_cast<T>(loss / n);
}

template float velocity_loss(const Matrix<float>&, const Matrix<float>&, int, float, Matrix<float>*);
template double velocity_loss(const Matrix<double>&, const Matrix<double>&, int, double, Matrix<double>*);

template float mse_loss(const Matrix<float>&, const Matrix<float>&, Matrix<float>*);
template double mse_loss(const Matrix<double>&, const Matrix<double>&, Matrix<double>*);

}  // namespace gesturegru::nn
