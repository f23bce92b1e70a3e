// Seq2Seq structure: parameter names and shapes, configuration checks, initialisation ranges and
// determinism, copying a pretrained decoder, float vs double agreement, workspace reuse, and the
// RNG's determinism and state round trip.
#include "gesturegru/nn/loss.h"
#include "gesturegru/util/rng.h"
#include "gesturegru/nn/seq2seq.h"
#include "gesturegru/util/error.h"

#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <map>
#include <iostream>
#include <set>

// Counts heap allocations while enabled (glibc: forwards to __libc_malloc). Used to show that the
// number of allocations of a training iteration does not grow with the number of time steps.
#if defined(__GLIBC__) && !defined(__SANITIZE_ADDRESS__)
#define GESTUREGRU_COUNT_MALLOC 1
namespace {
std::atomic<bool> g_counting{false};
std::atomic<long> g_allocations{0};
}  // namespace
extern "C" void* __libc_malloc(size_t);
extern "C" void* malloc(size_t n) {
  if (g_counting.load(std::memory_order_relaxed)) g_allocations.fetch_add(1, std::memory_order_relaxed);
  return __libc_malloc(n);
}
#endif

namespace gesturegru::nn {
namespace {

using M = Matrix<double>;

Seq2SeqConfig tiny(Arrangement a) {
  Seq2SeqConfig c;
  c.arrangement = a;
  c.motion_dim = 4;
  c.input_dim = a == Arrangement::kMotionPretrain ? 4 : 3;
  c.hidden = 6;
  c.encoder_steps = 5;
  c.decoder_steps = 3;
  return c;
}

template <class T>
Matrix<T> random_matrix(Rng& rng, Eigen::Index rows, Eigen::Index cols) {
  Matrix<T> m(rows, cols);
  for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = static_cast<T>(rng.uniform(-1, 1));
  return m;
}

TEST(Seq2Seq, ParameterNamesShapesAndModules) {
  Seq2Seq<double> deep(tiny(Arrangement::kSpeechDeep));
  std::map<std::string, std::pair<int, int>> shapes;
  std::set<std::string> modules;
  for (const auto& p : deep.parameters()) {
    shapes[p.name] = {p.rows, p.cols};
    modules.insert(p.module);
    EXPECT_EQ(p.name.substr(0, p.module.size() + 1), p.module + ".");
  }
  const int H = 6;
  const std::map<std::string, std::pair<int, int>> expected = {
      {"encoder.gru.W_ih", {3 * H, 3}}, {"encoder.gru.W_hh", {3 * H, H}}, {"encoder.gru.b_ih", {1, 3 * H}},
      {"encoder.gru.b_hh", {1, 3 * H}}, {"middle.gru.W_ih", {3 * H, H}},  {"middle.gru.W_hh", {3 * H, H}},
      {"middle.gru.b_ih", {1, 3 * H}},  {"middle.gru.b_hh", {1, 3 * H}},  {"decoder.gru.W_ih", {3 * H, 4}},
      {"decoder.gru.W_hh", {3 * H, H}}, {"decoder.gru.b_ih", {1, 3 * H}}, {"decoder.gru.b_hh", {1, 3 * H}},
      {"decoder.out.W", {4, H}},        {"decoder.out.b", {1, 4}}};
  EXPECT_EQ(shapes, expected);
  EXPECT_EQ(modules, (std::set<std::string>{"encoder", "middle", "decoder"}));
  EXPECT_EQ(deep.modules(), (std::vector<std::string>{"encoder", "middle", "decoder"}));
  std::int64_t count = 0;
  for (const auto& [name, s] : expected) count += s.first * s.second;
  EXPECT_EQ(deep.parameter_count(), count);
  // Gradients mirror the parameters.
  const auto params = deep.parameters(), grads = deep.gradients();
  ASSERT_EQ(params.size(), grads.size());
  for (size_t i = 0; i < params.size(); ++i) {
    EXPECT_EQ(params[i].name, grads[i].name);
    EXPECT_NE(params[i].data, grads[i].data);
  }
  Seq2Seq<double> shallow(tiny(Arrangement::kSpeechShallow));
  EXPECT_EQ(shallow.parameters().size(), 10u);
  EXPECT_EQ(shallow.middle(), nullptr);
  EXPECT_EQ(find_tensor(shallow.parameters(), "decoder.out.W", "model").rows, 4);
  EXPECT_THROW(find_tensor(shallow.parameters(), "middle.gru.W_ih", "model"), ConfigError);
}

TEST(Seq2Seq, PaperConfigurations) {
  const auto pre = Seq2SeqConfig::paper(Arrangement::kMotionPretrain);
  EXPECT_EQ(pre.hidden, 1024);
  EXPECT_EQ(pre.encoder_steps, 200);
  EXPECT_EQ(pre.decoder_steps, 15);
  EXPECT_EQ(pre.input_dim, 54);
  const auto speech = Seq2SeqConfig::paper(Arrangement::kSpeechDeep);
  EXPECT_EQ(speech.input_dim, 27);
  EXPECT_EQ(speech.motion_dim, 54);
  EXPECT_EQ(speech.decoder_steps, 20);
  EXPECT_EQ(parse_arrangement("speech_deep"), Arrangement::kSpeechDeep);
  EXPECT_EQ(to_string(Arrangement::kMotionPretrain), "motion_pretrain");
  EXPECT_THROW(parse_arrangement("deep"), ConfigError);
}

TEST(Seq2Seq, ConfigAndShapeErrorsNameTheProblem) {
  auto c = tiny(Arrangement::kMotionPretrain);
  c.input_dim = 3;
  try {
    c.validate();
    FAIL() << "expected ConfigError";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("input_dim"), std::string::npos) << e.what();
  }
  c = tiny(Arrangement::kSpeechShallow);
  c.hidden = 0;
  EXPECT_THROW(Seq2Seq<double> m(c), ConfigError);
  Seq2Seq<double> model(tiny(Arrangement::kSpeechShallow));
  Rng rng(1);
  model.initialize(rng);
  const M pose = M::Zero(2, 4);
  try {
    model.forward(M::Zero(2 * 4, 3), pose);  // 4 steps instead of 5
    FAIL() << "expected ConfigError";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("encoder_input"), std::string::npos) << e.what();
  }
  EXPECT_THROW(model.forward(M::Zero(2 * 5, 3), M::Zero(2, 5)), ConfigError);
  EXPECT_THROW(model.backward(M::Zero(2 * 3, 4)), ConfigError);  // before any forward
}

