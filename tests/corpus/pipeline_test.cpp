// The corpus loader with the real exponential-map representation on a generated synthetic corpus.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <sstream>

#include "common/test_util.h"
#include "gesturegru/corpus/corpus.h"
#include "gesturegru/corpus/synthetic.h"

namespace gesturegru::corpus {
namespace {

TEST(SyntheticPipeline, LoadsAtFiftyFpsWithEqualLengthsAndCorrelatedFeatures) {
  testing::TempDir dir;
  SyntheticCorpusOptions s;
  s.out_dir = dir.path().string();
  s.takes = 3;
  s.seconds = 20.0;
  s.validation_takes = 1;
  write_synthetic_corpus(s);

  CorpusOptions o;
  o.folder = dir.path().string();
  std::ostringstream log;
  const Corpus c = Corpus::load(o, audio::LogMelOptions{}, motion::RepresentationOptions{}, log);
  EXPECT_EQ(c.representation().kind(), "expmap");
  EXPECT_EQ(c.motion_dim(), 3 + 14 * 3);  // root position + an exp map per joint
  ASSERT_EQ(c.takes().size(), 3u);
  EXPECT_EQ(c.training_takes().size(), 2u);  // the manifest's split
  EXPECT_EQ(c.validation_takes()[0]->name, "take_002");
  for (const Take& t : c.takes()) {
    // 20 s: 1000 audio frames; the 59.94 fps motion resamples to floor(1198 * 50 / 59.94) + 1 = 1000.
    EXPECT_NEAR(t.num_frames(), 1000, 1) << t.name;
    EXPECT_EQ(t.audio.rows(), t.motion.rows());
  }
  EXPECT_EQ(c.stats().motion_computed, 3);
  EXPECT_TRUE(log.str().find("warning") == std::string::npos) << log.str();

  // Loudness (mean log-mel) at frame f predicts the motion speed ~0.15 s (8 frames) later.
  const Take& t = c.takes()[0];
  std::vector<double> loud, speed;
  const int lag = 8;
  for (int f = 1; f + lag < t.num_frames(); ++f) {
    loud.push_back(t.audio.row(f).cast<double>().mean());
    speed.push_back((t.motion.row(f + lag).tail(c.motion_dim() - 3) - t.motion.row(f + lag - 1).tail(c.motion_dim() - 3))
                        .cast<double>()
                        .norm());
  }
  const auto n = static_cast<double>(loud.size());
  double ml = 0, ms = 0;
  for (std::size_t i = 0; i < loud.size(); ++i) ml += loud[i] / n, ms += speed[i] / n;
  double sls = 0, sll = 0, sss = 0;
  for (std::size_t i = 0; i < loud.size(); ++i) {
    sls += (loud[i] - ml) * (speed[i] - ms);
    sll += (loud[i] - ml) * (loud[i] - ml);
    sss += (speed[i] - ms) * (speed[i] - ms);
  }
  EXPECT_GT(sls / std::sqrt(sll * sss), 0.3);

  // Normalised training data: zero mean, unit variance on the kept columns.
  const Normalizer nm = fit_motion_normalizer(c);
  EXPECT_EQ(nm.full_dim(), c.motion_dim());
  EXPECT_GT(nm.model_dim(), 30);
  const Normalizer na = fit_audio_normalizer(c);
  EXPECT_EQ(na.full_dim(), 27);

  // Second load: all from the cache, same values.
  std::ostringstream log2;
  const Corpus again = Corpus::load(o, audio::LogMelOptions{}, motion::RepresentationOptions{}, log2);
  EXPECT_EQ(again.stats().motion_cached, 3);
  EXPECT_EQ(again.stats().audio_cached, 3);
  EXPECT_EQ(again.takes()[1].motion, c.takes()[1].motion);

  // Windows over the training takes fit inside them.
  const WindowSampler sampler = make_window_sampler(c.training_takes(), speech_window(), log);
  EXPECT_EQ(sampler.usable_takes().size(), 2u);
}

// The property the synthetic corpus exists for: the audio tells where the motion goes next. A
// linear predictor of the pose 0.2 s ahead from the current pose and velocity does clearly worse
// on held-out takes than the same predictor that also sees the loudness of the speech around
// the prediction (as the speech model does: its audio window ends with the predicted frames).
TEST(SyntheticPipeline, AudioImprovesMotionPredictionOnHeldOutTakes) {
  testing::TempDir dir;
  SyntheticCorpusOptions s;
  s.out_dir = dir.path().string();
  s.takes = 6;
  s.seconds = 30.0;
  write_synthetic_corpus(s);
  CorpusOptions o;
  o.folder = dir.path().string();
  o.cache = false;
  std::ostringstream log;
  const Corpus c = Corpus::load(o, audio::LogMelOptions{}, motion::RepresentationOptions{}, log);
  const int horizon = 10, past_audio = 15, D = c.motion_dim();
  auto build = [&](const std::vector<const Take*>& takes, bool with_audio, Eigen::MatrixXd& X, Eigen::MatrixXd& Y) {
    const int audio_cols = with_audio ? past_audio + horizon + 1 : 0;
    std::vector<Eigen::VectorXd> xs, ys;
    for (const Take* t : takes) {
      for (int f = past_audio; f + horizon < t->num_frames(); ++f) {
        Eigen::VectorXd x(1 + 2 * D + audio_cols);
        x(0) = 1.0;
        x.segment(1, D) = t->motion.row(f).cast<double>().transpose();
        x.segment(1 + D, D) = (t->motion.row(f) - t->motion.row(f - 1)).cast<double>().transpose();
        for (int k = 0; k < audio_cols; ++k) x(1 + 2 * D + k) = t->audio.row(f - past_audio + k).cast<double>().mean();
        xs.push_back(x);
        // Rotations only: the root position (cm) sways independently of the speech.
        ys.push_back((t->motion.row(f + horizon) - t->motion.row(f)).tail(D - 3).cast<double>().transpose());
      }
    }
    X.resize(static_cast<long>(xs.size()), xs[0].size());
    Y.resize(static_cast<long>(ys.size()), D - 3);
    for (std::size_t i = 0; i < xs.size(); ++i) {
      X.row(static_cast<long>(i)) = xs[i].transpose();
      Y.row(static_cast<long>(i)) = ys[i].transpose();
    }
  };
  double mse[2];
  for (int with_audio = 0; with_audio < 2; ++with_audio) {
    Eigen::MatrixXd X, Y, Xv, Yv;
    build(c.training_takes(), with_audio, X, Y);
    build(c.validation_takes(), with_audio, Xv, Yv);
    // Ridge-regularised normal equations: a few constant columns make X rank-deficient.
    const Eigen::MatrixXd A = X.transpose() * X + 1e-3 * Eigen::MatrixXd::Identity(X.cols(), X.cols());
    const Eigen::MatrixXd W = A.ldlt().solve(X.transpose() * Y);
    mse[with_audio] = (Xv * W - Yv).array().square().mean();
  }
  RecordProperty("mse_motion_only", std::to_string(mse[0]));
  RecordProperty("mse_with_audio", std::to_string(mse[1]));
  EXPECT_LT(mse[1], 0.7 * mse[0]) << "motion only " << mse[0] << ", with audio " << mse[1];
}

}  // namespace
}  // namespace gesturegru::corpus
