// The residual velocity decoder (B batch, T decoder steps, D motion features, H hidden units;
// sequences time-major, row t*B + b).
#include "gesturegru/nn/residual_decoder.h"

#include "common.h"
#include "gemm.h"
#include "gru_schedule.h"
#include "gesturegru/util/error.h"

#include <string>

namespace gesturegru::nn {

using detail::shape;

namespace detail {
template <class T>
struct DecoderKernels {
  std::vector<ThreadGemms<T>> sequence;  // dW_o over all steps
  struct RowGemms {                      // per row thread (batch-split decoding; the first: unsplit)
    Gemm<T, Eigen::RowMajor, Eigen::ColMajor> output;  // h_t (B x H) * W_o^T (H x D)
    Gemm<T, Eigen::RowMajor, Eigen::RowMajor> state;   // dy_t (B x D) * W_o (D x H)
  };
  std::vector<RowGemms> rows;
};
}  // namespace detail

template <class T>
ResidualDecoder<T>::ResidualDecoder(int motion_dim, int hidden)
    : gru_(motion_dim, hidden), out_(hidden, motion_dim), kernels_(std::make_unique<detail::DecoderKernels<T>>()) {}
template <class T>
ResidualDecoder<T>::~ResidualDecoder() = default;
template <class T>
ResidualDecoder<T>::ResidualDecoder(ResidualDecoder&&) noexcept = default;
template <class T>
ResidualDecoder<T>& ResidualDecoder<T>::operator=(ResidualDecoder&&) noexcept = default;

template <class T>
void ResidualDecoder<T>::initialize(Rng& rng) {
  gru_.initialize(rng);
  out_.initialize_uniform(rng, 0.04);  // Martinez: proj_w_out, proj_b_out ~ U(-0.04, 0.04)
}

template <class T>
void ResidualDecoder<T>::zero_grad() {
  gru_.zero_grad();
  out_.zero_grad();
}

template <class T>
void ResidualDecoder<T>::forward(const Matrix<T>& h0, const Matrix<T>& known_pose, int steps) {
  const int B = static_cast<int>(known_pose.rows());
  const int D = motion_dim();
  if (known_pose.cols() != D || h0.rows() != B || h0.cols() != hidden()) {
    throw ConfigError("residual decoder: known pose " + shape(known_pose.rows(), known_pose.cols()) +
                      " and initial state " + shape(h0.rows(), h0.cols()) + ", expected B x " +
                      std::to_string(D) + " and B x " + std::to_string(hidden()));
  }
  if (steps <= 0) throw ConfigError("residual decoder: steps must be positive");
  if (B != batch_ || steps != steps_) {
    y_.resize(static_cast<Eigen::Index>(steps) * B, D);
    d_y_.resize(static_cast<Eigen::Index>(steps) * B, D);
    d_h_.resize(B, hidden());
    d_x_.resize(B, D);
    batch_ = B;
    steps_ = steps;
  }
  const auto& W_o = out_.params().W;  // D x H
  const auto& b_o = out_.params().b;  // 1 x D
  gru_.begin(h0, steps);
  const int row_threads = gru_.row_threads();
  if (static_cast<int>(kernels_->rows.size()) < row_threads) kernels_->rows.resize(row_threads);
  for (auto& g : kernels_->rows) {
    g.output.reserve(B, D, hidden());
    g.state.reserve(B, hidden(), D);
  }
  if (row_threads > 1) {
    // Rows of the batch are independent sequences: each thread decodes its rows through all steps.
#pragma omp parallel num_threads(row_threads)
    detail::for_own_parts(detail::rows_of, B, row_threads, [&](int i, int b0, int nb) {
      for (int t = 0; t < steps; ++t) {
        // Sampling-based decoding: x_0 = known pose, x_t = y_{t-1}.
        const T* x = t == 0 ? known_pose.data() + static_cast<Eigen::Index>(b0) * D
                            : y_.data() + (static_cast<Eigen::Index>(t - 1) * B + b0) * D;
        gru_.step_rows(t, x, b0, nb, i);
        const T* h = gru_.state(t).data() + static_cast<Eigen::Index>(b0) * hidden();
        auto y_t = y_.middleRows(static_cast<Eigen::Index>(t) * B + b0, nb);
        // y_t = x_t + W_o h_t + b_o
        y_t = Eigen::Map<const Matrix<T>>(x, nb, D);
        y_t.rowwise() += b_o;
        kernels_->rows[i].output.run(nb, D, hidden(), h, hidden(), W_o.data(), W_o.cols(), y_t.data(), D, T(1));
      }
    });
    gru_.end_rows(steps);
    return;
  }
  for (int t = 0; t < steps; ++t) {
    // Sampling-based decoding: x_0 = known pose, x_t = y_{t-1}.
    const T* x_data = t == 0 ? known_pose.data() : y_.data() + static_cast<Eigen::Index>(t - 1) * B * D;
    const Eigen::Map<const Matrix<T>> x_t(x_data, B, D);
    const auto h_t = gru_.step(x_t);  // B x H
    auto y_t = y_.middleRows(static_cast<Eigen::Index>(t) * B, B);
    // y_t = x_t + W_o h_t + b_o
    y_t = x_t;
    y_t.rowwise() += b_o;
    if (B == 1) {
      // matrix-vector product: no packing per step
      detail::kernels<T>().row_times_transpose(y_t.data(), h_t.data(), W_o.data(), D, hidden(), true);
    } else {
      kernels_->rows[0].output.run(B, D, hidden(), h_t.data(), hidden(), W_o.data(), W_o.cols(), y_t.data(), D, T(1));
    }
  }
}

template <class T>
void ResidualDecoder<T>::backward(const Matrix<T>& d_prediction, Matrix<T>* d_h0, Matrix<T>* d_known_pose) {
  const int B = batch_;
  detail::check_shape("residual decoder backward: gradient", d_prediction, y_.rows(), y_.cols());
  const auto& W_o = out_.params().W;  // D x H
  d_y_ = d_prediction;
  d_h_.setZero();  // the last state feeds nothing but y_{T-1}
  const int row_threads = gru_.row_threads();
  if (row_threads > 1) {
    gru_.begin_backward();
    const int D = motion_dim();
#pragma omp parallel num_threads(row_threads)
    detail::for_own_parts(detail::rows_of, B, row_threads, [&](int i, int b0, int nb) {
      auto d_x = d_x_.middleRows(b0, nb);
      auto d_h = d_h_.middleRows(b0, nb);
      for (int t = steps_ - 1; t >= 0; --t) {
        auto g_y = d_y_.middleRows(static_cast<Eigen::Index>(t) * B + b0, nb);  // nb x D
        // x_{t+1} = y_t: the next step's input gradient flows back into y_t (feedback path).
        if (t + 1 < steps_) g_y += d_x;
        // y_t = x_t + W_o h_t + b_o:  dh_t += dy_t W_o
        kernels_->rows[i].state.run(nb, hidden(), D, g_y.data(), D, W_o.data(), hidden(), d_h.data(), hidden(), T(1));
        gru_.backward_step_rows(t, d_h_, b0, nb, d_x.data(), i);
        // y_t = x_t + ...: the residual path adds dy_t to dx_t.
        d_x += g_y;
      }
    });
  } else {
    for (int t = steps_ - 1; t >= 0; --t) {
      auto g_y = d_y_.middleRows(static_cast<Eigen::Index>(t) * B, B);  // B x D
      // x_{t+1} = y_t: the gradient of the next step's input flows back into y_t (feedback path).
      if (t + 1 < steps_) g_y += d_x_;
      // y_t = x_t + W_o h_t + b_o:  dh_t += dy_t W_o
      detail::gemm_rm(kernels_->rows[0].state, g_y, W_o, d_h_, T(1), true);
      // Through the GRU step: d_h_ becomes dL/dh_{t-1}, d_x_ = dL/dx_t via the gates.
      gru_.backward_step(t, d_h_, d_x_);
      // y_t = x_t + ...: the residual path adds dy_t to dx_t.
      d_x_ += g_y;
    }
  }
  gru_.finish_backward();
  // y = H W_o^T + b_o over all steps:  dW_o += dY^T H,  db_o += sum of dY rows (one product).
  const auto states = gru_.states();  // T*B x H
  detail::parallel_gemm<T, Eigen::ColMajor, Eigen::RowMajor>(kernels_->sequence, gru_.threads(), motion_dim(), hidden(),
                                                             d_y_.rows(), d_y_.data(), motion_dim(), states.data(),
                                                             hidden(), out_.grads().W.data(), hidden(), T(1), true);
  for (Eigen::Index r = 0; r < d_y_.rows(); ++r) out_.grads().b += d_y_.row(r);
  if (d_h0) *d_h0 = d_h_;
  if (d_known_pose) *d_known_pose = d_x_;
}

template <class T>
std::vector<NamedTensor<T>> ResidualDecoder<T>::named_parameters(const std::string& prefix,
                                                                 const std::string& module) {
  auto all = gru_.params().named(prefix + "gru.", module);
  for (auto& t : out_.params().named(prefix + "out.", module)) all.push_back(t);
  return all;
}

template <class T>
std::vector<NamedTensor<T>> ResidualDecoder<T>::named_gradients(const std::string& prefix,
                                                                const std::string& module) {
  auto all = gru_.grads().named(prefix + "gru.", module);
  for (auto& t : out_.grads().named(prefix + "out.", module)) all.push_back(t);
  return all;
}

template class ResidualDecoder<float>;
template class ResidualDecoder<double>;

}  // namespace gesturegru::nn