// encode() of many windows at once, then decode() of any rows, equals forward() of each window:
// the split that lets predict batch the encoders of chained windows.
TEST(Seq2Seq, EncodeThenDecodeEqualsForwardPerWindow) {
  for (Arrangement a : {Arrangement::kSpeechShallow, Arrangement::kSpeechDeep}) {
    SCOPED_TRACE(to_string(a));
    const Seq2SeqConfig c = tiny(a);
    Seq2Seq<double> model(c);
    Rng rng(5);
    model.initialize(rng);
    const int W = 4;
    const M windows = random_matrix<double>(rng, W * c.encoder_steps, c.input_dim);
    const M poses = random_matrix<double>(rng, W, c.motion_dim);
    const M states = model.encode(windows);  // W x H
    ASSERT_EQ(states.rows(), W);
    ASSERT_EQ(states.cols(), c.hidden);
    EXPECT_THROW(model.backward(M::Zero(c.decoder_steps, c.motion_dim)), ConfigError);  // no forward
    for (int w = 0; w < W; ++w) {
      const M one_state = states.row(w), one_pose = poses.row(w);
      const M decoded = model.decode(one_state, one_pose);
      const M expected = model.forward(windows.middleRows(w * c.encoder_steps, c.encoder_steps), one_pose);
      EXPECT_LT((decoded - expected).cwiseAbs().maxCoeff(), 1e-12) << "window " << w;
    }
    // Rows in another order and several at once.
    const M reversed = states.colwise().reverse();
    const M pair = reversed.topRows(2), pair_poses = poses.colwise().reverse().topRows(2);
    const M decoded = model.decode(pair, pair_poses);
    const M last = model.forward(windows.bottomRows(c.encoder_steps), poses.bottomRows(1));
    EXPECT_LT((decoded.topRows(c.decoder_steps) - last).cwiseAbs().maxCoeff(), 1e-12);
    EXPECT_THROW(model.decode(states, poses.topRows(2)), ConfigError);  // 4 states, 2 poses
    EXPECT_THROW(model.encode(M::Zero(c.encoder_steps + 1, c.input_dim)), ConfigError);
  }
}

