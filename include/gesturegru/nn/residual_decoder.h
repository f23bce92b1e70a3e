// The residual velocity decoder of Martinez et al. ("residual sup."): a GRU whose output
// projection is added to its input, y_t = x_t + W_o h_t + b_o, decoded with the sampling-based
// scheme (step-0 input = known pose, later inputs = the previous output; the gradient flows back
// through that feedback path).
#pragma once

#include "gesturegru/nn/gru.h"
#include "gesturegru/nn/linear.h"
#include "gesturegru/nn/tensor.h"

#include <memory>
#include <string>
#include <vector>

namespace gesturegru::nn {

namespace detail {
template <class T>
struct DecoderKernels;  // GEMM packing buffers of the decoder's per-step products (residual_decoder.cpp)
}  // namespace detail

// Parameter names: prefix + "gru.W_ih" ... and prefix + "out.W", prefix + "out.b".
template <class T>
class ResidualDecoder {
 public:
  ResidualDecoder(int motion_dim, int hidden);
  ~ResidualDecoder();
  ResidualDecoder(ResidualDecoder&&) noexcept;
  ResidualDecoder& operator=(ResidualDecoder&&) noexcept;
  int motion_dim() const { return out_.out(); }
  int hidden() const { return gru_.hidden(); }
  Gru<T>& gru() { return gru_; }
  const Gru<T>& gru() const { return gru_; }
  Linear<T>& out() { return out_; }
  const Linear<T>& out() const { return out_; }

  // GRU as Gru::initialize, then W_o and b_o uniform in [-0.04, 0.04) (Martinez).
  void initialize(Rng& rng);
  void zero_grad();
  // Threads of the GRU and the output products (Gru::set_threads; 0: nn::num_threads()).
  void set_threads(int n) { gru_.set_threads(n); }
  int threads() const { return gru_.threads(); }

  // h0: B x H (initial state), known_pose: B x D (step-0 input). Runs `steps` steps; afterwards
  // prediction() is steps*B x D TIME-MAJOR (row t*B + b = y_t of sequence b).
  void forward(const Matrix<T>& h0, const Matrix<T>& known_pose, int steps);
  const Matrix<T>& prediction() const { return y_; }
  // d_prediction: steps*B x D time-major. Accumulates parameter gradients; writes d_h0 (B x H) and
  // d_known_pose (B x D) when non-null.
  void backward(const Matrix<T>& d_prediction, Matrix<T>* d_h0, Matrix<T>* d_known_pose);

  std::vector<NamedTensor<T>> named_parameters(const std::string& prefix, const std::string& module);
  std::vector<NamedTensor<T>> named_gradients(const std::string& prefix, const std::string& module);

 private:
  Gru<T> gru_;
  Linear<T> out_;
  int batch_ = 0;
  int steps_ = 0;
  Matrix<T> y_;       // steps*B x D   predictions (time-major)
  Matrix<T> d_y_;     // steps*B x D   total gradient of each prediction (loss + feedback)
  Matrix<T> d_h_;     // B x H         running state gradient
  Matrix<T> d_x_;     // B x D         gradient of one step's GRU input
  std::unique_ptr<detail::DecoderKernels<T>> kernels_;
};

}  // namespace gesturegru::nn
