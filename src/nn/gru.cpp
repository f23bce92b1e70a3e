// GRU layer: parameters, workspaces and the checks of the public calls. Notation: B batch, T
// steps, D input features, H hidden units; sequences are time-major (row t*B + b). The time loop
// and its execution paths are in gru_loop.cpp, the gate arithmetic in gru_gates.h, the division
// among threads in gru_schedule.h.
#include "gesturegru/nn/gru.h"

#include "bf16_product.h"
#include "common.h"
#include "gru_kernels.h"
#include "gesturegru/util/error.h"

#include <cmath>
#include <iterator>
#include <string>
#include <type_traits>

namespace gesturegru::nn {

using detail::shape;

namespace {
constexpr const char* kArithmeticNames[] = {"float", "bfloat16"};  // in enum order

// m's data, or for a strided view (rare) a contiguous copy of it in `copy`: the backward kernels
// read whole rows.
template <class T>
const T* contiguous(const Eigen::Ref<const Matrix<T>>& m, Matrix<T>& copy) {
  if (m.outerStride() == m.cols()) return m.data();
  copy = m;
  return copy.data();
}
}  // namespace

std::string to_string(GruArithmetic arithmetic) { return kArithmeticNames[static_cast<int>(arithmetic)]; }

std::vector<std::string> gru_arithmetic_names() { return {std::begin(kArithmeticNames), std::end(kArithmeticNames)}; }

GruArithmetic parse_gru_arithmetic(const std::string& name) {
  for (int i = 0; i < static_cast<int>(std::size(kArithmeticNames)); ++i) {
    if (name == kArithmeticNames[i]) return static_cast<GruArithmetic>(i);
  }
  throw ConfigError("GRU arithmetic '" + name + "': expected float or bfloat16");
}

bool cpu_has_bfloat16_arithmetic() { return detail::cpu_has_bf16_dot(); }

template <class T>
Gru<T>::~Gru() = default;
template <class T>
Gru<T>::Gru(Gru&&) noexcept = default;
template <class T>
Gru<T>& Gru<T>::operator=(Gru&&) noexcept = default;

template <class T>
GruParams<T>::GruParams(int input_dim, int hidden)
    : W_ih(3 * hidden, input_dim), W_hh(3 * hidden, hidden), b_ih(3 * hidden), b_hh(3 * hidden) {
  set_zero();
}

template <class T>
void GruParams<T>::set_zero() {
  W_ih.setZero();
  W_hh.setZero();
  b_ih.setZero();
  b_hh.setZero();
}

template <class T>
std::vector<NamedTensor<T>> GruParams<T>::named(const std::string& prefix, const std::string& module) {
  auto view = [&](const char* n, T* data, Eigen::Index rows, Eigen::Index cols) {
    return NamedTensor<T>{prefix + n, module, static_cast<int>(rows), static_cast<int>(cols), data};
  };
  return {view("W_ih", W_ih.data(), W_ih.rows(), W_ih.cols()),
          view("W_hh", W_hh.data(), W_hh.rows(), W_hh.cols()),
          view("b_ih", b_ih.data(), 1, b_ih.size()), view("b_hh", b_hh.data(), 1, b_hh.size())};
}

template <class T>
Gru<T>::Gru(int input_dim, int hidden) {
  if (input_dim <= 0 || hidden <= 0) {
    throw ConfigError("GRU: input_dim and hidden must be positive, got " + std::to_string(input_dim) +
                      " and " + std::to_string(hidden));
  }
  params_ = GruParams<T>(input_dim, hidden);
  grads_ = GruParams<T>(input_dim, hidden);
  kernels_ = std::make_unique<detail::GruKernels<T>>();
}

template <class T>
void Gru<T>::initialize(Rng& rng) {
  const double k = 1.0 / std::sqrt(static_cast<double>(hidden()));
  for (const auto& t : params_.named("", "")) {  // W_ih, W_hh, b_ih, b_hh
    for (Eigen::Index i = 0; i < t.size(); ++i) t.data[i] = static_cast<T>(rng.uniform(-k, k));
  }
}

template <class T>
void Gru<T>::ensure_workspace(int batch, int max_steps) {
  if (batch <= 0 || max_steps <= 0) {
    throw ConfigError("GRU: batch and steps must be positive, got " + std::to_string(batch) + " and " +
                      std::to_string(max_steps));
  }
  const int H = hidden();
  if (batch == batch_ && max_steps <= capacity_) return;  // reuse: the common case
  const Eigen::Index rows = static_cast<Eigen::Index>(batch) * max_steps;
  gh_.resize(batch, 3 * H);
  h_.resize(rows + batch, H);
  gates_.resize(rows, 4 * H);
  dn_.resize(batch, H);
  d_h_.resize(batch, H);
  batch_ = batch;
  capacity_ = max_steps;
}

template <class T>
void Gru<T>::forward_sequence(const Matrix<T>& x, const Eigen::Ref<const Matrix<T>>& h0, int batch) {
  forward_sequence(Eigen::Map<const Matrix<T>>(x.data(), x.rows(), x.cols()), h0, batch);
}

template <class T>
void Gru<T>::forward_sequence(const Eigen::Map<const Matrix<T>>& x, const Eigen::Ref<const Matrix<T>>& h0,
                              int batch) {
  const int H = hidden();
  const Eigen::Index rows = x.rows(), cols = x.cols();
  if (cols != input_dim() || batch <= 0 || rows % batch != 0 || rows == 0) {
    throw ConfigError("GRU forward_sequence: input is " + shape(rows, cols) + ", expected (steps*" +
                      std::to_string(batch) + ") x " + std::to_string(input_dim()));
  }
  detail::check_shape("GRU forward_sequence: initial state", h0, batch, H);
  const int steps = static_cast<int>(rows / batch);
  ensure_workspace(batch, steps);
  h_.topRows(batch) = h0;
  steps_ = steps;
  input_ = x.data();  // not copied: the caller keeps x until the backward (see gru.h)
  sequence_mode_ = true;
  run_sequence();
}

template <class T>
void Gru<T>::set_arithmetic(GruArithmetic arithmetic) {
  if (arithmetic == GruArithmetic::kFloat) {
    bf16_.reset();
    return;
  }
  if constexpr (!std::is_same_v<T, float>) {
    throw ConfigError("GRU: bfloat16 arithmetic is for float layers (this one is double)");
  } else {
    if (!detail::cpu_has_bf16_dot()) {
      throw ConfigError("GRU: bfloat16 arithmetic needs a CPU with AVX512_BF16 (vdpbf16ps); this one has none");
    }
    const int H = hidden();
    auto copy = std::make_unique<detail::Bf16Recurrent>();
    for (int g = 0; g < 3; ++g) copy->gate[g].pack(params_.W_hh.data() + static_cast<Eigen::Index>(g) * H * H, H, H, H);
    bf16_ = std::move(copy);
  }
}

template <class T>
void Gru<T>::start_backward(const char* where) {
  if (bf16_) {
    throw ConfigError(std::string("GRU ") + where +
                      ": the forward ran in bfloat16 arithmetic, which is for inference only (set_arithmetic(kFloat) "
                      "to train)");
  }
  if (gates_consumed_) {
    if (!sequence_mode_) {
      throw ConfigError(std::string("GRU ") + where +
                        ": the stored gates of the steps were consumed by an earlier backward; run begin() and "
                        "the steps again");
    }
    run_sequence();  // a second backward of one forward_sequence: recompute the gates (same values)
  }
  gates_consumed_ = true;
  if (!backward_packed_) prepare_backward();
}

template <class T>
void Gru<T>::begin_backward() {
  start_backward("begin_backward");
  backward_path_ = GruPath::kBatchSplit;  // backward_step_rows follow
}

template <class T>
void Gru<T>::begin(const Eigen::Ref<const Matrix<T>>& h0, int max_steps) {
  if (h0.cols() != hidden()) {
    throw ConfigError("GRU begin: initial state is " + shape(h0.rows(), h0.cols()) + ", expected B x " +
                      std::to_string(hidden()));
  }
  ensure_workspace(static_cast<int>(h0.rows()), max_steps);
  prepare_forward();
  // The step inputs arrive one by one (the decoder's own predictions): keep copies for dW_ih.
  const Eigen::Index rows = static_cast<Eigen::Index>(capacity_) * batch_;
  if (x_.rows() != rows || x_.cols() != input_dim()) x_.resize(rows, input_dim());
  input_ = x_.data();
  sequence_mode_ = false;
  h_.topRows(batch_) = h0;
  steps_ = 0;
  max_steps_ = max_steps;
}

template <class T>
Eigen::Map<const Matrix<T>> Gru<T>::step(const Eigen::Ref<const Matrix<T>>& x_t) {
  const int B = batch_;
  if (steps_ >= max_steps_) {
    throw ConfigError("GRU step: more than the " + std::to_string(max_steps_) + " steps given to begin()");
  }
  detail::check_shape("GRU step: input", x_t, B, input_dim());
  const int t = steps_;
  x_.middleRows(static_cast<Eigen::Index>(t) * B, B) = x_t;
  auto gi = gates_.middleRows(static_cast<Eigen::Index>(t) * B, B).leftCols(3 * hidden());  // B x 3H
  // gi = x_t W_ih^T + b (W_ih row-major is W_ih^T column-major).
  gi.rowwise() = gi_bias_;
  if (single_row()) {
    // matrix-vector product, nothing packed (x_t and gi are one contiguous row)
    detail::kernels<T>().row_times_transpose(gi.data(), x_t.data(), params_.W_ih.data(), 3 * hidden(), input_dim(),
                                             true);
  } else {
    kernels_->row_gemms[0].input_step.run(B, 3 * hidden(), input_dim(), x_t.data(), x_t.outerStride(),
                                          params_.W_ih.data(), params_.W_ih.cols(), gi.data(), gi.outerStride(), T(1));
  }
  recurrent_step(t);
  forward_path_ = unit_path();
  ++steps_;
  return state(t);
}

template <class T>
void Gru<T>::end_rows(int steps) {
  if (steps < 0 || steps > max_steps_) {
    throw ConfigError("GRU end_rows: " + std::to_string(steps) + " steps, begin() allowed " + std::to_string(max_steps_));
  }
  steps_ = steps;
  forward_path_ = GruPath::kBatchSplit;  // the steps ran as step_rows
}

template <class T>
Eigen::Map<const Matrix<T>> Gru<T>::states() const {
  return Eigen::Map<const Matrix<T>>(h_.data() + static_cast<Eigen::Index>(batch_) * hidden(),
                                     static_cast<Eigen::Index>(steps_) * batch_, hidden());
}

template <class T>
Eigen::Map<const Matrix<T>> Gru<T>::state(int t) const {
  return Eigen::Map<const Matrix<T>>(h_.data() + static_cast<Eigen::Index>(t + 1) * batch_ * hidden(),
                                     batch_, hidden());
}

template <class T>
void Gru<T>::backward_step(int t, Matrix<T>& d_h, Eigen::Ref<Matrix<T>> d_x) {
  const int B = batch_, H = hidden();
  if (t < 0 || t >= steps_) {
    throw ConfigError("GRU backward_step: step " + std::to_string(t) + " outside [0, " +
                      std::to_string(steps_) + ")");
  }
  detail::check_shape("GRU backward_step: state gradient", d_h, B, H);
  detail::check_shape("GRU backward_step: input gradient", d_x, B, input_dim());
  if (t == steps_ - 1) {
    start_backward("backward_step");
    backward_path_ = unit_path();
  }
  recurrent_backward(t, d_h);
  // gi = W_ih x:  dx = dGi W_ih, with dGi = [dr~, dz~, dn~] (columns H..3H and 0..H of the step's
  // block of gates_).
  const auto dg = gates_.middleRows(static_cast<Eigen::Index>(t) * B, B);
  auto& gemm = kernels_->row_gemms[0].input_grad;
  detail::gemm_rm(gemm, dg.middleCols(H, 2 * H), params_.W_ih.topRows(2 * H), d_x, T(1), false);
  detail::gemm_rm(gemm, dg.leftCols(H), params_.W_ih.bottomRows(H), d_x, T(1), true);
}

template <class T>
void Gru<T>::backward_sequence(const Eigen::Ref<const Matrix<T>>& d_states, Matrix<T>* d_x,
                               Matrix<T>* d_h0) {
  detail::check_shape("GRU backward_sequence: state gradient", d_states, static_cast<Eigen::Index>(steps_) * batch_,
                      hidden());
  Matrix<T> copy;
  backward_impl(contiguous(d_states, copy), nullptr, d_x, d_h0);
}

template <class T>
void Gru<T>::backward_from_final(const Eigen::Ref<const Matrix<T>>& d_final, Matrix<T>* d_x,
                                 Matrix<T>* d_h0) {
  detail::check_shape("GRU backward_from_final: gradient", d_final, batch_, hidden());
  Matrix<T> copy;
  backward_impl(nullptr, contiguous(d_final, copy), d_x, d_h0);
}

template struct GruParams<float>;
template struct GruParams<double>;
template class Gru<float>;
template class Gru<double>;

}  // namespace gesturegru::nn
