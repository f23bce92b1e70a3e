// End-to-end learning on a small deterministic task: continue sums of sinusoids (4 channels,
// random phase per sequence) from 20 seed frames for 10 frames, with the motion-pretraining
// arrangement in float. The stated goal: on 32 held-out windows the MSE falls below 10% of the
// zero-velocity baseline's (repeat the last seed frame) within 400 steps (Adam, lr 0.01) / 1500
// steps (Martinez's plain SGD with clipping at 5, lr 0.1 instead of 0.005 for this tiny model).
#include "gesturegru/nn/loss.h"
#include "gesturegru/nn/optimizer.h"
#include "gesturegru/util/rng.h"
#include "gesturegru/nn/seq2seq.h"

#include <gtest/gtest.h>

#include <cmath>
#include <iostream>

namespace gesturegru::nn {
namespace {

using F = Matrix<float>;
constexpr int kSeed = 20, kFuture = 10, kDim = 4;

struct Batch {
  F seed, known, future;  // B*20 x 4, B x 4, B*10 x 4 (batch-major)
};

Batch make_batch(Rng& rng, int B) {
  const double freq[kDim] = {0.21, 0.33, 0.47, 0.15}, amp[kDim] = {1.0, 0.7, 0.5, 1.2};
  Batch b{F(B * kSeed, kDim), F(B, kDim), F(B * kFuture, kDim)};
  for (int s = 0; s < B; ++s) {
    double phase[kDim];
    for (double& p : phase) p = rng.uniform(0, 2 * 3.14159265358979);
    for (int t = 0; t < kSeed + kFuture; ++t) {
      for (int d = 0; d < kDim; ++d) {
        const float v = static_cast<float>(amp[d] * std::sin(freq[d] * t + phase[d]) +
                                           0.3 * std::sin(2.1 * freq[d] * t + phase[(d + 1) % kDim]));
        if (t < kSeed) {
          b.seed(s * kSeed + t, d) = v;
        } else {
          b.future(s * kFuture + t - kSeed, d) = v;
        }
      }
    }
    b.known.row(s) = b.seed.row(s * kSeed + kSeed - 1);
  }
  return b;
}

double zero_velocity_mse(const Batch& b, int B) {
  F repeat(B * kFuture, kDim);
  for (int s = 0; s < B; ++s) {
    for (int t = 0; t < kFuture; ++t) repeat.row(s * kFuture + t) = b.known.row(s);
  }
  return mse_loss<float>(repeat, b.future, nullptr);
}

double train(OptimizerOptions options, int steps, double* baseline) {
  Seq2SeqConfig config;
  config.arrangement = Arrangement::kMotionPretrain;
  config.input_dim = config.motion_dim = kDim;
  config.hidden = 32;
  config.encoder_steps = kSeed;
  config.decoder_steps = kFuture;
  Seq2Seq<float> model(config);
  Rng rng(2024);
  model.initialize(rng);
  Optimizer<float> optimizer(options, model.parameters(), model.gradients());
  Rng validation_rng(99);
  const Batch validation = make_batch(validation_rng, 32);
  *baseline = zero_velocity_mse(validation, 32);
  F d_pred;
  for (int step = 0; step < steps; ++step) {
    const Batch batch = make_batch(rng, 16);
    model.zero_grad();
    mse_loss(model.forward(batch.seed, batch.known), batch.future, &d_pred);
    model.backward(d_pred);
    optimizer.step();
  }
  return mse_loss<float>(model.forward(validation.seed, validation.known), validation.future, nullptr);
}

TEST(Training, AdamLearnsSinusoidContinuation) {
  OptimizerOptions options;
  options.kind = OptimizerKind::kAdam;
  options.learning_rate = 0.01;
  options.lr_decay_every = 0;
  double baseline = 0;
  const double loss = train(options, 400, &baseline);
  std::cout << "Adam: validation MSE " << loss << ", zero-velocity " << baseline << " (ratio " << loss / baseline
            << ")\n";
  EXPECT_LT(loss, 0.1 * baseline);
}

TEST(Training, ClippedSgdLearnsSinusoidContinuation) {
  OptimizerOptions options;  // plain SGD, clip 5, decay 0.95 every 10k (inactive here)
  options.learning_rate = 0.1;
  double baseline = 0;
  const double loss = train(options, 1500, &baseline);
  std::cout << "SGD: validation MSE " << loss << ", zero-velocity " << baseline << " (ratio " << loss / baseline
            << ")\n";
  EXPECT_LT(loss, 0.1 * baseline);
}

}  // namespace
}  // namespace gesturegru::nn
