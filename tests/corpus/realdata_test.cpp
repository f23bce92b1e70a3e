// Motion-only corpora of real files written by other software (skipped without GESTUREGRU_REALDATA).
#include <gtest/gtest.h>

#include <algorithm>
#include <sstream>

#include "common/test_util.h"
#include "gesturegru/corpus/corpus.h"
#include "gesturegru/util/atomic_file.h"

namespace gesturegru::corpus {
namespace {

// A manifest naming the same real file twice (absolute paths: nothing is copied).
CorpusOptions manifest_corpus(const testing::TempDir& dir, const std::string& file) {
  const nlohmann::json manifest = {
      {"takes", {{{"name", "first"}, {"motion", file}}, {{"name", "second"}, {"motion", file}, {"split", "validation"}}}}};
  write_file_atomically(dir.file("corpus.json"), manifest.dump());
  CorpusOptions o;
  o.manifest = dir.file("corpus.json");
  o.audio = false;
  return o;
}

int column(const Corpus& c, const std::string& name) {
  const auto& names = c.representation().column_names();
  const auto it = std::find(names.begin(), names.end(), name);
  return it == names.end() ? -1 : static_cast<int>(it - names.begin());
}

TEST(RealData, MocapbankBvhAsAMotionOnlyCorpus) {
  GESTUREGRU_REALDATA_FILE(bvh, "bvh/test_mocapbank.bvh");
  testing::TempDir dir;
  std::ostringstream log;
  const Corpus c = Corpus::load(manifest_corpus(dir, bvh), audio::LogMelOptions{}, motion::RepresentationOptions{}, log);
  ASSERT_EQ(c.takes().size(), 2u);
  EXPECT_EQ(c.validation_takes()[0]->name, "second");
  EXPECT_EQ(c.representation().kind(), "expmap");
  EXPECT_EQ(c.motion_dim(), 3 + 19 * 3);  // 19 joints, root position
  // 455 frames at 1/0.033333 fps span 454 * 0.033333 s: floor(454 * 0.033333 * 50) + 1 = 757 at 50 fps.
  EXPECT_EQ(c.takes()[0].num_frames(), 757);
  // Frame 0 is the file's frame 0: the Hips exp map from the data manifest (helper value).
  const int x = column(c, "Hips:expmap_x");
  ASSERT_GE(x, 0);
  EXPECT_NEAR(c.takes()[0].motion(0, x), -0.362620, 1e-5);
  EXPECT_NEAR(c.takes()[0].motion(0, x + 1), -0.103920, 1e-5);
  EXPECT_NEAR(c.takes()[0].motion(0, x + 2), -0.114524, 1e-5);
  const int px = column(c, "Hips:Xposition");
  ASSERT_GE(px, 0);
  EXPECT_NEAR(c.takes()[0].motion(0, px), -44.0003, 1e-4);
  // Motion pretraining windows (200 + 15) fit in 757 frames.
  EXPECT_EQ(make_window_sampler(c.training_takes(), motion_window(), log).usable_takes().size(), 1u);
}

TEST(RealData, C3dMarkersAsAMotionOnlyCorpus) {
  GESTUREGRU_REALDATA_FILE(c3d, "c3d/Eb015pi.c3d");
  testing::TempDir dir;
  std::ostringstream log;
  const Corpus c = Corpus::load(manifest_corpus(dir, c3d), audio::LogMelOptions{}, motion::RepresentationOptions{}, log);
  EXPECT_EQ(c.representation().kind(), "markers");
  ASSERT_EQ(c.takes().size(), 2u);
  EXPECT_EQ(c.takes()[0].num_frames(), 450);  // already at 50 Hz
  EXPECT_EQ(c.takes()[0].motion, c.takes()[1].motion);
  const Normalizer n = fit_motion_normalizer(c);
  EXPECT_EQ(n.full_dim(), c.motion_dim());
}

}  // namespace
}  // namespace gesturegru::corpus
