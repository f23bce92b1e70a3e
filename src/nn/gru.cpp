// GRU forward / backward. Notation: B batch, T steps, D input features, H hidden units; sequences
// are time-major (row t*B + b). One T*B x 4H block (gates_) holds per step first the input
// projection, then r, z, n and (W_hn h + b_hn), then (after that step's backward) the pre-activation
// gradients, so that the weight gradients of all steps are single large products in
// finish_backward() without a separate gradient buffer.
//
// The gate arithmetic is in gru_gates.h, the division among threads in gru_schedule.h; this file
// holds the products around them and the four ways to run the time loop: whole rows on one thread
// (batch 1: matrix-vector products on W_hh itself), hidden units split per thread
// (recurrent_step / recurrent_backward), batch rows split per thread (forward_rows /
// backward_rows for whole sequences, step_rows / backward_step_rows for the decoder).
// W_hh (forward) and W_hh^T (backward) are packed once per pass into GEBP panels, one set per chunk
// of hidden units (detail::PackedLhs), so a step only packs its small h / dGh block. Eigen's own
// GEMM threading is not used here.
#include "gesturegru/nn/gru.h"

#include "common.h"
#include "gemm.h"
#include "gru_gates.h"
#include "gru_schedule.h"
#include "gesturegru/util/error.h"

#include <algorithm>
#include <cmath>
#include <string>

namespace gesturegru::nn {

using detail::chunk_of;
using detail::shape;
using detail::team_count;
using detail::thread_index;

namespace {

// out += sum of the rows of `m`, row by row (contiguous, vectorised; a column-wise reduction of a
// row-major matrix would stride through memory).
template <class T, class Block>
void add_row_sums(const Block& m, Eigen::Ref<RowVector<T>> out) {
  for (Eigen::Index r = 0; r < m.rows(); ++r) out += m.row(r);
}

}  // namespace

namespace detail {
template <class T>
struct GruKernels {
  // One per chunk of hidden units (= per thread of the team).
  struct PerChunk {
    PackedLhs<T, Eigen::RowMajor> forward[3];  // rows g*H + [j0, j1) of W_hh (3H x H), one per gate
    PackedLhs<T, Eigen::ColMajor> backward;    // rows [j0, j1) of W_hh^T (H x 3H)
  };
  std::vector<PerChunk> chunks;
  Gemm<T, Eigen::RowMajor, Eigen::ColMajor> input_step;     // x_t (B x D) * W_ih^T (D x 3H)
  Gemm<T, Eigen::RowMajor, Eigen::RowMajor> input_grad;     // dGi part (B x 2H) * W_ih rows (2H x D)
  std::vector<ThreadGemms<T>> sequence;                      // whole-sequence products, per thread
  // Batch-split time loop: each thread's packed R blocks (the packed weights are shared) and its
  // small input products.
  std::vector<std::vector<T, Eigen::aligned_allocator<T>>> row_buffers;
  struct RowGemms {
    Gemm<T, Eigen::RowMajor, Eigen::ColMajor> input_step;
    Gemm<T, Eigen::RowMajor, Eigen::RowMajor> input_grad;
  };
  std::vector<RowGemms> row_gemms;
  int batch = 0;

