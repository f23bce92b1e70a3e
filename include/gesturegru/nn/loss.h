// Losses on rows of frames (one frame per row, any row order; prediction and target same shape).
#pragma once

#include "gesturegru/nn/tensor.h"

namespace gesturegru::nn {

// Training loss (Martinez): mean over all N x D elements of (prediction - target)^2, in whatever
// space the arguments are (normalised for training). Writes dL/dprediction = 2 (p - t) / (N D) into
// *d_prediction when non-null. Computed in double.
template <class T>
T mse_loss(const Matrix<T>& prediction, const Matrix<T>& target, Matrix<T>* d_prediction);

// The paper's "angle loss" (reported, not trained on) is metrics::AngleLoss (metrics/window_metrics.h):
// it needs the representation's angle columns, which this module does not know.

}  // namespace gesturegru::nn
