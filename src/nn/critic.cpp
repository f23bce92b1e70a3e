// Motion critic: GRU over [x, dx, c] per frame, linear read-out of the final state.
#include "gesturegru/nn/critic.h"

#include "common.h"
#include "gesturegru/util/error.h"

#include <cmath>
#include <iterator>
#include <string>

namespace gesturegru::nn {

using detail::check_shape;

namespace {
constexpr const char* kCriticInputNames[] = {"pose_velocity", "velocity"};
}  // namespace

std::string to_string(CriticInput input) { return kCriticInputNames[static_cast<int>(input)]; }

std::vector<std::string> critic_input_names() {
  return {std::begin(kCriticInputNames), std::end(kCriticInputNames)};
}

CriticInput parse_critic_input(const std::string& name) {
  const auto names = critic_input_names();
  for (std::size_t i = 0; i < names.size(); ++i) {
    if (names[i] == name) return static_cast<CriticInput>(i);
  }
  throw ConfigError("critic input '" + name + "': expected pose_velocity or velocity");
}

template <class T>
MotionCritic<T>::MotionCritic(int motion_dim, int condition_dim, int hidden, CriticInput input)
    : motion_dim_(motion_dim),
      condition_dim_(condition_dim),
      pose_dim_(input == CriticInput::kPoseAndVelocity ? motion_dim : 0),
      gru_(pose_dim_ + motion_dim + (condition_dim > 0 ? condition_dim : 0), hidden),
      out_(hidden, 1) {
  if (motion_dim <= 0 || condition_dim < 0) {
    throw ConfigError("MotionCritic: motion_dim must be positive and condition_dim non-negative, got " +
                      std::to_string(motion_dim) + " and " + std::to_string(condition_dim));
  }
}

template <class T>
void MotionCritic<T>::initialize(Rng& rng) {
  gru_.initialize(rng);
  out_.initialize_uniform(rng, 1.0 / std::sqrt(static_cast<double>(hidden())));
}

template <class T>
void MotionCritic<T>::zero_grad() {
  gru_.zero_grad();
  out_.zero_grad();
}

template <class T>
void MotionCritic<T>::forward(Matrix<T>* scores, const Matrix<T>& motion, const Matrix<T>& previous,
                              const Matrix<T>& condition, int steps) {
  const int Dm = motion_dim_, Dc = condition_dim_, P = pose_dim_, H = hidden();
  if (steps < 1 || motion.rows() % steps != 0) {
    throw ConfigError("MotionCritic: " + std::to_string(motion.rows()) + " motion rows are not clips of " +
                      std::to_string(steps) + " frames");
  }
  const int W = static_cast<int>(motion.rows() / steps), S = steps;
  check_shape("MotionCritic: motion", motion, Eigen::Index(W) * S, Dm);
  check_shape("MotionCritic: previous frames", previous, W, Dm);
  if (Dc > 0) check_shape("MotionCritic: condition", condition, Eigen::Index(W) * S, Dc);
  if (W != clips_ || S != steps_) {
    x_.resize(Eigen::Index(S) * W, P + Dm + Dc);  // S*W x (P + Dm + Dc)
    h0_.setZero(W, H);                             // W x H
    final_.resize(W, H);                           // W x H
    d_final_.resize(W, H);                         // W x H
    clips_ = W;
    steps_ = S;
  }
  for (int w = 0; w < W; ++w) {
    for (int j = 0; j < S; ++j) {
      const Eigen::Index row = Eigen::Index(j) * W + w, frame = Eigen::Index(w) * S + j;
      if (P > 0) x_.row(row).head(P) = motion.row(frame);
      x_.row(row).segment(P, Dm) = motion.row(frame) - (j > 0 ? motion.row(frame - 1) : previous.row(w));
      if (Dc > 0) x_.row(row).tail(Dc) = condition.row(frame);
    }
  }
  gru_.forward_sequence(x_, h0_, W);
  final_ = gru_.state(S - 1);
  scores->resize(W, 1);
  scores->noalias() = final_ * out_.params().W.transpose();  // W x 1
  scores->array() += out_.params().b(0);
}

template <class T>
void MotionCritic<T>::backward(Matrix<T>* d_motion, const Matrix<T>& d_scores, T weight) {
  const int W = clips_, S = steps_, Dm = motion_dim_, P = pose_dim_;
  if (W == 0) throw ConfigError("MotionCritic::backward before a forward");
  check_shape("MotionCritic: d_scores", d_scores, W, 1);
  out_.grads().W.noalias() += d_scores.transpose() * final_;  // 1 x H
  out_.grads().b(0) += d_scores.sum();
  d_final_.noalias() = d_scores * out_.params().W;  // W x H
  gru_.backward_from_final(d_final_, &d_x_, nullptr);
  if (d_motion == nullptr) return;
  check_shape("MotionCritic: d_motion", *d_motion, Eigen::Index(W) * S, Dm);
  for (int w = 0; w < W; ++w) {
    for (int j = 0; j < S; ++j) {
      const Eigen::Index row = Eigen::Index(j) * W + w, frame = Eigen::Index(w) * S + j;
      // x_j enters as itself and in dx_j = x_j - x_{j-1}; x_{j-1} also through dx_j.
      d_motion->row(frame) += weight * d_x_.row(row).segment(P, Dm);
      if (P > 0) d_motion->row(frame) += weight * d_x_.row(row).head(P);
      if (j > 0) d_motion->row(frame - 1) -= weight * d_x_.row(row).segment(P, Dm);
    }
  }
}

template <class T>
std::vector<NamedTensor<T>> MotionCritic<T>::parameters() {
  auto all = gru_.params().named("critic.gru.", "critic");
  for (auto& t : out_.params().named("critic.out.", "critic")) all.push_back(t);
  return all;
}

template <class T>
std::vector<NamedTensor<T>> MotionCritic<T>::gradients() {
  auto all = gru_.grads().named("critic.gru.", "critic");
  for (auto& t : out_.grads().named("critic.out.", "critic")) all.push_back(t);
  return all;
}

template <class T>
T least_squares_score_loss(const Matrix<T>& scores, T label, Matrix<T>* d_scores) {
  const Eigen::Index W = scores.rows();
  if (W == 0 || scores.cols() != 1) {
    throw ConfigError("least_squares_score_loss: scores are " + detail::shape(scores.rows(), scores.cols()) +
                      ", expected W x 1 with W > 0");
  }
  double sum = 0;
  for (Eigen::Index w = 0; w < W; ++w) {
    const double e = static_cast<double>(scores(w, 0)) - label;
    sum += e * e;
  }
  if (d_scores) {
    d_scores->resize(W, 1);
    for (Eigen::Index w = 0; w < W; ++w) (*d_scores)(w, 0) = static_cast<T>(2.0 * (scores(w, 0) - label) / W);
  }
  return static_cast<T>(sum / W);
}

template class MotionCritic<float>;
template class MotionCritic<double>;
template float least_squares_score_loss(const Matrix<float>&, float, Matrix<float>*);
template double least_squares_score_loss(const Matrix<double>&, double, Matrix<double>*);

}  // namespace gesturegru::nn
