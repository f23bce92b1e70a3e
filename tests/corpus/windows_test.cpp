#include "gesturegru/corpus/windows.h"

#include <gtest/gtest.h>

#include <set>
#include <sstream>

#include "corpus/corpus_test_util.h"
#include "gesturegru/util/error.h"

namespace gesturegru::corpus {
namespace {

using testing::TestRng;

TEST(WindowShape, PaperShapes) {
  const WindowShape speech = speech_window();
  EXPECT_EQ(speech.total_frames(), 200);
  const Window w{0, 10};
  EXPECT_EQ(w.predicted_begin(speech), 190);  // the last 20 of the 200 audio frames
  EXPECT_EQ(w.known_pose(speech), 189);       // the pose just before them
  const WindowShape motion = motion_window();
  EXPECT_EQ(motion.total_frames(), 215);
  EXPECT_EQ(w.predicted_begin(motion), 210);  // after the 200 seed frames
  EXPECT_EQ(w.known_pose(motion), 209);       // the last seed frame
  EXPECT_THROW(speech_window(20, 20).validate(), ConfigError);
  EXPECT_THROW(motion_window(0, 15).validate(), ConfigError);
}

TEST(WindowSampler, DeterministicForASeedAndInBounds) {
  const std::vector<int> lengths = {500, 250, 215, 3000};
  std::ostringstream log;
  const WindowSampler sampler(lengths, {"a", "b", "c", "d"}, motion_window(), log);
  TestRng r1(7), r2(7), r3(8);
  const auto w1 = sampler.draw(r1, 2000);
  const auto w2 = sampler.draw(r2, 2000);
  const auto w3 = sampler.draw(r3, 2000);
  std::vector<int> per_take(4, 0);
  bool differs = false;
  int c_starts_nonzero = 0;
  std::set<int> starts_d;
  for (std::size_t i = 0; i < w1.size(); ++i) {
    EXPECT_EQ(w1[i].take, w2[i].take);
    EXPECT_EQ(w1[i].start, w2[i].start);
    differs |= w1[i].take != w3[i].take || w1[i].start != w3[i].start;
    ASSERT_GE(w1[i].start, 0);
    ASSERT_LE(w1[i].start + 215, lengths[w1[i].take]);
    ++per_take[w1[i].take];
    if (w1[i].take == 2 && w1[i].start != 0) ++c_starts_nonzero;
    if (w1[i].take == 3) starts_d.insert(w1[i].start);
  }
  EXPECT_TRUE(differs);
  EXPECT_EQ(c_starts_nonzero, 0);  // exactly one valid position
  // Uniform over takes (not over frames): each of the 4 gets ~500 of 2000.
  for (int k = 0; k < 4; ++k) {
    EXPECT_GT(per_take[k], 400) << k;
    EXPECT_LT(per_take[k], 600) << k;
  }
  EXPECT_GT(starts_d.size(), 300u);  // starts spread over the long take
  EXPECT_TRUE(sampler.warnings().empty());
}

TEST(WindowSampler, ShortTakesAreSkippedWithAWarning) {
  std::ostringstream log;
  const WindowSampler sampler({100, 300, 199}, {"short", "ok", "almost"}, speech_window(), log);
  EXPECT_EQ(sampler.usable_takes(), (std::vector<int>{1}));
  EXPECT_EQ(sampler.warnings().size(), 2u);
  EXPECT_NE(log.str().find("'short'"), std::string::npos);
  EXPECT_NE(log.str().find("'almost'"), std::string::npos);
  TestRng rng(1);
  for (int i = 0; i < 50; ++i) EXPECT_EQ(sampler.draw(rng).take, 1);
  try {
    WindowSampler none({100, 150}, {"x", "y"}, speech_window(), log, "validation takes");
    FAIL();
  } catch (const DataError& e) {
    EXPECT_NE(std::string(e.what()).find("validation takes"), std::string::npos);
  }
}

}  // namespace
}  // namespace gesturegru::corpus
