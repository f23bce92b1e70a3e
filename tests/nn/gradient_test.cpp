// Finite-difference checks (double) of every parameter and input gradient of the GRU, the residual
// decoder with its feedback path, and the three Seq2Seq arrangements, at tiny sizes. Tolerance:
// norm-form relative error < testing::kGradientTolerance per tensor (grad_check.h).
#include "grad_check.h"

#include "gesturegru/nn/gru.h"
#include "gesturegru/nn/residual_decoder.h"
#include "gesturegru/nn/loss.h"
#include "gesturegru/util/rng.h"
#include "gesturegru/nn/seq2seq.h"

#include "gesturegru/util/error.h"

#include <gtest/gtest.h>

#include <iostream>
#include <string>
#include <type_traits>
#include <utility>

namespace gesturegru::nn {
namespace {

using testing::check_gradients;
using testing::CheckedTensor;
using testing::describe;
using testing::kGradientTolerance;
using testing::pair_tensors;
using testing::random_matrix;
using testing::worst_relative_error;
using M = Matrix<double>;

// Weights of the linear test loss L = sum(R .* output).
double weighted_sum(const Eigen::Ref<const M>& out, const M& weights) { return (out.array() * weights.array()).sum(); }

// Larger-than-default parameters so that the gates leave their linear regime.
void scale_parameters(std::vector<NamedTensor<double>> params, double factor) {
  for (auto& p : params) p.map() *= factor;
}

TEST(GruGradient, SequenceAllParametersInputsAndInitialState) {
  const int B = 2, T = 4, D = 3, H = 5;
  Rng rng(11);
  Gru<double> gru(D, H);
  gru.initialize(rng);
  scale_parameters(gru.params().named("", "gru"), 2.0);
  M x = random_matrix(rng, T * B, D);
  M h0 = random_matrix(rng, B, H, 0.5);
  const M weights = random_matrix(rng, T * B, H);

  gru.zero_grad();
  gru.forward_sequence(x, h0, B);
  M d_x, d_h0;
  gru.backward_sequence(weights, &d_x, &d_h0);

  auto loss = [&] {
    gru.forward_sequence(x, h0, B);
    return weighted_sum(gru.states(), weights);
  };
  auto tensors = pair_tensors(gru.params().named("gru.", "gru"), gru.grads().named("gru.", "gru"));
  tensors.push_back({"x", x.data(), d_x.data(), x.size()});
  tensors.push_back({"h0", h0.data(), d_h0.data(), h0.size()});
  const auto checks = check_gradients(tensors, loss);
  ASSERT_EQ(checks.size(), 6u);
  for (const auto& c : checks) EXPECT_GT(c.analytic_norm, 1e-3) << c.name << " gradient is (nearly) zero";
  EXPECT_LT(worst_relative_error(checks), kGradientTolerance) << describe(checks);
  std::cout << describe(checks);
}

TEST(GruGradient, FinalStateOnlyMatchesFullStateGradient) {
  const int B = 3, T = 5, D = 2, H = 4;
  Rng rng(12);
  Gru<double> gru(D, H);
  gru.initialize(rng);
  M x = random_matrix(rng, T * B, D);
  M h0 = random_matrix(rng, B, H);
  M d_final = random_matrix(rng, B, H);
  M d_states = M::Zero(T * B, H);
  d_states.bottomRows(B) = d_final;

  gru.forward_sequence(x, h0, B);
  M dx1, dh1, dx2, dh2;
  gru.zero_grad();
  gru.backward_sequence(d_states, &dx1, &dh1);
  const M gW1 = gru.grads().W_hh;
  gru.zero_grad();
  gru.backward_from_final(d_final, &dx2, &dh2);
  EXPECT_LT((dx1 - dx2).norm(), 1e-14);
  EXPECT_LT((dh1 - dh2).norm(), 1e-14);
  EXPECT_LT((gW1 - gru.grads().W_hh).norm(), 1e-14);
}

// Backward overwrites the stored gates with the gate gradients. A second backward of one
// forward_sequence replays that forward first and gives bit-identical results; in step mode the
// inputs are gone with the gates, so a second pass throws.
TEST(GruGradient, SecondBackwardReplaysSequenceAndRefusesSteps) {
  const int B = 2, T = 4, D = 3, H = 5;
  Rng rng(14);
  Gru<double> gru(D, H);
  gru.initialize(rng);
  const M x = random_matrix(rng, T * B, D), h0 = random_matrix(rng, B, H);
  const M d_states = random_matrix(rng, T * B, H);
  gru.forward_sequence(x, h0, B);
  const M states = gru.states();
  M dx1, dh1, dx2, dh2;
  gru.zero_grad();
  gru.backward_sequence(d_states, &dx1, &dh1);
  const GruParams<double> g1 = gru.grads();
  gru.zero_grad();
  gru.backward_sequence(d_states, &dx2, &dh2);
  EXPECT_EQ(dx1, dx2);
  EXPECT_EQ(dh1, dh2);
  EXPECT_EQ(g1.W_ih, gru.grads().W_ih);
  EXPECT_EQ(g1.W_hh, gru.grads().W_hh);
  EXPECT_EQ(g1.b_ih, gru.grads().b_ih);
  EXPECT_EQ(g1.b_hh, gru.grads().b_hh);
  EXPECT_EQ(states, M(gru.states()));

  gru.begin(h0, T);
  for (int t = 0; t < T; ++t) gru.step(x.middleRows(t * B, B));
  M d_h = M::Zero(B, H), d_x(B, D);
  for (int t = T - 1; t >= 0; --t) gru.backward_step(t, d_h, d_x);
  gru.finish_backward();
  try {
    gru.backward_step(T - 1, d_h, d_x);
    FAIL() << "expected ConfigError";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("consumed"), std::string::npos) << e.what();
  }
  EXPECT_THROW(gru.begin_backward(), ConfigError);
}

// forward_sequence keeps a pointer to its input, so it accepts only a matrix or a map of existing
// storage, never an expression (whose temporary would die with the call).
template <class G, class X, class = void>
struct AcceptsSequence : std::false_type {};
template <class G, class X>
struct AcceptsSequence<G, X,
                       std::void_t<decltype(std::declval<G&>().forward_sequence(std::declval<X>(), std::declval<const M&>(), 1))>>
    : std::true_type {};
static_assert(AcceptsSequence<Gru<double>, const M&>::value, "a matrix is accepted");
static_assert(AcceptsSequence<Gru<double>, Eigen::Map<const M>>::value, "a map is accepted");
static_assert(!AcceptsSequence<Gru<double>, decltype(std::declval<const M&>() * 2.0)>::value,
              "an expression is refused");
static_assert(!AcceptsSequence<Gru<double>, M&&>::value, "a temporary matrix is refused");

TEST(GruGradient, StepModeEqualsSequenceMode) {
  const int B = 2, T = 3, D = 3, H = 4;
  Rng rng(13);
  Gru<double> gru(D, H);
  gru.initialize(rng);
  M x = random_matrix(rng, T * B, D);
  M h0 = random_matrix(rng, B, H);
  const M weights = random_matrix(rng, T * B, H);

  gru.forward_sequence(x, h0, B);
  const M states_seq = gru.states();
  gru.zero_grad();
  M dx_seq, dh0_seq;
  gru.backward_sequence(weights, &dx_seq, &dh0_seq);
  const GruParams<double> grads_seq = gru.grads();

  gru.begin(h0, T);
  for (int t = 0; t < T; ++t) {
    const auto h = gru.step(x.middleRows(t * B, B));
    EXPECT_LT((h - states_seq.middleRows(t * B, B)).norm(), 1e-15);
  }
  gru.zero_grad();
  M d_h = M::Zero(B, H), d_x(B, D), dx_step(T * B, D);
  for (int t = T - 1; t >= 0; --t) {
    d_h += weights.middleRows(t * B, B);
    gru.backward_step(t, d_h, d_x);
    dx_step.middleRows(t * B, B) = d_x;
  }
  gru.finish_backward();
  EXPECT_LT((dx_step - dx_seq).norm(), 1e-14);
  EXPECT_LT((d_h - dh0_seq).norm(), 1e-14);
  EXPECT_LT((gru.grads().W_ih - grads_seq.W_ih).norm(), 1e-14);
  EXPECT_LT((gru.grads().W_hh - grads_seq.W_hh).norm(), 1e-14);
  EXPECT_LT((gru.grads().b_ih - grads_seq.b_ih).norm(), 1e-14);
  EXPECT_LT((gru.grads().b_hh - grads_seq.b_hh).norm(), 1e-14);
}

TEST(DecoderGradient, FeedbackPathParametersInitialStateAndKnownPose) {
  const int B = 2, T = 4, D = 3, H = 5;
  Rng rng(21);
  ResidualDecoder<double> decoder(D, H);
  decoder.initialize(rng);
  // Make W_o large enough that the feedback path matters for the gradient.
  decoder.out().params().W *= 10.0;
  M h0 = random_matrix(rng, B, H, 0.5);
  M pose = random_matrix(rng, B, D);
  const M weights = random_matrix(rng, T * B, D);

  decoder.zero_grad();
  decoder.forward(h0, pose, T);
  M d_h0, d_pose;
  decoder.backward(weights, &d_h0, &d_pose);

  auto loss = [&] {
    decoder.forward(h0, pose, T);
    return weighted_sum(decoder.prediction(), weights);
  };
  auto tensors = pair_tensors(decoder.named_parameters("decoder.", "decoder"),
                              decoder.named_gradients("decoder.", "decoder"));
  tensors.push_back({"h0", h0.data(), d_h0.data(), h0.size()});
  tensors.push_back({"known_pose", pose.data(), d_pose.data(), pose.size()});
  const auto checks = check_gradients(tensors, loss);
  ASSERT_EQ(checks.size(), 8u);
  for (const auto& c : checks) EXPECT_GT(c.analytic_norm, 1e-3) << c.name;
  EXPECT_LT(worst_relative_error(checks), kGradientTolerance) << describe(checks);
  std::cout << describe(checks);
}

// Without the feedback gradient (treating each step's input as a constant) the check must fail:
// the gradient really flows back through y_{t-1} -> x_t.
TEST(DecoderGradient, FeedbackGradientIsNotNegligible) {
  const int B = 2, T = 4, D = 3, H = 5;
  Rng rng(22);
  ResidualDecoder<double> decoder(D, H);
  decoder.initialize(rng);
  decoder.out().params().W *= 10.0;
  M h0 = random_matrix(rng, B, H, 0.5);
  M pose = random_matrix(rng, B, D);
  const M weights = random_matrix(rng, T * B, D);
  decoder.forward(h0, pose, T);
  M d_h0, d_pose;
  decoder.backward(weights, &d_h0, &d_pose);
  // With no feedback, dL/dpose would be only weights(step 0) + (GRU path of step 0).
  EXPECT_GT((d_pose - weights.topRows(B)).norm(), 0.1 * weights.topRows(B).norm());
}

struct ArrangementCase {
  Arrangement arrangement;
  const char* name;
};

class Seq2SeqGradient : public ::testing::TestWithParam<ArrangementCase> {};

TEST_P(Seq2SeqGradient, AllParametersAndInputs) {
  Seq2SeqConfig config;
  config.arrangement = GetParam().arrangement;
  config.motion_dim = 4;
  config.input_dim = config.arrangement == Arrangement::kMotionPretrain ? 4 : 3;
  config.hidden = 5;
  config.encoder_steps = 4;
  config.decoder_steps = 3;
  // Batch 1 runs the forward as matrix-vector products, larger batches as packed GEMMs.
  for (const int B : {1, 2}) {
    SCOPED_TRACE("batch " + std::to_string(B));
    Rng rng(31);
    Seq2Seq<double> model(config);
    model.initialize(rng);
    scale_parameters(model.parameters(), 1.5);
    model.decoder().out().params().W *= 5.0;
    M input = random_matrix(rng, B * config.encoder_steps, config.input_dim);
    M pose = random_matrix(rng, B, config.motion_dim);
    const M target = random_matrix(rng, B * config.decoder_steps, config.motion_dim);

    model.zero_grad();
    M d_pred;
    mse_loss(model.forward(input, pose), target, &d_pred);
    model.backward(d_pred);
    const M d_input = model.d_encoder_input();
    const M d_pose = model.d_known_pose();

    auto loss = [&] { return mse_loss<double>(model.forward(input, pose), target, nullptr); };
    auto tensors = pair_tensors(model.parameters(), model.gradients());
    const size_t n_params = tensors.size();
    EXPECT_EQ(n_params, config.arrangement == Arrangement::kSpeechDeep ? 14u : 10u);
    tensors.push_back({"encoder_input", input.data(), d_input.data(), input.size()});
    tensors.push_back({"known_pose", pose.data(), d_pose.data(), pose.size()});
    const auto checks = check_gradients(tensors, loss);
    for (const auto& c : checks) EXPECT_GT(c.analytic_norm, 1e-6) << c.name;
    EXPECT_LT(worst_relative_error(checks), kGradientTolerance) << describe(checks);
    std::cout << describe(checks);
  }
}

INSTANTIATE_TEST_SUITE_P(Arrangements, Seq2SeqGradient,
                         ::testing::Values(ArrangementCase{Arrangement::kMotionPretrain, "motion_pretrain"},
                                           ArrangementCase{Arrangement::kSpeechShallow, "speech_shallow"},
                                           ArrangementCase{Arrangement::kSpeechDeep, "speech_deep"}),
                         [](const auto& info) { return std::string(info.param.name); });

// A deliberately wrong gradient element must make the check fail, for the right tensor only.
TEST(GradientCheck, ReportsCorruptedGradientElement) {
  const int B = 2, T = 3, D = 3, H = 4;
  Rng rng(41);
  Gru<double> gru(D, H);
  gru.initialize(rng);
  M x = random_matrix(rng, T * B, D);
  M h0 = random_matrix(rng, B, H);
  const M weights = random_matrix(rng, T * B, H);
  gru.zero_grad();
  gru.forward_sequence(x, h0, B);
  gru.backward_sequence(weights, nullptr, nullptr);
  // The bug: one element of dW_hh off by 1% of that tensor's gradient norm.
  gru.grads().W_hh(5, 2) += 0.01 * gru.grads().W_hh.norm();
  auto loss = [&] {
    gru.forward_sequence(x, h0, B);
    return weighted_sum(gru.states(), weights);
  };
  const auto checks =
      check_gradients(pair_tensors(gru.params().named("gru.", "gru"), gru.grads().named("gru.", "gru")), loss);
  ASSERT_EQ(checks.size(), 4u);
  for (const auto& c : checks) {
    if (c.name == "gru.W_hh") {
      EXPECT_GT(c.relative_error, 1e-3) << describe(checks);
    } else {
      EXPECT_LT(c.relative_error, kGradientTolerance) << describe(checks);
    }
  }
  EXPECT_GT(worst_relative_error(checks), kGradientTolerance);
}

// MSE gradient by finite differences (the angle loss is metrics::AngleLoss, tested in test-metrics).
TEST(Loss, MseGradient) {
  Rng rng(51);
  M p = random_matrix(rng, 6, 4), t = random_matrix(rng, 6, 4);
  M d;
  const double l = mse_loss(p, t, &d);
  EXPECT_NEAR(l, (p - t).squaredNorm() / 24.0, 1e-15);
  const auto checks = check_gradients({{"p", p.data(), d.data(), p.size()}},
                                      [&] { return mse_loss<double>(p, t, nullptr); });
  EXPECT_LT(worst_relative_error(checks), kGradientTolerance) << describe(checks);
  std::cout << describe(checks);
  M wrong(5, 4);
  EXPECT_THROW(mse_loss<double>(p, wrong, nullptr), ConfigError);
}

}  // namespace
}  // namespace gesturegru::nn
