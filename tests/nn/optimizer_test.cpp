// Optimisers: exact update rules, global-norm clipping, staircase decay, freezing, state round trip.
#include "gesturegru/nn/optimizer.h"
#include "gesturegru/util/rng.h"
#include "gesturegru/nn/seq2seq.h"
#include "gesturegru/util/error.h"

#include <gtest/gtest.h>

#include <cmath>

namespace gesturegru::nn {
namespace {

using M = Matrix<double>;

// Two "modules" of hand-made tensors.
struct Toy {
  M a = M::Constant(2, 3, 1.0), b = M::Constant(1, 4, -2.0);
  M ga = M::Zero(2, 3), gb = M::Zero(1, 4);
  std::vector<NamedTensor<double>> params() {
    return {{"encoder.a", "encoder", 2, 3, a.data()}, {"decoder.b", "decoder", 1, 4, b.data()}};
  }
  std::vector<NamedTensor<double>> grads() {
    return {{"encoder.a", "encoder", 2, 3, ga.data()}, {"decoder.b", "decoder", 1, 4, gb.data()}};
  }
};

OptimizerOptions sgd(double lr, double clip) {
  OptimizerOptions o;
  o.kind = OptimizerKind::kSgd;
  o.learning_rate = lr;
  o.clip_global_norm = clip;
  return o;
}

TEST(Optimizer, PlainSgdUpdate) {
  Toy toy;
  toy.ga.setConstant(0.5);
  toy.gb.setConstant(-1.0);
  Optimizer<double> opt(sgd(0.1, 0), toy.params(), toy.grads());
  const auto stats = opt.step();
  EXPECT_DOUBLE_EQ(stats.grad_norm, std::sqrt(6 * 0.25 + 4 * 1.0));
  EXPECT_EQ(stats.clip_scale, 1.0);
  EXPECT_TRUE((toy.a.array() == 1.0 - 0.1 * 0.5).all());
  EXPECT_TRUE((toy.b.array() == -2.0 + 0.1).all());
  EXPECT_EQ(opt.step_count(), 1);
}

TEST(Optimizer, GlobalNormClippingScalesAllGradients) {
  Toy toy;
  toy.ga.setConstant(3.0);  // norm = sqrt(6*9 + 4*16) = sqrt(118)
  toy.gb.setConstant(4.0);
  Optimizer<double> opt(sgd(1.0, 5.0), toy.params(), toy.grads());
  const auto stats = opt.step();
  const double norm = std::sqrt(118.0);
  EXPECT_NEAR(stats.grad_norm, norm, 1e-12);
  EXPECT_NEAR(stats.clip_scale, 5.0 / norm, 1e-15);
  EXPECT_NEAR(toy.a(0, 0), 1.0 - 3.0 * 5.0 / norm, 1e-14);
  EXPECT_NEAR(toy.b(0, 0), -2.0 - 4.0 * 5.0 / norm, 1e-14);
  // The clipped update has norm exactly 5 (lr 1).
  EXPECT_NEAR(std::sqrt((toy.a.array() - 1.0).square().sum() + (toy.b.array() + 2.0).square().sum()), 5.0, 1e-12);
}

TEST(Optimizer, NoClippingBelowThreshold) {
  Toy toy;
  toy.ga.setConstant(0.1);
  Optimizer<double> opt(sgd(1.0, 5.0), toy.params(), toy.grads());
  EXPECT_EQ(opt.step().clip_scale, 1.0);
}

TEST(Optimizer, StaircaseLearningRateDecay) {
  Toy toy;
  OptimizerOptions o;  // defaults: 0.005, x0.95 every 10000
  Optimizer<double> opt(o, toy.params(), toy.grads());
  EXPECT_DOUBLE_EQ(opt.learning_rate(), 0.005);
  opt.set_step_count(9999);
  EXPECT_DOUBLE_EQ(opt.learning_rate(), 0.005);
  opt.set_step_count(10000);
  EXPECT_DOUBLE_EQ(opt.learning_rate(), 0.005 * 0.95);
  opt.set_step_count(25000);
  EXPECT_DOUBLE_EQ(opt.learning_rate(), 0.005 * 0.95 * 0.95);
  o.lr_decay_every = 0;
  Optimizer<double> constant(o, toy.params(), toy.grads());
  constant.set_step_count(1000000);
  EXPECT_DOUBLE_EQ(constant.learning_rate(), 0.005);
}

TEST(Optimizer, FrozenModuleIsNotUpdatedNorCounted) {
  Toy toy;
  toy.ga.setConstant(100.0);  // would dominate the norm
  toy.gb.setConstant(1.0);
  Optimizer<double> opt(sgd(0.5, 5.0), toy.params(), toy.grads());
  opt.set_frozen_modules({"encoder"});
  const auto stats = opt.step();
  EXPECT_DOUBLE_EQ(stats.grad_norm, 2.0);  // sqrt(4 * 1)
  EXPECT_EQ(stats.clip_scale, 1.0);
  EXPECT_TRUE((toy.a.array() == 1.0).all());
  EXPECT_TRUE((toy.b.array() == -2.5).all());
  EXPECT_THROW(opt.set_frozen_modules({"middle"}), ConfigError);
}

TEST(Optimizer, MomentumMatchesHandComputation) {
  Toy toy;
  OptimizerOptions o = sgd(0.1, 0);
  o.kind = OptimizerKind::kMomentum;
  o.momentum = 0.9;
  Optimizer<double> opt(o, toy.params(), toy.grads());
  toy.ga.setConstant(1.0);
  opt.step();  // v = 1, a = 1 - 0.1
  toy.ga.setConstant(2.0);
  opt.step();  // v = 0.9 + 2 = 2.9, a = 0.9 - 0.29
  EXPECT_NEAR(toy.a(1, 2), 0.9 - 0.29, 1e-15);
  const auto state = opt.state();
  ASSERT_EQ(state.size(), 2u);
  EXPECT_EQ(state[0].name, "velocity.encoder.a");
  EXPECT_EQ(state[0].module, "encoder");
  EXPECT_NEAR(state[0].data[0], 2.9, 1e-15);
}

TEST(Optimizer, AdamMatchesHandComputation) {
  Toy toy;
  OptimizerOptions o = sgd(0.01, 0);
  o.kind = OptimizerKind::kAdam;
  Optimizer<double> opt(o, toy.params(), toy.grads());
  double m = 0, v = 0, p = 1.0;
  const double grads[3] = {0.5, -1.5, 2.0};
  for (int t = 1; t <= 3; ++t) {
    toy.ga.setConstant(grads[t - 1]);
    opt.step();
    m = 0.9 * m + 0.1 * grads[t - 1];
    v = 0.999 * v + 0.001 * grads[t - 1] * grads[t - 1];
    const double mh = m / (1 - std::pow(0.9, t)), vh = v / (1 - std::pow(0.999, t));
    p -= 0.01 * mh / (std::sqrt(vh) + 1e-8);
    EXPECT_NEAR(toy.a(0, 1), p, 1e-15) << "step " << t;
  }
  const auto state = opt.state();
  ASSERT_EQ(state.size(), 4u);
  EXPECT_EQ(state[1].name, "adam_m.decoder.b");
  EXPECT_EQ(state[2].name, "adam_v.encoder.a");
}

// Saving the parameters, the state tensors and the step count and restoring them into a new
// optimiser continues the run exactly.
TEST(Optimizer, StateRoundTripContinuesIdentically) {
  Seq2SeqConfig config;
  config.arrangement = Arrangement::kSpeechShallow;
  config.input_dim = 3;
  config.motion_dim = 4;
  config.hidden = 8;
  config.encoder_steps = 5;
  config.decoder_steps = 3;
  OptimizerOptions o;
  o.kind = OptimizerKind::kAdam;
  o.learning_rate = 0.01;
  o.lr_decay_every = 2;
  o.lr_decay = 0.5;
  Rng rng(3);
  Seq2Seq<double> a(config), b(config);
  a.initialize(rng);
  M input(2 * 5, 3), pose(2, 4), d_pred(2 * 3, 4);
  for (auto* m : {&input, &pose, &d_pred}) {
    for (Eigen::Index i = 0; i < m->size(); ++i) m->data()[i] = rng.uniform(-1, 1);
  }
  auto train_step = [&](Seq2Seq<double>& model, Optimizer<double>& opt) {
    model.zero_grad();
    model.forward(input, pose);
    model.backward(d_pred);
    opt.step();
  };
  Optimizer<double> opt_a(o, a.parameters(), a.gradients());
  for (int i = 0; i < 3; ++i) train_step(a, opt_a);
  // "Checkpoint": copy parameters, state and step count into b.
  copy_module(a, b, "encoder");
  copy_module(a, b, "decoder");
  Optimizer<double> opt_b(o, b.parameters(), b.gradients());
  const auto sa = opt_a.state(), sb = opt_b.state();
  ASSERT_EQ(sa.size(), sb.size());
  for (size_t i = 0; i < sa.size(); ++i) sb[i].map() = sa[i].map();
  opt_b.set_step_count(opt_a.step_count());
  for (int i = 0; i < 3; ++i) {
    train_step(a, opt_a);
    train_step(b, opt_b);
  }
  const auto pa = a.parameters(), pb = b.parameters();
  for (size_t i = 0; i < pa.size(); ++i) EXPECT_TRUE(pa[i].map() == pb[i].map()) << pa[i].name;
}

TEST(Optimizer, RejectsBadOptionsAndMismatchedTensors) {
  Toy toy;
  OptimizerOptions o;
  o.learning_rate = -1;
  EXPECT_THROW(Optimizer<double>(o, toy.params(), toy.grads()), ConfigError);
  o = OptimizerOptions();
  o.beta2 = 1.0;
  EXPECT_THROW(o.validate(), ConfigError);
  // A rate of 0 learns nothing; the error names the config key.
  o = OptimizerOptions();
  o.learning_rate = 0;
  try {
    o.validate();
    ADD_FAILURE() << "learning_rate 0 accepted";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("'optim.learning_rate'"), std::string::npos) << e.what();
  }
  auto grads = toy.grads();
  grads[1].cols = 3;
  EXPECT_THROW(Optimizer<double>(OptimizerOptions(), toy.params(), grads), ConfigError);
  EXPECT_EQ(parse_optimizer_kind("adam"), OptimizerKind::kAdam);
  EXPECT_EQ(to_string(OptimizerKind::kMomentum), "momentum");
  EXPECT_THROW(parse_optimizer_kind("rmsprop"), ConfigError);
}

TEST(Optimizer, NonFiniteGradientIsARuntimeFailure) {
  Toy toy;
  toy.gb(0, 1) = std::nan("");
  Optimizer<double> opt(sgd(0.1, 5), toy.params(), toy.grads());
  EXPECT_THROW(opt.step(), RuntimeFailure);
}

}  // namespace
}  // namespace gesturegru::nn
