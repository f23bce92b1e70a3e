// Motion critic (beyond the paper): a small GRU that scores a clip of motion, conditioned on the
// speech of the same frames, for an adversarial training term (as Ginosar et al. 2019 used to
// escape the regression to the mean of a pose loss; docs/realism.md, "Adversarial critic").
//
// Letters: W clips (windows) of S frames each, Dm motion columns, Dc condition columns (0: none),
// H hidden units. Clips are BATCH-MAJOR, as Seq2Seq's outputs: row w*S + j is frame j of clip w.
// Per frame the GRU reads
//   [x_j, x_j - x_{j-1}, c_j]   (Dm + Dm + Dc; x_{-1} is the clip's previous frame, `previous`),
// or without x_j (CriticInput::kVelocity: the critic judges how the clip moves, not where), so
// the velocity at the clip's first frame, the jump from the frame before, is judged too; the
// score of a clip is a linear read-out of the GRU's final state.
//
// The workspaces are resized only when W, S or the sizes change; one backward follows each forward
// (a second backward replays the GRU's forward, gru.h).
#pragma once

#include "gesturegru/nn/gru.h"
#include "gesturegru/nn/linear.h"
#include "gesturegru/nn/tensor.h"
#include "gesturegru/util/rng.h"

#include <string>
#include <vector>

namespace gesturegru::nn {

// What the critic reads of each frame besides the condition.
enum class CriticInput {
  kPoseAndVelocity,  // the frame and its difference from the frame before
  kVelocity,         // the difference only
};
// "pose_velocity", "velocity".
std::string to_string(CriticInput input);
// Inverse of to_string; ConfigError naming the value and the accepted names.
CriticInput parse_critic_input(const std::string& name);
// Every input's name, in enum order.
std::vector<std::string> critic_input_names();

template <class T>
class MotionCritic {
 public:
  MotionCritic(int motion_dim, int condition_dim, int hidden, CriticInput input = CriticInput::kPoseAndVelocity);

  int motion_dim() const { return motion_dim_; }
  int condition_dim() const { return condition_dim_; }
  int hidden() const { return gru_.hidden(); }

  // The GRU as Gru::initialize (PyTorch's default), then the read-out uniform in +-1/sqrt(H).
  void initialize(Rng& rng);
  void zero_grad();
  void set_threads(int n) { gru_.set_threads(n); }

  // scores: W x 1 (resized). motion: W*S x Dm; previous: W x Dm; condition: W*S x Dc (ignored
  // when Dc = 0). ConfigError for mismatched shapes or S < 1.
  void forward(Matrix<T>* scores, const Matrix<T>& motion, const Matrix<T>& previous, const Matrix<T>& condition,
               int steps);
  // d_scores: W x 1, the loss gradient w.r.t. the last forward's scores. Accumulates (+=) the
  // parameter gradients, and weight * dL/dmotion into *d_motion (W*S x Dm) when non-null.
  void backward(Matrix<T>* d_motion, const Matrix<T>& d_scores, T weight);

  // "critic.gru.W_ih", ..., "critic.out.W", "critic.out.b", module "critic".
  std::vector<NamedTensor<T>> parameters();
  std::vector<NamedTensor<T>> gradients();

 private:
  int motion_dim_;
  int condition_dim_;
  int pose_dim_;    // P: Dm (kPoseAndVelocity) or 0 (kVelocity)
  Gru<T> gru_;      // input P + Dm + Dc, hidden H
  Linear<T> out_;   // H -> 1
  int clips_ = 0;   // W of the last forward
  int steps_ = 0;   // S of the last forward
  Matrix<T> x_;        // S*W x (P + Dm + Dc), time-major: the GRU reads it until its backward
  Matrix<T> h0_;       // W x H, zeros
  Matrix<T> final_;    // W x H, h_S of the last forward
  Matrix<T> d_final_;  // W x H
  Matrix<T> d_x_;      // S*W x (P + Dm + Dc)
};

// Least-squares adversarial loss (Mao et al. 2017) of W scores against one label y:
// L = mean over w of (s_w - y)^2. Writes dL/ds (W x 1) into *d_scores when non-null.
template <class T>
T least_squares_score_loss(const Matrix<T>& scores, T label, Matrix<T>* d_scores);

}  // namespace gesturegru::nn
