// The bfloat16 inference arithmetic of the GRU (Gru::set_arithmetic): against a reference written
// here (double, with W_hh and every step's state rounded to bfloat16 by its own rounding), the same
// bits on every execution path and step by step, and refused where it does not apply. Skipped, with
// a message, on a CPU without AVX512_BF16.
#include "gesturegru/nn/gru.h"
#include "gesturegru/nn/seq2seq.h"
#include "gesturegru/util/error.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstring>

namespace gesturegru::nn {
namespace {

using Mf = Matrix<float>;
using Md = Matrix<double>;

#define SKIP_WITHOUT_BF16()                                                                  \
  if (!cpu_has_bfloat16_arithmetic()) GTEST_SKIP() << "this CPU has no AVX512_BF16 (vdpbf16ps)"

// Round to nearest even, to bfloat16 and back (finite values).
double bf16(float x) {
  std::uint32_t u;
  std::memcpy(&u, &x, sizeof u);
  const std::uint32_t lsb = (u >> 16) & 1u;
  u = (u + 0x7fffu + lsb) & 0xffff0000u;
  float y;
  std::memcpy(&y, &u, sizeof y);
  return y;
}

double sigmoid(double v) { return 1 / (1 + std::exp(-v)); }

// States h_1..h_T (T*B x H, time-major) of a GRU whose recurrent product reads bfloat16 W_hh and h.
Md reference_states(const GruParams<float>& p, const Mf& x, const Mf& h0, int B) {
  const int H = p.hidden(), T = static_cast<int>(x.rows()) / B;
  Md w(3 * H, H);
  for (int i = 0; i < 3 * H; ++i) {
    for (int j = 0; j < H; ++j) w(i, j) = bf16(p.W_hh(i, j));
  }
  Mf h = h0;
  Md states(static_cast<Eigen::Index>(T) * B, H);
  for (int t = 0; t < T; ++t) {
    Mf next(B, H);
    for (int b = 0; b < B; ++b) {
      Eigen::VectorXd hr(H);
      for (int j = 0; j < H; ++j) hr[j] = bf16(h(b, j));
      const Eigen::VectorXd gh = w * hr + p.b_hh.transpose().cast<double>();
      const Eigen::VectorXd gi = p.W_ih.cast<double>() * x.row(t * B + b).transpose().cast<double>() +
                                 p.b_ih.transpose().cast<double>();
      for (int j = 0; j < H; ++j) {
        const double r = sigmoid(gi[j] + gh[j]), z = sigmoid(gi[H + j] + gh[H + j]);
        const double n = std::tanh(gi[2 * H + j] + r * gh[2 * H + j]);
        next(b, j) = static_cast<float>((1 - z) * n + z * h(b, j));
      }
    }
    h = next;
    states.middleRows(static_cast<Eigen::Index>(t) * B, B) = h.cast<double>();
  }
  return states;
}

struct Case {
  int input_dim, hidden, batch, steps;
};

Gru<float> make_gru(const Case& c, std::uint64_t seed) {
  Gru<float> gru(c.input_dim, c.hidden);
  Rng rng(seed);
  gru.initialize(rng);
  return gru;
}

Mf random_matrix(Eigen::Index rows, Eigen::Index cols, std::uint64_t seed) {
  Rng rng(seed);
  Mf m(rows, cols);
  for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = static_cast<float>(rng.uniform(-1, 1));
  return m;
}

TEST(Bfloat16Arithmetic, MatchesTheRoundedReference) {
  SKIP_WITHOUT_BF16();
  // 37 units: a partial block of 16 and an odd pair; 64: whole blocks; 8 rows and more: the 8-row
  // tiles; 37 steps: the input projection in three chunks of at most 16 steps.
  for (const Case c : {Case{5, 37, 3, 6}, Case{7, 64, 11, 5}, Case{3, 48, 1, 8}, Case{4, 40, 5, 37}}) {
    SCOPED_TRACE("H " + std::to_string(c.hidden) + ", B " + std::to_string(c.batch));
    Gru<float> gru = make_gru(c, 7);
    gru.set_threads(1);
    const Mf x = random_matrix(static_cast<Eigen::Index>(c.steps) * c.batch, c.input_dim, 11);
    const Mf h0 = 0.5f * random_matrix(c.batch, c.hidden, 13);
    gru.set_arithmetic(GruArithmetic::kBfloat16);
    EXPECT_EQ(gru.arithmetic(), GruArithmetic::kBfloat16);
    gru.forward_sequence(x, h0, c.batch);
    const Md expected = reference_states(gru.params(), x, h0, c.batch);
    const Md actual = gru.states().cast<double>();
    // Float accumulation of exactly rounded operands against double: a few float roundings.
    EXPECT_LT((actual - expected).cwiseAbs().maxCoeff(), 2e-5);
    // And it is not the float arithmetic: the rounding of W_hh and h shows at this size.
    gru.set_arithmetic(GruArithmetic::kFloat);
    gru.forward_sequence(x, h0, c.batch);
    EXPECT_GT((gru.states().cast<double>() - expected).cwiseAbs().maxCoeff(), 1e-4);
  }
}

TEST(Bfloat16Arithmetic, EveryPathAndStepByStepAgree) {
  SKIP_WITHOUT_BF16();
  const Case c{6, 256, 4, 21};  // 21 steps: two chunks of the bfloat16 input projection
  Gru<float> gru = make_gru(c, 3);
  gru.set_threads(2);
  gru.set_arithmetic(GruArithmetic::kBfloat16);
  const Mf x = random_matrix(static_cast<Eigen::Index>(c.steps) * c.batch, c.input_dim, 5);
  const Mf h0 = Mf::Zero(c.batch, c.hidden);
  gru.set_path(GruPath::kSerial);
  gru.forward_sequence(x, h0, c.batch);
  const Mf serial = gru.states();
  for (const GruPath path : {GruPath::kHiddenSplit, GruPath::kBatchSplit}) {
    gru.set_path(path);
    gru.forward_sequence(x, h0, c.batch);
    EXPECT_EQ(gru.forward_path(), path);
    EXPECT_TRUE(gru.states() == serial) << "path " << static_cast<int>(path);
  }
  // Step by step (the decoder's way) on the serial path: the same bits. One row at a time on the
  // single-row path: its input projection is a matrix-vector product (a different float summation
  // than the serial GEMM, in float arithmetic too), so within float rounding.
  gru.set_path(GruPath::kSerial);
  gru.begin(h0, c.steps);
  for (int t = 0; t < c.steps; ++t) gru.step(x.middleRows(static_cast<Eigen::Index>(t) * c.batch, c.batch));
  EXPECT_TRUE(gru.states() == serial);
  gru.set_path(GruPath::kSingleRow);
  for (int b = 0; b < c.batch; ++b) {
    gru.begin(h0.topRows(1), c.steps);
    for (int t = 0; t < c.steps; ++t) gru.step(x.row(static_cast<Eigen::Index>(t) * c.batch + b));
    EXPECT_EQ(gru.forward_path(), GruPath::kSingleRow);
    for (int t = 0; t < c.steps; ++t) {
      EXPECT_LT((gru.state(t) - serial.row(static_cast<Eigen::Index>(t) * c.batch + b)).cwiseAbs().maxCoeff(), 1e-5f)
          << "row " << b << " step " << t;
    }
  }
}

TEST(Bfloat16Arithmetic, InferenceOnlyFloatOnlyAndTheFloatPathIsUnchanged) {
  SKIP_WITHOUT_BF16();
  const Case c{4, 32, 2, 3};
  Gru<float> gru = make_gru(c, 9);
  const Mf x = random_matrix(static_cast<Eigen::Index>(c.steps) * c.batch, c.input_dim, 2);
  const Mf h0 = Mf::Zero(c.batch, c.hidden);
  gru.forward_sequence(x, h0, c.batch);
  const Mf before = gru.states();
  gru.set_arithmetic(GruArithmetic::kBfloat16);
  gru.forward_sequence(x, h0, c.batch);
  Mf d_x, d_h0;
  EXPECT_THROW(gru.backward_from_final(Mf::Ones(c.batch, c.hidden), &d_x, &d_h0), ConfigError);
  gru.set_arithmetic(GruArithmetic::kFloat);
  gru.forward_sequence(x, h0, c.batch);
  EXPECT_TRUE(gru.states() == before);
  Gru<double> wide(c.input_dim, c.hidden);
  EXPECT_THROW(wide.set_arithmetic(GruArithmetic::kBfloat16), ConfigError);
  EXPECT_EQ(parse_gru_arithmetic("bfloat16"), GruArithmetic::kBfloat16);
  EXPECT_THROW(parse_gru_arithmetic("half"), ConfigError);
}

TEST(Bfloat16Arithmetic, Seq2SeqSetsEveryLayer) {
  SKIP_WITHOUT_BF16();
  Seq2SeqConfig config;
  config.arrangement = Arrangement::kSpeechDeep;
  config.input_dim = 3;
  config.motion_dim = 4;
  config.hidden = 32;
  config.encoder_steps = 6;
  config.decoder_steps = 3;
  Seq2Seq<float> model(config);
  Rng rng(1);
  model.initialize(rng);
  const Mf input = random_matrix(2 * 6, 3, 4), pose = random_matrix(2, 4, 6);
  const Mf exact = model.forward(input, pose);
  model.set_arithmetic(GruArithmetic::kBfloat16);
  for (Gru<float>* gru : {&model.encoder(), model.middle(), &model.decoder().gru()}) {
    EXPECT_EQ(gru->arithmetic(), GruArithmetic::kBfloat16);
  }
  const Mf rounded = model.forward(input, pose);
  const float difference = (rounded - exact).cwiseAbs().maxCoeff();
  EXPECT_GT(difference, 0.0f);
  EXPECT_LT(difference, 0.05f);
  EXPECT_THROW(model.backward(Mf::Ones(rounded.rows(), rounded.cols())), ConfigError);
}

}  // namespace
}  // namespace gesturegru::nn
