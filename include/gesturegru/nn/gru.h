// GRU layer in the cuDNN / PyTorch form (gate order r, z, n as torch.nn.GRUCell; its forward and
// backward equations: docs/nn.md, "GRU"), with hand-written forward and backward. Sequences handed
// to this layer are TIME-MAJOR: row t*B + b holds step t of sequence b, so one step of the batch is
// a contiguous B-row block (Seq2Seq's public interface is batch-major and converts at its boundary).
//
// Two ways to run it: forward_sequence / backward_sequence when the whole input is known in advance
// (encoders: the input projection of all steps is ONE product), begin / step / backward_step /
// finish_backward when each input depends on the previous output (the decoder). Workspaces are
// (re)allocated only when the batch size or the number of steps changes, never in the time loop.
// Per step only what backward needs is kept (gates_ below), and a backward CONSUMES it: a second
// backward replays a forward_sequence, or throws ConfigError after begin / step (docs/nn.md,
// "Performance design", Memory).
#pragma once

#include "gesturegru/util/rng.h"
#include "gesturegru/nn/tensor.h"

#include <memory>
#include <string>
#include <vector>

namespace gesturegru::nn {

namespace detail {
template <class T>
struct GruKernels;  // per-thread GEMM packing buffers of the time loop (gru.cpp)
struct Bf16Recurrent;  // W_hh and the step's states in bfloat16 (src/nn/bf16_product.h)
}  // namespace detail

// Arithmetic of the recurrent product W_hh h of forward passes (Gru::set_arithmetic).
enum class GruArithmetic {
  kFloat,     // T throughout (training, the gradient checks, the default)
  kBfloat16,  // inference: W_hh and each step's h rounded to bfloat16, float accumulation
};
// "float", "bfloat16".
std::string to_string(GruArithmetic arithmetic);
// Inverse of to_string; ConfigError naming the value and the accepted names.
GruArithmetic parse_gru_arithmetic(const std::string& name);
// Every arithmetic's name, in enum order.
std::vector<std::string> gru_arithmetic_names();
// Whether this CPU has the bfloat16 dot product that kBfloat16 needs (AVX512_BF16).
bool cpu_has_bfloat16_arithmetic();

// The ways a time loop can run (src/nn/gru_schedule.h chooses; docs/nn.md, "Threads", has the
// measurements). Every path computes the same function: results differ by rounding only.
enum class GruPath {
  kAuto,         // chosen per pass from H, B and threads() (the default)
  kSingleRow,    // batch 1 on one thread: matrix-vector products on the unpacked weights
  kSerial,       // one thread, all rows, W_hh packed once per pass
  kHiddenSplit,  // the hidden units split among threads(): a fork/join (forward) or barrier (backward) per step
  kBatchSplit,   // the batch rows split among min(threads(), B) threads, each running the whole time loop
};

// Parameters (or their gradients: same struct, same shapes) in PyTorch's layout.
template <class T>
struct GruParams {
  Matrix<T> W_ih;     // 3H x D, row blocks [r; z; n]
  Matrix<T> W_hh;     // 3H x H, row blocks [r; z; n]
  RowVector<T> b_ih;  // 1 x 3H
  RowVector<T> b_hh;  // 1 x 3H

  GruParams() = default;
  GruParams(int input_dim, int hidden);
  int input_dim() const { return static_cast<int>(W_ih.cols()); }
  int hidden() const { return static_cast<int>(W_hh.cols()); }
  void set_zero();
  // Views named prefix + "W_ih" / "W_hh" / "b_ih" / "b_hh", tagged with `module`.
  std::vector<NamedTensor<T>> named(const std::string& prefix, const std::string& module);
};

template <class T>
class Gru {
 public:
  Gru(int input_dim, int hidden);
  ~Gru();
  Gru(Gru&&) noexcept;
  Gru& operator=(Gru&&) noexcept;

  int input_dim() const { return params_.input_dim(); }
  int hidden() const { return params_.hidden(); }
  GruParams<T>& params() { return params_; }
  const GruParams<T>& params() const { return params_; }
  GruParams<T>& grads() { return grads_; }
  const GruParams<T>& grads() const { return grads_; }

  // PyTorch's default: every weight and bias uniform in [-1/sqrt(H), 1/sqrt(H)), drawn in the order
  // W_ih, W_hh, b_ih, b_hh, each row-major.
  void initialize(Rng& rng);
  void zero_grad() { grads_.set_zero(); }

  // Threads this layer's products and time loop may use (n > 0), or 0: nn::num_threads(), the
  // process's default. Read when a forward starts; one object's setting changes no other object.
  void set_threads(int n) { threads_ = n > 0 ? n : 0; }
  int threads() const { return threads_ > 0 ? threads_ : num_threads(); }
  // The path of the following passes (kAuto: gru_schedule.h's rules), to compare the paths; a path
  // that the batch or threads() cannot take throws ConfigError when a forward starts.
  void set_path(GruPath path) { path_ = path; }
  // kBfloat16 (float layers only, for inference): the forward passes' recurrent products read a
  // bfloat16 copy of W_hh taken by this call (call it again after changing the parameters) and
  // each step's h rounded to bfloat16, accumulating in float on the AVX512_BF16 dot product
  // (docs/nn.md, "bfloat16 inference"); the rest of the step stays in float. A backward pass
  // then throws ConfigError. ConfigError for T = double or a CPU without AVX512_BF16.
  void set_arithmetic(GruArithmetic arithmetic);
  GruArithmetic arithmetic() const { return bf16_ ? GruArithmetic::kBfloat16 : GruArithmetic::kFloat; }
  // The path the time loop of the last forward / backward took (kAuto before the first).
  GruPath forward_path() const { return forward_path_; }
  GruPath backward_path() const { return backward_path_; }

