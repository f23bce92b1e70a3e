// The motion critic (nn/critic.h): finite-difference checks (double) of every parameter and the
// motion gradient, with and without a condition, and of the least-squares score loss; shape errors.
#include "grad_check.h"

#include "gesturegru/nn/critic.h"
#include "gesturegru/nn/optimizer.h"
#include "gesturegru/util/error.h"
#include "gesturegru/util/rng.h"

#include <gtest/gtest.h>

#include <cmath>
#include <iostream>
#include <string>

namespace gesturegru::nn {
namespace critic_test {

using testing::check_gradients;
using testing::CheckedTensor;
using testing::describe;
using testing::kGradientTolerance;
using testing::pair_tensors;
using testing::random_matrix;
using testing::worst_relative_error;
using M = Matrix<double>;

// The adversarial training loss through the critic: the least-squares loss of the scores against
// a label, so the check covers the loss's gradient too.
struct CriticCase {
  int condition_dim;
  int clips;
  CriticInput input;
  const char* name;
};
class CriticGradient : public ::testing::TestWithParam<CriticCase> {};

TEST_P(CriticGradient, AllParametersAndMotion) {
  const int Dm = 3, Dc = GetParam().condition_dim, H = 4, S = 4, W = GetParam().clips;
  Rng rng(7);
  MotionCritic<double> critic(Dm, Dc, H, GetParam().input);
  critic.initialize(rng);
  for (auto& p : critic.parameters()) p.map() *= 2.0;  // out of the gates' linear regime
  M motion = random_matrix(rng, W * S, Dm);
  M previous = random_matrix(rng, W, Dm);
  const M condition = random_matrix(rng, W * S, Dc);
  const double label = 0.7, weight = 1.3;

  M scores, d_scores;
  critic.zero_grad();
  critic.forward(&scores, motion, previous, condition, S);
  least_squares_score_loss(scores, label, &d_scores);
  M d_motion = M::Zero(W * S, Dm);
  critic.backward(&d_motion, d_scores, 1.0);
  // The weight scales only the motion gradient, and it accumulates (+=).
  M d_weighted = M::Constant(W * S, Dm, 0.5);
  critic.forward(&scores, motion, previous, condition, S);
  critic.backward(&d_weighted, d_scores, weight);
  EXPECT_LT((d_weighted - (M::Constant(W * S, Dm, 0.5) + weight * d_motion)).cwiseAbs().maxCoeff(), 1e-12);
  for (auto& g : critic.gradients()) g.map() *= 0.5;  // two backward passes accumulated

  auto loss = [&] {
    M s;
    critic.forward(&s, motion, previous, condition, S);
    return least_squares_score_loss<double>(s, label, nullptr);
  };
  auto tensors = pair_tensors(critic.parameters(), critic.gradients());
  EXPECT_EQ(tensors.size(), 6u);
  tensors.push_back({"motion", motion.data(), d_motion.data(), motion.size()});
  const auto checks = check_gradients(tensors, loss);
  for (const auto& c : checks) EXPECT_GT(c.analytic_norm, 1e-6) << c.name;
  EXPECT_LT(worst_relative_error(checks), kGradientTolerance) << describe(checks);
  std::cout << describe(checks);
}

INSTANTIATE_TEST_SUITE_P(Conditions, CriticGradient,
                         ::testing::Values(CriticCase{0, 1, CriticInput::kPoseAndVelocity, "unconditioned_one_clip"},
                                           CriticCase{2, 3, CriticInput::kPoseAndVelocity, "conditioned_three_clips"},
                                           CriticCase{2, 3, CriticInput::kVelocity, "velocity_only"}),
                         [](const auto& info) { return std::string(info.param.name); });

// The jump from the previous frame into the clip is part of what the critic reads: moving only the
// previous frame changes the score.
TEST(Critic, ReadsTheJumpFromThePreviousFrame) {
  Rng rng(3);
  MotionCritic<double> critic(2, 0, 3);
  critic.initialize(rng);
  const M motion = random_matrix(rng, 5, 2);
  M previous = random_matrix(rng, 1, 2);
  M a, b;
  critic.forward(&a, motion, previous, M(), 5);
  previous.array() += 0.5;
  critic.forward(&b, motion, previous, M(), 5);
  EXPECT_GT(std::abs(a(0, 0) - b(0, 0)), 1e-6);
}

// Trained alone with its Adam, the critic tells recorded clips from timid ones (the same clips at
// a third of the amplitude, as a regression to the mean moves): the separation the model's
// adversarial term relies on.
TEST(Critic, LearnsToTellRecordedFromTimidClips) {
  const int Dm = 2, S = 10, W = 16;
  Rng rng(5);
  MotionCritic<float> critic(Dm, 0, 8);
  critic.initialize(rng);
  OptimizerOptions adam;
  adam.kind = OptimizerKind::kAdam;
  adam.learning_rate = 0.01;
  adam.beta1 = 0.5;
  Optimizer<float> optimizer(adam, critic.parameters(), critic.gradients());
  Matrix<float> recorded(W * S, Dm), timid(W * S, Dm), previous(W, Dm), timid_previous(W, Dm), none;
  Matrix<float> scores, d_scores;
  double recorded_score = 0, timid_score = 0;
  for (int step = 0; step < 300; ++step) {
    for (int w = 0; w < W; ++w) {
      const double phase = rng.uniform(0.0, 6.283), rate = rng.uniform(0.3, 0.6);
      for (int j = -1; j < S; ++j) {
        for (int c = 0; c < Dm; ++c) {
          const float x = static_cast<float>(std::sin(phase + rate * j + c));
          (j < 0 ? previous(w, c) : recorded(w * S + j, c)) = x;
          (j < 0 ? timid_previous(w, c) : timid(w * S + j, c)) = x / 3;
        }
      }
    }
    critic.zero_grad();
    critic.forward(&scores, recorded, previous, none, S);
    recorded_score = scores.mean();
    least_squares_score_loss(scores, 1.0f, &d_scores);
    critic.backward(nullptr, d_scores, 0.0f);
    critic.forward(&scores, timid, timid_previous, none, S);
    timid_score = scores.mean();
    least_squares_score_loss(scores, 0.0f, &d_scores);
    critic.backward(nullptr, d_scores, 0.0f);
    optimizer.step();
  }
  EXPECT_GT(recorded_score, 0.8);
  EXPECT_LT(timid_score, 0.2);
}

// A velocity-only critic scores a clip and the same clip moved by a constant alike; one that reads
// the pose does not.
TEST(Critic, VelocityOnlyIgnoresWhereTheClipIs) {
  Rng rng(9);
  const M motion = random_matrix(rng, 6, 2), previous = random_matrix(rng, 1, 2);
  for (const CriticInput input : {CriticInput::kVelocity, CriticInput::kPoseAndVelocity}) {
    Rng init(4);
    MotionCritic<double> critic(2, 0, 3, input);
    critic.initialize(init);
    M a, b;
    critic.forward(&a, motion, previous, M(), 6);
    critic.forward(&b, M(motion.array() + 0.7), M(previous.array() + 0.7), M(), 6);
    if (input == CriticInput::kVelocity) {
      EXPECT_NEAR(a(0, 0), b(0, 0), 1e-12);
    } else {
      EXPECT_GT(std::abs(a(0, 0) - b(0, 0)), 1e-6);
    }
  }
  EXPECT_EQ(parse_critic_input(to_string(CriticInput::kVelocity)), CriticInput::kVelocity);
  EXPECT_THROW(parse_critic_input("pose"), ConfigError);
}

TEST(Critic, LeastSquaresScoreLoss) {
  M s(2, 1);
  s << 1.0, -1.0;
  M d;
  EXPECT_NEAR(least_squares_score_loss(s, 1.0, &d), (0.0 + 4.0) / 2.0, 1e-12);
  EXPECT_NEAR(d(0, 0), 0.0, 1e-12);
  EXPECT_NEAR(d(1, 0), 2.0 * (-2.0) / 2.0, 1e-12);
  EXPECT_THROW(least_squares_score_loss(M(0, 1), 1.0, &d), ConfigError);
}

TEST(Critic, RejectsMismatchedShapes) {
  MotionCritic<float> critic(3, 2, 4);
  Matrix<float> scores;
  const Matrix<float> motion = Matrix<float>::Zero(8, 3), previous = Matrix<float>::Zero(2, 3),
                      condition = Matrix<float>::Zero(8, 2);
  EXPECT_NO_THROW(critic.forward(&scores, motion, previous, condition, 4));
  EXPECT_EQ(scores.rows(), 2);
  EXPECT_THROW(critic.forward(&scores, motion, previous, condition, 3), ConfigError);           // 8 % 3
  EXPECT_THROW(critic.forward(&scores, motion, Matrix<float>::Zero(1, 3), condition, 4), ConfigError);
  EXPECT_THROW(critic.forward(&scores, motion, previous, Matrix<float>::Zero(8, 1), 4), ConfigError);
  EXPECT_THROW(critic.backward(nullptr, Matrix<float>::Zero(3, 1), 1.0f), ConfigError);
  EXPECT_THROW(MotionCritic<float>(0, 0, 4), ConfigError);
}

}  // namespace critic_test
}  // namespace gesturegru::nn