// Batch 1 (matrix-vector products on the unpacked weights) gives what the same sequence gives
// as a row of a larger batch (packed GEMMs), for every arrangement.
TEST(Seq2Seq, BatchOneEqualsARowOfALargerBatch) {
  for (Arrangement a : {Arrangement::kMotionPretrain, Arrangement::kSpeechShallow, Arrangement::kSpeechDeep}) {
    SCOPED_TRACE(to_string(a));
    const Seq2SeqConfig c = tiny(a);
    Seq2Seq<double> model(c);
    Rng rng(8);
    model.initialize(rng);
    const int B = 3;
    const M input = random_matrix<double>(rng, B * c.encoder_steps, c.input_dim);
    const M pose = random_matrix<double>(rng, B, c.motion_dim);
    const M batched = model.forward(input, pose);
    for (int b = 0; b < B; ++b) {
      const M one = model.forward(input.middleRows(b * c.encoder_steps, c.encoder_steps), pose.middleRows(b, 1));
      EXPECT_LT((one - batched.middleRows(b * c.decoder_steps, c.decoder_steps)).cwiseAbs().maxCoeff(), 1e-12)
          << "row " << b;
    }
  }
}

TEST(Seq2Seq, InitialisationRangesAndDeterminism) {
  const auto c = tiny(Arrangement::kSpeechDeep);
  Seq2Seq<double> a(c), b(c), other(c);
  Rng r1(42), r2(42), r3(43);
  a.initialize(r1);
  b.initialize(r2);
  other.initialize(r3);
  const auto pa = a.parameters(), pb = b.parameters(), po = other.parameters();
  const double k = 1.0 / std::sqrt(6.0);
  bool any_difference = false;
  for (size_t i = 0; i < pa.size(); ++i) {
    EXPECT_TRUE(pa[i].map() == pb[i].map()) << pa[i].name;
    any_difference |= !(pa[i].map() == po[i].map());
    const double limit = pa[i].name.rfind("decoder.out.", 0) == 0 ? 0.04 : k;
    EXPECT_LE(pa[i].map().cwiseAbs().maxCoeff(), limit) << pa[i].name;
    EXPECT_GT(pa[i].map().cwiseAbs().maxCoeff(), 0.5 * limit) << pa[i].name;  // uses the range
  }
  EXPECT_TRUE(any_difference);
}

TEST(Seq2Seq, CopyDecoderFromPretrainedModel) {
  auto pre_config = tiny(Arrangement::kMotionPretrain);
  Seq2Seq<float> pretrained(pre_config), speech(tiny(Arrangement::kSpeechDeep));
  Rng rng(5);
  pretrained.initialize(rng);
  speech.initialize(rng);
  const Matrix<float> encoder_before = speech.encoder().params().W_ih;
  copy_module(pretrained, speech, "decoder");
  EXPECT_TRUE(speech.decoder().gru().params().W_hh == pretrained.decoder().gru().params().W_hh);
  EXPECT_TRUE(speech.decoder().out().params().W == pretrained.decoder().out().params().W);
  EXPECT_TRUE(speech.decoder().out().params().b == pretrained.decoder().out().params().b);
  EXPECT_TRUE(speech.encoder().params().W_ih == encoder_before);

  auto wide = tiny(Arrangement::kSpeechShallow);
  wide.hidden = 7;
  Seq2Seq<float> mismatched(wide);
  try {
    copy_module(pretrained, mismatched, "decoder");
    FAIL() << "expected ConfigError";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("decoder.gru.W_ih"), std::string::npos) << e.what();
  }
  EXPECT_THROW(copy_module(pretrained, speech, "middle"), ConfigError);  // the source has none
}

// The same weights in float and double give the same prediction up to float rounding.
TEST(Seq2Seq, FloatAgreesWithDouble) {
  const auto c = tiny(Arrangement::kSpeechDeep);
  Seq2Seq<double> d(c);
  Seq2Seq<float> f(c);
  Rng rng(9);
  d.initialize(rng);
  const auto pd = d.parameters();
  const auto pf = f.parameters();
  for (size_t i = 0; i < pd.size(); ++i) pf[i].map() = pd[i].map().cast<float>();
  const M input = random_matrix<double>(rng, 2 * 5, 3), pose = random_matrix<double>(rng, 2, 4);
  const M& yd = d.forward(input, pose);
  const Matrix<float>& yf = f.forward(input.cast<float>(), pose.cast<float>());
  EXPECT_LT((yf.cast<double>() - yd).norm() / yd.norm(), 1e-5);
}