  // ---- whole known input sequence ----
  // x: T*B x D time-major, h0: B x H. Afterwards states() holds h_1..h_T (T*B x H, time-major).
  // x is NOT copied: its storage must stay valid and unchanged until the backward of this forward has
  // finished (or the next forward). Hence only a matrix or a map of existing storage is accepted; an
  // expression would be evaluated into a temporary that dies with the call (the deleted overload).
  void forward_sequence(const Matrix<T>& x, const Eigen::Ref<const Matrix<T>>& h0, int batch);
  void forward_sequence(const Eigen::Map<const Matrix<T>>& x, const Eigen::Ref<const Matrix<T>>& h0, int batch);
  void forward_sequence(Matrix<T>&& x, const Eigen::Ref<const Matrix<T>>& h0, int batch) = delete;
  // d_states: T*B x H, the loss gradient w.r.t. every state returned by states() (zero where a state
  // is not used). Accumulates (+=) the parameter gradients; writes d_x (T*B x D) and d_h0 (B x H)
  // when the pointers are non-null (resized as needed). Consumes the stored gates (see above).
  void backward_sequence(const Eigen::Ref<const Matrix<T>>& d_states, Matrix<T>* d_x, Matrix<T>* d_h0);
  // The same when only the final state h_T receives gradient (d_final: B x H), without a mostly-zero
  // T*B x H matrix.
  void backward_from_final(const Eigen::Ref<const Matrix<T>>& d_final, Matrix<T>* d_x, Matrix<T>* d_h0);

  // ---- step by step ----
  // Starts a sequence of at most `max_steps` steps from h0 (B x H).
  void begin(const Eigen::Ref<const Matrix<T>>& h0, int max_steps);
  // Runs the next step on input x_t (B x D) and returns h_t (B x H), valid until the next begin /
  // forward_sequence.
  Eigen::Map<const Matrix<T>> step(const Eigen::Ref<const Matrix<T>>& x_t);
  // Backward of the steps run since begin(), called for t = T-1 down to 0 (T steps). d_h: in, the total
  // loss gradient w.r.t. h_t (B x H); out, the gradient w.r.t. h_{t-1} flowing through this step
  // (the caller adds further gradient on h_{t-1} before the next call). d_x (B x D): out, the
  // gradient w.r.t. x_t. finish_backward() must follow the call for t = 0. Each call consumes step
  // t's stored gates (a pass starting again at t = T-1 replays or throws, see above).
  void backward_step(int t, Matrix<T>& d_h, Eigen::Ref<Matrix<T>> d_x);
  // Adds the parameter gradients of all steps (each weight gradient is ONE product over all steps).
  void finish_backward();

  // ---- step by step, split by batch rows (used by ResidualDecoder) ----
  // After begin(): threads over which the rows of a step may be split without changing results
  // (1 = use step() / backward_step()). Row thread i owns rows [B*i/n, B*(i+1)/n).
  int row_threads() const { return batch_split() ? team_ : 1; }
  // Step t for rows [b0, b0+nb) from their inputs x (nb x D, leading dimension D), called by row
  // thread `thread` for t = 0, 1, ... (concurrently for different threads); then end_rows(steps).
  void step_rows(int t, const T* x, int b0, int nb, int thread);
  void end_rows(int steps);
  // Backward of step t for rows [b0, b0+nb): d_h rows as backward_step; d_x: nb x D output
  // (leading dimension D). finish_backward() follows as usual.
  void backward_step_rows(int t, Matrix<T>& d_h, int b0, int nb, T* d_x, int thread);
  // Packs the backward weights; call once before backward_step_rows from several threads (starts a
  // backward pass: replays or throws after an earlier one, as backward_step).
  void begin_backward();

  // h_1..h_T of the last forward, T*B x H time-major.
  Eigen::Map<const Matrix<T>> states() const;
  // h_t for t in [0, T) (the steps run): B x H.
  Eigen::Map<const Matrix<T>> state(int t) const;

