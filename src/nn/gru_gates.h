// The element-wise gate arithmetic of one GRU step, forward and backward (cuDNN / PyTorch form):
//   r  = sigmoid(gi_r + gh_r)          z = sigmoid(gi_z + gh_z)
//   n  = tanh(gi_n + r * ghn)          ghn = gh_n + b_hn
//   h' = (1 - z) * n + z * h
// with gi = W_ih x + b_ih + [b_hr, b_hz, 0] and gh = W_hh h (the products are the caller's).
//
// Shapes (row-major, leading dimensions fixed by H): N rows (batch rows of one step), H hidden
// units; every pointer is already offset to the first of the C units [j0, j0 + C) that the call
// handles, so one call covers the C units of N rows (C = H for whole rows, one chunk per thread
// when the units are split). Outputs first, then inputs (llm.c order); in-place buffers are
// outputs.
#pragma once

#include "gesturegru/nn/tensor.h"

namespace gesturegru::nn::detail {

// Rows of length C with row stride `ld`, as Eigen arrays.
template <class T>
using Rows = Eigen::Map<Matrix<T>, 0, Eigen::OuterStride<>>;
template <class T>
using ConstRows = Eigen::Map<const Matrix<T>, 0, Eigen::OuterStride<>>;

// gates:  N x 4H  in [gi_r, gi_z, gi_n, -], out [r, z, n, ghn] (each gate overwrites its own gi)
// h_next: N x H   out, h'
// h_prev: N x H   the state the step reads
// gh:     N x 3H  W_hh h_prev (no bias)
// b_hn:   1 x H   the n block of b_hh
template <class T>
void gru_gates_forward(T* gates, T* h_next, const T* h_prev, const T* gh, const T* b_hn, int N, int C, int H) {
  const Eigen::Index ld4 = 4 * H, ld3 = 3 * H;
  auto r = Rows<T>(gates, N, C, Eigen::OuterStride<>(ld4)).array();
  auto z = Rows<T>(gates + H, N, C, Eigen::OuterStride<>(ld4)).array();
  auto n = Rows<T>(gates + 2 * H, N, C, Eigen::OuterStride<>(ld4)).array();
  auto ghn = Rows<T>(gates + 3 * H, N, C, Eigen::OuterStride<>(ld4)).array();
  const auto gh_r = ConstRows<T>(gh, N, C, Eigen::OuterStride<>(ld3)).array();
  const auto gh_z = ConstRows<T>(gh + H, N, C, Eigen::OuterStride<>(ld3)).array();
  const auto gh_n = ConstRows<T>(gh + 2 * H, N, C, Eigen::OuterStride<>(ld3)).array();
  const auto hp = ConstRows<T>(h_prev, N, C, Eigen::OuterStride<>(H)).array();
  auto hn = Rows<T>(h_next, N, C, Eigen::OuterStride<>(H)).array();
  const auto bn = Eigen::Map<const RowVector<T>>(b_hn, C).array();
  // r = sigmoid(W_ir x + b_ir + W_hr h + b_hr), z likewise (b_hr, b_hz folded into gi).
  r = (r + gh_r).logistic();
  z = (z + gh_z).logistic();
  // n = tanh(W_in x + b_in + r * (W_hn h + b_hn))
  ghn = gh_n.rowwise() + bn;
  n = (n + r * ghn).tanh();
  // h' = (1 - z) * n + z * h
  hn = n + z * (hp - n);
}

// gates:  N x 4H  in [r, z, n, ghn], out the pre-activation gradients [dn~, dr~, dz~, dn~ * r]
//                 (so dGh = columns [H, 4H) in W_hh's row order r, z, n; dGi = [H, 3H) and [0, H))
// d_h:    N x H   in dL/dh', out its direct part dL/dh' * z (the caller adds dGh W_hh)
// dn:     N x H   scratch, out dn~
// h_prev: N x H   the state the step read
template <class T>
void gru_gates_backward(T* gates, T* d_h, T* dn, const T* h_prev, int N, int C, int H) {
  const Eigen::Index ld4 = 4 * H;
  // The order of the lines below lets each value be overwritten once it is no longer read; only
  // dn~ needs the scratch (it is read after r and ghn, whose places it must not take earlier).
  auto slot0 = Rows<T>(gates, N, C, Eigen::OuterStride<>(ld4)).array();          // r    -> dn~
  auto slot1 = Rows<T>(gates + H, N, C, Eigen::OuterStride<>(ld4)).array();      // z    -> dr~
  auto slot2 = Rows<T>(gates + 2 * H, N, C, Eigen::OuterStride<>(ld4)).array();  // n    -> dz~
  auto slot3 = Rows<T>(gates + 3 * H, N, C, Eigen::OuterStride<>(ld4)).array();  // ghn  -> dn~ * r
  const auto& r = slot0;
  const auto& z = slot1;
  const auto& n = slot2;
  const auto& ghn = slot3;
  auto d_an = Rows<T>(dn, N, C, Eigen::OuterStride<>(H)).array();
  auto dh = Rows<T>(d_h, N, C, Eigen::OuterStride<>(H)).array();
  const auto hp = ConstRows<T>(h_prev, N, C, Eigen::OuterStride<>(H)).array();
  // h' = (1 - z) n + z h:  dn = dh (1 - z),  dz = dh (h - n)
  // n = tanh(a_n):  da_n = dn (1 - n^2)
  d_an = dh * (T(1) - z) * (T(1) - n * n);
  // z = sigmoid(a_z):  da_z = dz z (1 - z)   (over n: n is not read after this line)
  slot2 = dh * (hp - n) * z * (T(1) - z);
  // h' = ... + z h:  the direct part of dh_prev = dh z (the caller adds dGh W_hh; z is dead after)
  dh *= z;
  // a_n = gi_n + r * ghn:  dr = da_n ghn, d ghn = da_n r;  r = sigmoid(a_r): da_r = dr r (1 - r)
  slot1 = d_an * ghn * r * (T(1) - r);
  slot3 = d_an * r;
  slot0 = d_an;
}

}  // namespace gesturegru::nn::detail