// Batch-major layout: sequence b of the batch gives the same prediction when run alone.
TEST(Seq2Seq, BatchMajorRowsAreIndependentSequences) {
  const auto c = tiny(Arrangement::kSpeechShallow);
  Seq2Seq<double> model(c);
  Rng rng(10);
  model.initialize(rng);
  const M input = random_matrix<double>(rng, 3 * 5, 3), pose = random_matrix<double>(rng, 3, 4);
  const M all = model.forward(input, pose);
  for (int b = 0; b < 3; ++b) {
    const M one = model.forward(input.middleRows(b * 5, 5), pose.middleRows(b, 1));
    EXPECT_LT((one - all.middleRows(b * 3, 3)).norm(), 1e-14) << "sequence " << b;
  }
  // A longer decoder run starts with the same frames.
  const M longer = model.forward(input, pose, 6);
  ASSERT_EQ(longer.rows(), 3 * 6);
  for (int b = 0; b < 3; ++b) EXPECT_LT((longer.middleRows(b * 6, 3) - all.middleRows(b * 3, 3)).norm(), 1e-14);
}

#ifdef GESTUREGRU_COUNT_MALLOC
// Workspaces are allocated once per shape: once they exist, a training iteration (forward, loss,
// backward) allocates nothing, for short and long sequences.
TEST(Seq2Seq, NoAllocationsInsideTheTimeLoop) {
  auto count_for = [](int encoder_steps, int decoder_steps, int B) {
    Seq2SeqConfig c;
    c.arrangement = Arrangement::kSpeechDeep;
    c.input_dim = 27;
    c.motion_dim = 54;
    c.hidden = 256;  // large enough for the threaded recurrent kernel
    c.encoder_steps = encoder_steps;
    c.decoder_steps = decoder_steps;
    Seq2Seq<float> model(c);
    Rng rng(1);
    model.initialize(rng);
    const Matrix<float> input = random_matrix<float>(rng, B * encoder_steps, 27);
    const Matrix<float> pose = random_matrix<float>(rng, B, 54);
    const Matrix<float> target = random_matrix<float>(rng, B * decoder_steps, 54);
    Matrix<float> d_pred;
    long count = 0;
    for (int iteration = 0; iteration < 3; ++iteration) {
      g_allocations = 0;
      g_counting = iteration == 2;  // after the workspaces exist
      model.zero_grad();
      mse_loss(model.forward(input, pose), target, &d_pred);
      model.backward(d_pred);
      g_counting = false;
      count = g_allocations;
    }
    return count;
  };
  // B 4: >= 2 rows per thread, the encoders take the batch-split path; B 1: matrix-vector products.
  for (const int B : {4, 1}) {
    const long short_run = count_for(10, 5, B);
    const long long_run = count_for(50, 20, B);
    std::cout << "batch " << B << ", allocations per iteration: " << short_run << " (10+5 steps), " << long_run
              << " (50+20 steps)\n";
    // All products use packing buffers owned by the layers, so a repeated iteration allocates nothing.
    EXPECT_EQ(short_run, 0) << "batch " << B;
    EXPECT_EQ(long_run, 0) << "batch " << B;
  }
}
#endif

