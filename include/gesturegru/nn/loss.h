// Losses on rows of frames (one frame per row, any row order; prediction and target same shape).
#pragma once

#include "gesturegru/nn/tensor.h"

namespace gesturegru::nn {

// Training loss (Martinez): mean over all N x D elements of (prediction - target)^2, in whatever
// space the arguments are (normalised for training). Writes dL/dprediction = 2 (p - t) / (N D) into
// *d_prediction when non-null. Computed in double.
template <class T>
T mse_loss(const Matrix<T>& prediction, const Matrix<T>& target, Matrix<T>* d_prediction);

// Velocity term (beyond the paper): prediction and target are W*S x D, the S frames of each of W
// windows consecutive. With v_j = x_j - x_{j-1} inside a window (j = 1..S-1),
//   L = sum over windows, j, columns of (v_j(prediction) - v_j(target))^2 / (W (S-1) D).
// Adds weight * dL/dprediction to *d_prediction (same shape; accumulates, +=) when non-null and
// returns L. ConfigError for mismatched shapes or S < 2. Computed in double.
template <class T>
T velocity_loss(const Matrix<T>& prediction, const Matrix<T>& target, int steps, T weight, Matrix<T>* d_prediction);

// The paper's "angle loss" (reported, not trained on) is metrics::AngleLoss (metrics/window_metrics.h):
// it needs the representation's angle columns, which this module does not know.

}  // namespace gesturegru::nn
