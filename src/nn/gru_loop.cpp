// GRU time loop: forward / backward and their execution paths (the layer's calls and checks are in
// gru.cpp). Notation: B batch, T steps, D input features, H hidden units; sequences
// are time-major (row t*B + b). gates_ (T*B x 4H, its three contents per step in gru.h) lets the
// weight gradients of all steps be single large products in finish_backward().
//
// The gate arithmetic is in gru_gates.h (run through the kernel table, kernels.h), the division among threads in gru_schedule.h; this file
// holds the products around them and the four ways to run the time loop (GruPath): batch 1 on one
// thread (matrix-vector products on W_hh itself), all rows on one thread, hidden units split per
// thread (recurrent_step / recurrent_backward), batch rows split per thread (row_step /
// row_backward_step for whole sequences, step_rows / backward_step_rows for the decoder).
// W_hh (forward) and W_hh^T (backward) are packed once per pass into GEBP panels, one set per chunk
// of hidden units (detail::PackedLhs), so a step only packs its small h / dGh block. Eigen's own
// GEMM threading is not used here.
#include "gesturegru/nn/gru.h"

#include "bf16_product.h"
#include "common.h"
#include "gemm.h"
#include "gru_kernels.h"
#include "gru_schedule.h"

#include <algorithm>
#include <cstdint>
#include <type_traits>