// The threaded recurrent kernels give the same forward and backward as one thread: batch rows split
// per thread (B 6; B 3 stays on one thread) and, in step mode, hidden units split per thread, with H
// not a multiple of the chunk alignment.
TEST(Gru, ThreadedKernelsMatchSingleThread) {
  for (const int B : {3, 6}) {
    SCOPED_TRACE("batch " + std::to_string(B));
    const int T = 4, D = 5, H = 260;
    Rng rng(77);
    Gru<double> gru(D, H);
    gru.initialize(rng);
    const M x = random_matrix<double>(rng, T * B, D), h0 = random_matrix<double>(rng, B, H);
    const M d_states = random_matrix<double>(rng, T * B, H);
    auto run = [&](int threads, M* states, M* dx, M* dh0, GruParams<double>* grads) {
      const ScopedThreadCount scoped(threads);
      gru.zero_grad();
      gru.forward_sequence(x, h0, B);
      *states = gru.states();
      gru.backward_sequence(d_states, dx, dh0);
      *grads = gru.grads();
    };
    M s1, dx1, dh1, s2, dx2, dh2;
    GruParams<double> g1, g2;
    run(1, &s1, &dx1, &dh1, &g1);
    run(2, &s2, &dx2, &dh2, &g2);
    EXPECT_LT((s1 - s2).norm() / s1.norm(), 1e-13);
    EXPECT_LT((dx1 - dx2).norm() / dx1.norm(), 1e-13);
    EXPECT_LT((dh1 - dh2).norm() / dh1.norm(), 1e-13);
    EXPECT_LT((g1.W_hh - g2.W_hh).norm() / g1.W_hh.norm(), 1e-13);
    EXPECT_LT((g1.W_ih - g2.W_ih).norm() / g1.W_ih.norm(), 1e-13);
    EXPECT_LT((g1.b_hh - g2.b_hh).norm() / g1.b_hh.norm(), 1e-13);
    // Step mode (the decoder's path, always split by units) agrees as well.
    {
      const ScopedThreadCount two(2);
      gru.begin(h0, T);
      for (int t = 0; t < T; ++t) gru.step(x.middleRows(t * B, B));
    }
    EXPECT_LT((M(gru.states()) - s1).norm() / s1.norm(), 1e-13);
  }
}

// The decoder's batch-row split (B >= 2 rows per thread) gives the same prediction and gradients as
// one thread.
TEST(ResidualDecoder, ThreadedRowsMatchSingleThread) {
  const int B = 6, T = 5, D = 7, H = 260;
  Rng rng(78);
  ResidualDecoder<double> decoder(D, H);
  decoder.initialize(rng);
  decoder.out().params().W *= 5.0;
  const M h0 = random_matrix<double>(rng, B, H), pose = random_matrix<double>(rng, B, D);
  const M d_pred = random_matrix<double>(rng, T * B, D);
  auto run = [&](int threads, M* pred, M* dh0, M* dpose, std::vector<M>* grads) {
    const ScopedThreadCount scoped(threads);
    decoder.zero_grad();
    decoder.forward(h0, pose, T);
    *pred = decoder.prediction();
    decoder.backward(d_pred, dh0, dpose);
    grads->clear();
    for (const auto& g : decoder.named_gradients("decoder.", "decoder")) grads->push_back(g.map());
  };
  M p1, dh1, dp1, p2, dh2, dp2;
  std::vector<M> g1, g2;
  run(1, &p1, &dh1, &dp1, &g1);
  run(2, &p2, &dh2, &dp2, &g2);
  EXPECT_LT((p1 - p2).norm() / p1.norm(), 1e-13);
  EXPECT_LT((dh1 - dh2).norm() / dh1.norm(), 1e-13);
  EXPECT_LT((dp1 - dp2).norm() / dp1.norm(), 1e-13);
  ASSERT_EQ(g1.size(), g2.size());
  for (size_t i = 0; i < g1.size(); ++i) EXPECT_LT((g1[i] - g2[i]).norm() / g1[i].norm(), 1e-13) << i;
}

TEST(Rng, DeterministicUniformRangesAndStateRoundTrip) {
  Rng a(123), b(123);
  for (int i = 0; i < 100; ++i) EXPECT_EQ(a.next_u64(), b.next_u64());
  // mt19937_64's 10000th output for the default seed is fixed by the C++ standard.
  Rng standard(5489u);
  std::uint64_t v = 0;
  for (int i = 0; i < 10000; ++i) v = standard.next_u64();
  EXPECT_EQ(v, 9981545732273789042ull);
  Rng r(7);
  double lo = 1, hi = 0, sum = 0;
  for (int i = 0; i < 20000; ++i) {
    const double u = r.uniform01();
    lo = std::min(lo, u);
    hi = std::max(hi, u);
    sum += u;
    const auto k = r.uniform_int(7);
    ASSERT_LT(k, 7u);
  }
  EXPECT_GE(lo, 0.0);
  EXPECT_LT(hi, 1.0);
  EXPECT_NEAR(sum / 20000, 0.5, 0.01);
  const std::string saved = r.state();
  const double next1 = r.normal(), next2 = r.uniform(-3, 3);
  Rng restored(0);
  restored.set_state(saved);
  EXPECT_EQ(restored.normal(), next1);
  EXPECT_EQ(restored.uniform(-3, 3), next2);
  EXPECT_THROW(restored.set_state("not a state"), DataError);
}

}  // namespace
}  // namespace gesturegru::nn