  void reserve(int team, int B, int D, int H) {
    if (static_cast<int>(chunks.size()) >= team && batch == B) return;
    chunks.resize(std::max<size_t>(chunks.size(), team));
    row_buffers.resize(chunks.size());
    row_gemms.resize(chunks.size());
    for (auto& g : row_gemms) {
      g.input_step.reserve(B, 3 * H, D);
      g.input_grad.reserve(B, D, 2 * H);
    }
    for (auto& b : row_buffers) b.resize(PackedLhs<T, Eigen::RowMajor>::kDepthBlock * ((B + 7) / 8 * 8));
    for (auto& c : chunks) {
      for (auto& f : c.forward) f.reserve_rhs(B);
      c.backward.reserve_rhs(B);
    }
    input_step.reserve(B, 3 * H, D);
    input_grad.reserve(B, D, 2 * H);
    batch = B;
  }
};
}  // namespace detail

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
  auto fill = [&](T* data, Eigen::Index n) {
    for (Eigen::Index i = 0; i < n; ++i) data[i] = static_cast<T>(rng.uniform(-k, k));
  };
  fill(params_.W_ih.data(), params_.W_ih.size());
  fill(params_.W_hh.data(), params_.W_hh.size());
  fill(params_.b_ih.data(), params_.b_ih.size());
  fill(params_.b_hh.data(), params_.b_hh.size());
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
void Gru<T>::prepare_forward() {
  const int H = hidden();
  team_ = detail::gru_team_size(H, batch_, threads());
  kernels_->reserve(team_, batch_, input_dim(), H);
  backward_packed_ = false;
  gates_consumed_ = false;
  // b_hr and b_hz are plain additions like b_ir, b_iz; b_hn sits inside r * (...).
  gi_bias_ = params_.b_ih;
  gi_bias_.head(2 * H) += params_.b_hh.head(2 * H);
  // One row (batch 1: predict's chained decoders) runs matrix-vector products on W_hh itself.
  if (single_row()) return;
  // Pack each chunk's rows of W_hh once for all steps of this forward (see PackedLhs).
#pragma omp parallel num_threads(team_) if (team_ > 1)
  for (int i = thread_index(); i < team_; i += team_count()) {
    int j0, j1;
    chunk_of(H, team_, i, &j0, &j1);
    for (int g = 0; g < 3; ++g) {
      kernels_->chunks[i].forward[g].pack(params_.W_hh.data(), H, g * H + j0, j1 - j0, H);
    }
  }
}

template <class T>
void Gru<T>::prepare_backward() {
  const int H = hidden();
#pragma omp parallel num_threads(team_) if (team_ > 1)
  for (int i = thread_index(); i < team_; i += team_count()) {
    int j0, j1;
    chunk_of(H, team_, i, &j0, &j1);
    // W_hh^T (H x 3H) is W_hh read column-major.
    kernels_->chunks[i].backward.pack(params_.W_hh.data(), H, j0, j1 - j0, 3 * H);
  }
  backward_packed_ = true;
}

template <class T>
void Gru<T>::gates_forward(int t, int b0, int nb, int j0, int c) {
  const int B = batch_, H = hidden();
  const Eigen::Index row0 = static_cast<Eigen::Index>(t) * B + b0;  // rows b0.. of step t
  detail::gru_gates_forward(gates_.data() + row0 * 4 * H + j0, h_.data() + (row0 + B) * H + j0,
                            h_.data() + row0 * H + j0, gh_.data() + static_cast<Eigen::Index>(b0) * 3 * H + j0,
                            params_.b_hh.data() + 2 * H + j0, nb, c, H);
}

template <class T>
void Gru<T>::gates_backward(int t, Matrix<T>& d_h, int b0, int nb, int j0, int c) {
  const int B = batch_, H = hidden();
  const Eigen::Index row0 = static_cast<Eigen::Index>(t) * B + b0;
  detail::gru_gates_backward(gates_.data() + row0 * 4 * H + j0, d_h.data() + static_cast<Eigen::Index>(b0) * H + j0,
                             dn_.data() + static_cast<Eigen::Index>(b0) * H + j0, h_.data() + row0 * H + j0, nb, c, H);
}

template <class T>
bool Gru<T>::batch_split() const {
  return detail::gru_split_rows(team_, batch_);
}

template <class T>
void Gru<T>::recurrent_step(int t) {
  const int B = batch_, H = hidden();
  const auto h_prev = h_.middleRows(static_cast<Eigen::Index>(t) * B, B);  // B x H
  if (single_row()) {
    // gh = h W_hh^T as one matrix-vector product (row-major W_hh: a dot product per output; faster
    // than a one-column GEBP over packed panels, and nothing is packed per forward: docs/nn.md).
    gh_.noalias() = h_prev * params_.W_hh.transpose();
    gates_forward(t, 0, 1, 0, H);
    return;
  }
  const int team = team_;
#pragma omp parallel num_threads(team) if (team > 1)
  for (int i = thread_index(); i < team; i += team_count()) {
    int j0, j1;
    chunk_of(H, team, i, &j0, &j1);
    const int c = j1 - j0;
    if (c == 0) continue;
    // gh = h W_hh^T for this chunk's units of each gate (its rows of W_hh, packed once).
    for (auto& packed : kernels_->chunks[i].forward) packed.multiply(h_prev.data(), H, B, gh_.data(), 3 * H, T(1), false);
    gates_forward(t, 0, B, j0, c);
  }
}

template <class T>
void Gru<T>::forward_rows(int b0, int nb, T* buffer) {
  const int B = batch_, H = hidden();
  for (int t = 0; t < steps_; ++t) {
    const T* h_prev = h_.data() + (static_cast<Eigen::Index>(t) * B + b0) * H;
    // gh (nb x 3H) = h W_hh^T over all packed chunks of W_hh's rows.
    for (int i = 0; i < team_; ++i) {
      for (auto& packed : kernels_->chunks[i].forward) {
        packed.multiply(h_prev, H, nb, gh_.data() + static_cast<Eigen::Index>(b0) * 3 * H, 3 * H, T(1), false, buffer);
      }
    }
    gates_forward(t, b0, nb, 0, H);
  }
}

template <class T>
void Gru<T>::backward_rows(const T* d_states, const T* d_final, int b0, int nb, T* buffer) {
  const int B = batch_, H = hidden();
  auto d_h = d_h_.middleRows(b0, nb);  // nb x H
  for (int t = steps_ - 1; t >= 0; --t) {
    const Eigen::Index row0 = static_cast<Eigen::Index>(t) * B + b0;
    if (d_states) {
      const Eigen::Map<const Matrix<T>> external(d_states + row0 * H, nb, H);
      if (t == steps_ - 1) {
        d_h = external;
      } else {
        d_h += external;
      }
    } else if (t == steps_ - 1) {
      d_h = Eigen::Map<const Matrix<T>>(d_final + static_cast<Eigen::Index>(b0) * H, nb, H);
    }
    gates_backward(t, d_h_, b0, nb, 0, H);  // d_h <- dh z
    // dh_prev = dh z + dGh W_hh
    for (int i = 0; i < team_; ++i) {
      kernels_->chunks[i].backward.multiply(gates_.data() + row0 * 4 * H + H, 4 * H, nb,
                                            d_h_.data() + static_cast<Eigen::Index>(b0) * H, H, T(1), true, buffer);
    }
  }
}

template <class T>
void Gru<T>::forward_sequence(const Matrix<T>& x, const Eigen::Ref<const Matrix<T>>& h0, int batch) {
  forward_sequence_impl(x.data(), x.rows(), x.cols(), h0, batch);
}

template <class T>
void Gru<T>::forward_sequence(const Eigen::Map<const Matrix<T>>& x, const Eigen::Ref<const Matrix<T>>& h0,
                              int batch) {
  forward_sequence_impl(x.data(), x.rows(), x.cols(), h0, batch);
}

template <class T>
void Gru<T>::forward_sequence_impl(const T* x, Eigen::Index rows, Eigen::Index cols,
                                   const Eigen::Ref<const Matrix<T>>& h0, int batch) {
  const int H = hidden();
  if (cols != input_dim() || batch <= 0 || rows % batch != 0 || rows == 0) {
    throw ConfigError("GRU forward_sequence: input is " + shape(rows, cols) + ", expected (steps*" +
                      std::to_string(batch) + ") x " + std::to_string(input_dim()));
  }
  if (h0.rows() != batch || h0.cols() != H) {
    throw ConfigError("GRU forward_sequence: initial state is " + shape(h0.rows(), h0.cols()) +
                      ", expected " + shape(batch, H));
  }
  const int steps = static_cast<int>(rows / batch);
  ensure_workspace(batch, steps);
  h_.topRows(batch) = h0;
  steps_ = steps;
  input_ = x;  // not copied: the caller keeps x until the backward (see gru.h)
  sequence_mode_ = true;
  run_sequence();
}

template <class T>
void Gru<T>::run_sequence() {
  const int H = hidden(), batch = batch_, steps = steps_;
  prepare_forward();
  const Eigen::Index rows = static_cast<Eigen::Index>(steps) * batch;
  // Input projection of all steps at once: gi (T*B x 3H, the left columns of gates_) = x W_ih^T + b
  // (W_ih row-major is W_ih^T column-major).
  gates_.topRows(rows).leftCols(3 * H).rowwise() = gi_bias_;
  detail::parallel_gemm<T, Eigen::RowMajor, Eigen::ColMajor>(kernels_->sequence, threads(), rows, 3 * H,
                                                             input_dim(), input_, input_dim(), params_.W_ih.data(),
                                                             input_dim(), gates_.data(), 4 * H, T(1), true);
  if (batch_split()) {
#pragma omp parallel num_threads(team_)
    for (int i = thread_index(); i < team_; i += team_count()) {
      int b0, b1;
      detail::rows_of(batch, team_, i, &b0, &b1);
      if (b1 > b0) forward_rows(b0, b1 - b0, kernels_->row_buffers[i].data());
    }
  } else {
    for (int t = 0; t < steps; ++t) recurrent_step(t);
  }
}

template <class T>
void Gru<T>::start_backward(const char* where) {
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
  if (x_t.rows() != B || x_t.cols() != input_dim()) {
    throw ConfigError("GRU step: input is " + shape(x_t.rows(), x_t.cols()) + ", expected " +
                      shape(B, input_dim()));
  }
  const int t = steps_;
  x_.middleRows(static_cast<Eigen::Index>(t) * B, B) = x_t;
  auto gi = gates_.middleRows(static_cast<Eigen::Index>(t) * B, B).leftCols(3 * hidden());  // B x 3H
  // gi = x_t W_ih^T + b (W_ih row-major is W_ih^T column-major).
  gi.rowwise() = gi_bias_;
  if (single_row()) {
    gi.noalias() += x_t * params_.W_ih.transpose();  // matrix-vector product, nothing packed
  } else {
    kernels_->input_step.run(B, 3 * hidden(), input_dim(), x_t.data(), x_t.outerStride(), params_.W_ih.data(),
                             params_.W_ih.cols(), gi.data(), gi.outerStride(), T(1));
  }
  recurrent_step(t);
  ++steps_;
  return state(t);
}

template <class T>
void Gru<T>::step_rows(int t, const T* x, int b0, int nb, int thread) {
  const int B = batch_, H = hidden(), D = input_dim();
  const Eigen::Index row0 = static_cast<Eigen::Index>(t) * B + b0;
  x_.middleRows(row0, nb) = Eigen::Map<const Matrix<T>>(x, nb, D);
  // gi = x_t W_ih^T + b for these rows (the left columns of gates_).
  auto gi = gates_.middleRows(row0, nb).leftCols(3 * H);
  gi.rowwise() = gi_bias_;
  kernels_->row_gemms[thread].input_step.run(nb, 3 * H, D, x, D, params_.W_ih.data(), D, gi.data(), 4 * H, T(1));
  T* buffer = kernels_->row_buffers[thread].data();
  const T* h_prev = h_.data() + row0 * H;
  for (int i = 0; i < team_; ++i) {
    for (auto& packed : kernels_->chunks[i].forward) {
      packed.multiply(h_prev, H, nb, gh_.data() + static_cast<Eigen::Index>(b0) * 3 * H, 3 * H, T(1), false, buffer);
    }
  }
  gates_forward(t, b0, nb, 0, H);
}

template <class T>
void Gru<T>::end_rows(int steps) {
  if (steps < 0 || steps > max_steps_) {
    throw ConfigError("GRU end_rows: " + std::to_string(steps) + " steps, begin() allowed " + std::to_string(max_steps_));
  }
  steps_ = steps;
}

template <class T>
void Gru<T>::backward_step_rows(int t, Matrix<T>& d_h, int b0, int nb, T* d_x, int thread) {
  const int B = batch_, H = hidden(), D = input_dim();
  const Eigen::Index row0 = static_cast<Eigen::Index>(t) * B + b0;
  gates_backward(t, d_h, b0, nb, 0, H);  // d_h <- dh z
  // dh_prev = dh z + dGh W_hh
  const T* dg = gates_.data() + row0 * 4 * H;  // nb x 4H: [dn~, dr~, dz~, dn~ * r]
  T* buffer = kernels_->row_buffers[thread].data();
  for (int i = 0; i < team_; ++i) {
    kernels_->chunks[i].backward.multiply(dg + H, 4 * H, nb, d_h.data() + static_cast<Eigen::Index>(b0) * H, H, T(1),
                                          true, buffer);
  }
  // dx = dGi W_ih (dGi = [dr~, dz~] in columns H..3H, dn~ in columns 0..H)
  auto& gemm = kernels_->row_gemms[thread].input_grad;
  for (int b = 0; b < nb; ++b) std::fill(d_x + b * D, d_x + (b + 1) * D, T(0));
  gemm.run(nb, D, 2 * H, dg + H, 4 * H, params_.W_ih.data(), D, d_x, D, T(1));
  gemm.run(nb, D, H, dg, 4 * H, params_.W_ih.data() + 2 * H * D, D, d_x, D, T(1));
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
  if (d_h.rows() != B || d_h.cols() != H) {
    throw ConfigError("GRU backward_step: state gradient is " + shape(d_h.rows(), d_h.cols()) +
                      ", expected " + shape(B, H));
  }
  if (d_x.rows() != B || d_x.cols() != input_dim()) {
    throw ConfigError("GRU backward_step: input gradient is " + shape(d_x.rows(), d_x.cols()) +
                      ", expected " + shape(B, input_dim()));
  }
  if (t == steps_ - 1) start_backward("backward_step");
  recurrent_backward(t, d_h);
  // gi = W_ih x:  dx = dGi W_ih, with dGi = [dr~, dz~, dn~] (columns H..3H and 0..H of the step's
  // block of gates_).
  const auto dg = gates_.middleRows(static_cast<Eigen::Index>(t) * B, B);
  auto& gemm = kernels_->input_grad;
  detail::gemm_rm(gemm, dg.middleCols(H, 2 * H), params_.W_ih.topRows(2 * H), d_x, T(1), false);
  detail::gemm_rm(gemm, dg.leftCols(H), params_.W_ih.bottomRows(H), d_x, T(1), true);
}

template <class T>
void Gru<T>::recurrent_backward(int t, Matrix<T>& d_h) {
  const int B = batch_, H = hidden();
  const T* dgh = gates_.data() + static_cast<Eigen::Index>(t) * B * 4 * H + H;  // B x 3H, leading dim. 4H
  if (!backward_packed_) prepare_backward();
  const int team = team_;
#pragma omp parallel num_threads(team) if (team > 1)
  {
    for (int i = thread_index(); i < team; i += team_count()) {
      int j0, j1;
      chunk_of(H, team, i, &j0, &j1);
      const int c = j1 - j0;
      if (c == 0) continue;
      gates_backward(t, d_h, 0, B, j0, c);  // also d_h <- dh z for these units
    }
#pragma omp barrier
    for (int i = thread_index(); i < team; i += team_count()) {
      int j0, j1;
      chunk_of(H, team, i, &j0, &j1);
      const int c = j1 - j0;
      if (c == 0) continue;
      // h' = ... + z h  and  gh = W_hh h:  dh_prev = dh z + dGh W_hh  (this chunk's columns of
      // dh_prev need every unit's dGh, hence the barrier above).
      kernels_->chunks[i].backward.multiply(dgh, 4 * H, B, d_h.data(), H, T(1), true);
    }
  }
}

template <class T>
void Gru<T>::finish_backward() {
  const int H = hidden();
  const Eigen::Index rows = static_cast<Eigen::Index>(steps_) * batch_;
  const int D = input_dim(), team = threads();
  const auto dg = gates_.topRows(rows);  // T*B x 4H: [dn~, dr~, dz~, dn~ * r] per step
  const T* dgh = gates_.data() + H;      // dGh = columns H..4H (dGi: H..3H and 0..H), leading dim. 4H
  auto& plans = kernels_->sequence;
  // gh = h W_hh^T + b_hh over all steps:  dW_hh (3H x H) += dGh^T H_prev, with H_prev = h_0..h_{T-1}
  // (T*B x H, the state each step read) and dGh^T the column-major view of dGh; db_hh += sum of
  // dGh rows.
  detail::parallel_gemm<T, Eigen::ColMajor, Eigen::RowMajor>(plans, team, 3 * H, H, rows, dgh, 4 * H, h_.data(), H,
                                                             grads_.W_hh.data(), H, T(1), true);
  add_row_sums<T>(dg.middleCols(H, 3 * H), grads_.b_hh);
  // gi = x W_ih^T + b_ih:  dW_ih += dGi^T X (rows r, z from columns H..3H, rows n from 0..H),
  // db_ih += sum of dGi rows.
  detail::parallel_gemm<T, Eigen::ColMajor, Eigen::RowMajor>(plans, team, 2 * H, D, rows, dgh, 4 * H, input_, D,
                                                             grads_.W_ih.data(), D, T(1), true);
  detail::parallel_gemm<T, Eigen::ColMajor, Eigen::RowMajor>(plans, team, H, D, rows, gates_.data(), 4 * H, input_, D,
                                                             grads_.W_ih.data() + 2 * H * D, D, T(1), true);
  add_row_sums<T>(dg.middleCols(H, 2 * H), grads_.b_ih.head(2 * H));
  add_row_sums<T>(dg.leftCols(H), grads_.b_ih.tail(H));
}

template <class T>
void Gru<T>::input_gradient(Matrix<T>* d_x) {
  const int H = hidden();
  const Eigen::Index rows = static_cast<Eigen::Index>(steps_) * batch_;
  const int D = input_dim(), team = threads();
  d_x->resize(rows, D);
  auto& plans = kernels_->sequence;
  // gi = x W_ih^T of all steps:  dX = dGi W_ih as one product (two column groups of gates_:
  // [dr~, dz~] at H..3H, dn~ at 0..H).
  detail::parallel_gemm<T, Eigen::RowMajor, Eigen::RowMajor>(plans, team, rows, D, 2 * H, gates_.data() + H, 4 * H,
                                                             params_.W_ih.data(), D, d_x->data(), D, T(1), false);
  detail::parallel_gemm<T, Eigen::RowMajor, Eigen::RowMajor>(plans, team, rows, D, H, gates_.data(), 4 * H,
                                                             params_.W_ih.data() + 2 * H * D, D, d_x->data(), D, T(1),
                                                             true);
}

template <class T>
void Gru<T>::backward_impl(const T* d_states, const T* d_final, Matrix<T>* d_x, Matrix<T>* d_h0) {
  const int B = batch_, H = hidden();
  const Eigen::Index block = static_cast<Eigen::Index>(B) * H;
  // The recurrent part of backward_step without the per-step input gradient (done once below).
  start_backward("backward");
  if (batch_split()) {
#pragma omp parallel num_threads(team_)
    for (int i = thread_index(); i < team_; i += team_count()) {
      int b0, b1;
      detail::rows_of(B, team_, i, &b0, &b1);
      if (b1 > b0) backward_rows(d_states, d_final, b0, b1 - b0, kernels_->row_buffers[i].data());
    }
  } else {
    for (int t = steps_ - 1; t >= 0; --t) {
      if (t == steps_ - 1) {
        if (d_states) {
          d_h_ = Eigen::Map<const Matrix<T>>(d_states + t * block, B, H);
        } else {
          d_h_ = Eigen::Map<const Matrix<T>>(d_final, B, H);
        }
      } else if (d_states) {
        d_h_ += Eigen::Map<const Matrix<T>>(d_states + t * block, B, H);
      }
      recurrent_backward(t, d_h_);
    }
  }
  finish_backward();
  if (d_x) input_gradient(d_x);
  if (d_h0) *d_h0 = d_h_;
}

template <class T>
void Gru<T>::backward_sequence(const Eigen::Ref<const Matrix<T>>& d_states, Matrix<T>* d_x,
                               Matrix<T>* d_h0) {
  if (d_states.rows() != static_cast<Eigen::Index>(steps_) * batch_ || d_states.cols() != hidden()) {
    throw ConfigError("GRU backward_sequence: state gradient is " + shape(d_states.rows(), d_states.cols()) +
                      ", expected " + shape(static_cast<Eigen::Index>(steps_) * batch_, hidden()));
  }
  if (d_states.outerStride() != hidden()) {
    Matrix<T> copy = d_states;  // rare: a strided view; keep the kernel on contiguous memory
    backward_impl(copy.data(), nullptr, d_x, d_h0);
    return;
  }
  backward_impl(d_states.data(), nullptr, d_x, d_h0);
}

template <class T>
void Gru<T>::backward_from_final(const Eigen::Ref<const Matrix<T>>& d_final, Matrix<T>* d_x,
                                 Matrix<T>* d_h0) {
  if (d_final.rows() != batch_ || d_final.cols() != hidden()) {
    throw ConfigError("GRU backward_from_final: gradient is " + shape(d_final.rows(), d_final.cols()) +
                      ", expected " + shape(batch_, hidden()));
  }
  Matrix<T> copy;
  const T* data = d_final.data();
  if (d_final.outerStride() != hidden()) {
    copy = d_final;
    data = copy.data();
  }
  backward_impl(nullptr, data, d_x, d_h0);
}

template struct GruParams<float>;
template struct GruParams<double>;
template class Gru<float>;
template class Gru<double>;

}  // namespace gesturegru::nn