 private:
  void ensure_workspace(int batch, int max_steps);
  void prepare_forward();   // packs W_hh for the forward products, folds the input bias
  void prepare_backward();  // packs W_hh^T for the backward products (once per backward)
  void recurrent_step(int t);  // all rows, hidden units split per thread
  // Gate arithmetic of step t for rows [b0, b0+nb) and units [j0, j0+c) (forward: from gh_ and the
  // input projection in gates_; backward: gates_ -> gate gradients in place, d_h -> d_h * z).
  void gates_forward(int t, int b0, int nb, int j0, int c);
  void gates_backward(int t, Matrix<T>& d_h, int b0, int nb, int j0, int c);
  bool batch_split() const { return plan_path_ == GruPath::kBatchSplit; }
  bool single_row() const { return plan_path_ == GruPath::kSingleRow; }
  // Path of step() / backward_step() and of whole sequences that are not split by rows.
  GruPath unit_path() const;
  // Step t for rows [b0, b0+nb) of the batch split after their input projection (forward), and its
  // backward up to the input gradient; `buffer` is the calling row thread's packing buffer.
  void row_step(int t, int b0, int nb, T* buffer);
  void row_backward_step(int t, Matrix<T>& d_h, int b0, int nb, T* buffer);
  // Rows [b0, b0+nb) of d_h_ before the backward of step t: the external gradient on h_t
  // (d_states: T*B x H or null, d_final: B x H of the last step) set at t = T-1, added before.
  void take_state_gradient(int t, const T* d_states, const T* d_final, int b0, int nb);
  // Gate gradients of step t over its gates in gates_, d_h <- gradient w.r.t. the state before step t.
  void recurrent_backward(int t, Matrix<T>& d_h);
  // forward_sequence's loop over the stored input and h_0 (forward, and replay before a 2nd backward).
  void run_sequence();
  // Called when a backward pass starts: replays the forward if an earlier backward consumed the
  // stored gates (sequence mode) or throws (step mode, `where` names the caller).
  void start_backward(const char* where);
  // d_states: T*B x H (or null), d_final: B x H (or null), both contiguous row-major.
  void backward_impl(const T* d_states, const T* d_final, Matrix<T>* d_x, Matrix<T>* d_h0);
  void input_gradient(Matrix<T>* d_x);

  GruParams<T> params_;
  GruParams<T> grads_;
  int batch_ = 0;      // B of the current sequence
  int steps_ = 0;      // steps run since begin()
  int capacity_ = 0;   // steps the workspace holds
  int max_steps_ = 0;  // steps allowed since begin()
  int threads_ = 0;    // set_threads(); 0: nn::num_threads()
  GruPath path_ = GruPath::kAuto;  // set_path()
  // Plan of the current pass (detail::gru_plan), fixed per forward: its path and team (threads =
  // chunks of hidden units of the time loop).
  GruPath plan_path_ = GruPath::kSerial;
  int team_ = 1;
  GruPath forward_path_ = GruPath::kAuto, backward_path_ = GruPath::kAuto;  // what ran
  bool backward_packed_ = false;
  bool gates_consumed_ = false;  // a backward pass has started since the last forward
  bool sequence_mode_ = false;   // the last forward was forward_sequence (it can be replayed)
  const T* input_ = nullptr;     // T*B x D inputs of the last forward (the caller's x, or x_)
  // Workspaces (time-major; rows t*B + b), sized in ensure_workspace (x_ in begin()).
  Matrix<T> x_;        // capacity*B x D   step mode only: copies of the step inputs (for dW_ih)
  Matrix<T> gh_;       // B x 3H           W_hh h + b_hh of the current step
  Matrix<T> h_;        // (capacity+1)*B x H  h_0 .. h_T
  // capacity*B x 4H, the rows of step t pass through three contents:
  //   forward, before step t:   [gi_r, gi_z, gi_n, -]  (W_ih x + b_ih + [b_hr, b_hz, 0])
  //   forward, after step t:    [r, z, n, W_hn h + b_hn]
  //   after backward of step t: [dn~, dr~, dz~, dn~ * r]  (~: w.r.t. the pre-activation)
  // so dGh = cols [H, 4H) (order r, z, n as W_hh's rows) and dGi = cols [H, 3H) (r, z) and
  // [0, H) (n), strided views for the products.
  Matrix<T> gates_;
  Matrix<T> dn_;       // B x H            dn~ of the current step (backward scratch)
  Matrix<T> d_h_;      // B x H            running state gradient of backward_sequence
  RowVector<T> gi_bias_;  // 1 x 3H        b_ih + [b_hr, b_hz, 0]: the biases outside r * (...)
  std::unique_ptr<detail::GruKernels<T>> kernels_;
  std::unique_ptr<detail::Bf16Recurrent> bf16_;  // set_arithmetic(kBfloat16), else null
  // A bfloat16 (inference) forward_sequence keeps the gates of only this many steps at a time.
  static constexpr int kInferenceChunk = 16;
  int chunk_steps_ = 0;  // > 0 while such a pass runs: step t's gates are chunk row t % chunk_steps_
  Matrix<T> chunk_gates_;  // chunk*B x 4H, the gates_ of those steps
  // Rows [b0, b0+nb) of h_t rounded to bfloat16 into bf16_->states.
  void round_states_to_bf16(int t, int b0, int nb);
  // gh rows [b0, b0+nb) = h_t W_hh^T for W_hh's row blocks [block0, block1) of every gate, in
  // bfloat16 (from those rows as round_states_to_bf16 left them).
  void bf16_product(int b0, int nb, int block0, int block1);
};

}  // namespace gesturegru::nn