namespace gesturegru::nn {

using detail::chunk_of;
using detail::for_own_parts;
using detail::rows_of;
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

template <class T>
void Gru<T>::prepare_forward() {
  const int H = hidden();
  const auto plan = detail::gru_plan(H, batch_, threads(), path_);
  plan_path_ = plan.path;
  team_ = plan.team;
  kernels_->reserve(team_, batch_, input_dim(), H);
  backward_packed_ = false;
  gates_consumed_ = false;
  // b_hr and b_hz are plain additions like b_ir, b_iz; b_hn sits inside r * (...).
  gi_bias_ = params_.b_ih;
  gi_bias_.head(2 * H) += params_.b_hh.head(2 * H);
  if (bf16_) {  // the bfloat16 copy of W_hh stands in for the packed panels
    const std::size_t states = static_cast<std::size_t>(batch_) * 2 * bf16_->gate[0].pairs();
    if (bf16_->states.size() != states) bf16_->states.resize(states);
    return;
  }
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
  // The gates of step t: in gates_, or in the bfloat16 pass's chunk of steps (run_sequence).
  T* gates = chunk_steps_ > 0 ? chunk_gates_.data() + (static_cast<Eigen::Index>(t % chunk_steps_) * B + b0) * 4 * H
                              : gates_.data() + row0 * 4 * H;
  detail::kernels<T>().gates_forward(gates + j0, h_.data() + (row0 + B) * H + j0,
                            h_.data() + row0 * H + j0, gh_.data() + static_cast<Eigen::Index>(b0) * 3 * H + j0,
                            params_.b_hh.data() + 2 * H + j0, nb, c, H);
}

template <class T>
void Gru<T>::gates_backward(int t, Matrix<T>& d_h, int b0, int nb, int j0, int c) {
  const int B = batch_, H = hidden();
  const Eigen::Index row0 = static_cast<Eigen::Index>(t) * B + b0;
  detail::kernels<T>().gates_backward(gates_.data() + row0 * 4 * H + j0, d_h.data() + static_cast<Eigen::Index>(b0) * H + j0,
                             dn_.data() + static_cast<Eigen::Index>(b0) * H + j0, h_.data() + row0 * H + j0, nb, c, H);
}

template <class T>
GruPath Gru<T>::unit_path() const {
  return single_row() ? GruPath::kSingleRow : team_ > 1 ? GruPath::kHiddenSplit : GruPath::kSerial;
}

template <class T>
void Gru<T>::round_states_to_bf16(int t, int b0, int nb) {
  if constexpr (std::is_same_v<T, float>) {
    const int H = hidden();
    std::uint16_t* hb = bf16_->states.data() + b0 * 2 * bf16_->gate[0].pairs();
    detail::round_to_bf16(hb, h_.data() + (static_cast<Eigen::Index>(t) * batch_ + b0) * H, nb, H, H);
  }
}

template <class T>
void Gru<T>::bf16_product(int b0, int nb, int block0, int block1) {
  if constexpr (std::is_same_v<T, float>) {
    const int H = hidden();
    const std::uint16_t* hb = bf16_->states.data() + b0 * 2 * bf16_->gate[0].pairs();
    for (int g = 0; g < 3; ++g) {
      detail::bf16_product(gh_.data() + static_cast<Eigen::Index>(b0) * 3 * H + static_cast<Eigen::Index>(g) * H,
                           3 * H, hb, nb, bf16_->gate[g], block0, block1);
    }
  }
}

template <class T>
void Gru<T>::recurrent_step(int t) {
  const int B = batch_, H = hidden();
  const auto h_prev = h_.middleRows(static_cast<Eigen::Index>(t) * B, B);  // B x H
  if (bf16_) {
    // The states rounded once, then each thread's blocks of 16 units of every gate.
    const int blocks = bf16_->gate[0].blocks();
    round_states_to_bf16(t, 0, B);
#pragma omp parallel num_threads(team_) if (team_ > 1)
    for_own_parts(rows_of, blocks, team_, [&](int, int k0, int count) {
      bf16_product(0, B, k0, k0 + count);
      gates_forward(t, 0, B, 16 * k0, std::min(H, 16 * (k0 + count)) - 16 * k0);
    });
    return;
  }
  if (single_row()) {
    // gh = h W_hh^T as one matrix-vector product (row-major W_hh: a dot product per output; faster
    // than a one-column GEBP over packed panels, and nothing is packed per forward: docs/nn.md).
    detail::kernels<T>().row_times_transpose(gh_.data(), h_prev.data(), params_.W_hh.data(), 3 * H, H, false);
    gates_forward(t, 0, 1, 0, H);
    return;
  }
  const int team = team_;
#pragma omp parallel num_threads(team) if (team > 1)
  for_own_parts(chunk_of, H, team, [&](int i, int j0, int c) {
    // gh = h W_hh^T for this chunk's units of each gate (its rows of W_hh, packed once).
    for (auto& packed : kernels_->chunks[i].forward) packed.multiply(h_prev.data(), H, B, gh_.data(), 3 * H, T(1), false);
    gates_forward(t, 0, B, j0, c);
  });
}

template <class T>
void Gru<T>::row_step(int t, int b0, int nb, T* buffer) {
  const int H = hidden();
  const T* h_prev = h_.data() + (static_cast<Eigen::Index>(t) * batch_ + b0) * H;
  if (bf16_) {  // this row thread's rows of h rounded and multiplied (no other thread reads them)
    round_states_to_bf16(t, b0, nb);
    bf16_product(b0, nb, 0, bf16_->gate[0].blocks());
    gates_forward(t, b0, nb, 0, H);
    return;
  }
  // gh (nb x 3H) = h W_hh^T over all packed chunks of W_hh's rows.
  for (int i = 0; i < team_; ++i) {
    for (auto& packed : kernels_->chunks[i].forward) {
      packed.multiply(h_prev, H, nb, gh_.data() + static_cast<Eigen::Index>(b0) * 3 * H, 3 * H, T(1), false, buffer);
    }
  }
  gates_forward(t, b0, nb, 0, H);
}

template <class T>
void Gru<T>::row_backward_step(int t, Matrix<T>& d_h, int b0, int nb, T* buffer) {
  const int H = hidden();
  const Eigen::Index row0 = static_cast<Eigen::Index>(t) * batch_ + b0;
  gates_backward(t, d_h, b0, nb, 0, H);  // d_h <- dh z
  // dh_prev = dh z + dGh W_hh
  for (int i = 0; i < team_; ++i) {
    kernels_->chunks[i].backward.multiply(gates_.data() + row0 * 4 * H + H, 4 * H, nb,
                                          d_h.data() + static_cast<Eigen::Index>(b0) * H, H, T(1), true, buffer);
  }
}

template <class T>
void Gru<T>::take_state_gradient(int t, const T* d_states, const T* d_final, int b0, int nb) {
  const bool last = t == steps_ - 1;
  if (!d_states && !last) return;  // only h_T receives gradient
  const Eigen::Index row0 = static_cast<Eigen::Index>(t) * batch_ + b0, H = hidden();
  const Eigen::Map<const Matrix<T>> g(d_states ? d_states + row0 * H : d_final + b0 * H, nb, H);
  if (last) {
    d_h_.middleRows(b0, nb) = g;
  } else {
    d_h_.middleRows(b0, nb) += g;
  }
}

template <class T>
void Gru<T>::run_sequence() {
  const int H = hidden(), D = input_dim(), batch = batch_, steps = steps_;
  prepare_forward();
  forward_path_ = batch_split() ? GruPath::kBatchSplit : unit_path();
  // bfloat16 (inference only: no backward reads the gates): the input projection and the gates of
  // kInferenceChunk steps at a time in a small buffer, instead of the T*B x 4H of gates_ (105 MB
  // for an encoder batch of 32 at the paper size, written and read once per batch).
  const int chunk = bf16_ ? std::min(steps, kInferenceChunk) : steps;
  Matrix<T>& gates = bf16_ ? chunk_gates_ : gates_;
  if (bf16_) {
    chunk_steps_ = chunk;
    const Eigen::Index chunk_rows = static_cast<Eigen::Index>(chunk) * batch;
    if (chunk_gates_.rows() != chunk_rows || chunk_gates_.cols() != 4 * H) chunk_gates_.resize(chunk_rows, 4 * H);
  }
  for (int t0 = 0; t0 < steps; t0 += chunk) {
    const int t1 = std::min(steps, t0 + chunk);
    const Eigen::Index rows = static_cast<Eigen::Index>(t1 - t0) * batch;
    // Input projection of these steps at once: gi (rows x 3H, the left columns of the gates) =
    // x W_ih^T + b (W_ih row-major is W_ih^T column-major).
    gates.topRows(rows).leftCols(3 * H).rowwise() = gi_bias_;
    detail::parallel_gemm<T, Eigen::RowMajor, Eigen::ColMajor>(kernels_->sequence, threads(), rows, 3 * H, D,
                                                               input_ + static_cast<Eigen::Index>(t0) * batch * D, D,
                                                               params_.W_ih.data(), D, gates.data(), 4 * H, T(1), true);
    if (batch_split()) {
#pragma omp parallel num_threads(team_)
      for_own_parts(rows_of, batch, team_, [&](int i, int b0, int nb) {
        for (int t = t0; t < t1; ++t) row_step(t, b0, nb, kernels_->row_buffers[i].data());
      });
    } else {
      for (int t = t0; t < t1; ++t) recurrent_step(t);
    }
  }
  chunk_steps_ = 0;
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
  row_step(t, b0, nb, kernels_->row_buffers[thread].data());
}

template <class T>
void Gru<T>::backward_step_rows(int t, Matrix<T>& d_h, int b0, int nb, T* d_x, int thread) {
  const int B = batch_, H = hidden(), D = input_dim();
  row_backward_step(t, d_h, b0, nb, kernels_->row_buffers[thread].data());
  // dx = dGi W_ih (dGi = [dr~, dz~] in columns H..3H, dn~ in columns 0..H)
  const T* dg = gates_.data() + (static_cast<Eigen::Index>(t) * B + b0) * 4 * H;  // nb x 4H: [dn~, dr~, dz~, dn~ * r]
  auto& gemm = kernels_->row_gemms[thread].input_grad;
  for (int b = 0; b < nb; ++b) std::fill(d_x + b * D, d_x + (b + 1) * D, T(0));
  gemm.run(nb, D, 2 * H, dg + H, 4 * H, params_.W_ih.data(), D, d_x, D, T(1));
  gemm.run(nb, D, H, dg, 4 * H, params_.W_ih.data() + 2 * H * D, D, d_x, D, T(1));
}

template <class T>
void Gru<T>::recurrent_backward(int t, Matrix<T>& d_h) {
  const int B = batch_, H = hidden();
  const T* dgh = gates_.data() + static_cast<Eigen::Index>(t) * B * 4 * H + H;  // B x 3H, leading dim. 4H
  if (!backward_packed_) prepare_backward();
  const int team = team_;
#pragma omp parallel num_threads(team) if (team > 1)
  {
    for_own_parts(chunk_of, H, team, [&](int, int j0, int c) {
      gates_backward(t, d_h, 0, B, j0, c);  // also d_h <- dh z for these units
    });
#pragma omp barrier
    for_own_parts(chunk_of, H, team, [&](int i, int, int) {
      // h' = ... + z h  and  gh = W_hh h:  dh_prev = dh z + dGh W_hh  (this chunk's columns of
      // dh_prev need every unit's dGh, hence the barrier above).
      kernels_->chunks[i].backward.multiply(dgh, 4 * H, B, d_h.data(), H, T(1), true);
    });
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
  const int B = batch_;
  // The recurrent part of backward_step without the per-step input gradient (done once below).
  start_backward("backward");
  backward_path_ = batch_split() ? GruPath::kBatchSplit : unit_path();
  if (batch_split()) {
#pragma omp parallel num_threads(team_)
    for_own_parts(rows_of, B, team_, [&](int i, int b0, int nb) {
      for (int t = steps_ - 1; t >= 0; --t) {
        take_state_gradient(t, d_states, d_final, b0, nb);
        row_backward_step(t, d_h_, b0, nb, kernels_->row_buffers[i].data());
      }
    });
  } else {
    for (int t = steps_ - 1; t >= 0; --t) {
      take_state_gradient(t, d_states, d_final, 0, B);
      recurrent_backward(t, d_h_);
    }
  }
  finish_backward();
  if (d_x) input_gradient(d_x);
  if (d_h0) *d_h0 = d_h_;
}

// Members of Gru defined in this file (the others and the class: gru.cpp).
#define GESTUREGRU_GRU_LOOP_MEMBERS(T)                                              \
  template void Gru<T>::prepare_forward();                                          \
  template void Gru<T>::prepare_backward();                                         \
  template void Gru<T>::gates_forward(int, int, int, int, int);                     \
  template void Gru<T>::gates_backward(int, Matrix<T>&, int, int, int, int);        \
  template GruPath Gru<T>::unit_path() const;                                       \
  template void Gru<T>::recurrent_step(int);                                        \
  template void Gru<T>::row_step(int, int, int, T*);                                \
  template void Gru<T>::row_backward_step(int, Matrix<T>&, int, int, T*);          \
  template void Gru<T>::take_state_gradient(int, const T*, const T*, int, int);      \
  template void Gru<T>::run_sequence();                                             \
  template void Gru<T>::step_rows(int, const T*, int, int, int);                    \
  template void Gru<T>::backward_step_rows(int, Matrix<T>&, int, int, T*, int);     \
  template void Gru<T>::recurrent_backward(int, Matrix<T>&);                        \
  template void Gru<T>::finish_backward();                                          \
  template void Gru<T>::input_gradient(Matrix<T>*);                                 \
  template void Gru<T>::backward_impl(const T*, const T*, Matrix<T>*, Matrix<T>*);
GESTUREGRU_GRU_LOOP_MEMBERS(float)
GESTUREGRU_GRU_LOOP_MEMBERS(double)
#undef GESTUREGRU_GRU_LOOP_MEMBERS

}  // namespace gesturegru::nn
