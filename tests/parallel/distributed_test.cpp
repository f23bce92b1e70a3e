// The communicator helpers a single process uses (the ranks themselves: tests/mpi).
#include <gtest/gtest.h>

#include "gesturegru/parallel/distributed.h"

namespace gesturegru::parallel {
namespace {

TEST(ShareOf, SharesCoverTheItemsOnceInOrderWithTheLargerFirst) {
  for (std::size_t count : {0u, 1u, 5u, 16u, 17u}) {
    for (int n : {1, 2, 3, 4, 16}) {
      std::size_t next = 0;
      for (int i = 0; i < n; ++i) {
        const Share s = share_of(count, i, n);
        EXPECT_EQ(s.begin, next) << count << " / " << n;
        const std::size_t size = s.end - s.begin;
        EXPECT_TRUE(size == count / n || size == count / n + 1);
        EXPECT_EQ(size, count / n + (static_cast<std::size_t>(i) < count % n ? 1 : 0));
        next = s.end;
      }
      EXPECT_EQ(next, count);
    }
  }
  EXPECT_EQ(share_of(16, 0, 3).end, 6u);
  EXPECT_EQ(share_of(16, 2, 3).begin, 11u);
}

TEST(SingleProcess, RunTogetherKeepsTheErrorAndGradientSumTheValues) {
  SingleProcess one;
  EXPECT_THROW(run_together(one, [] { throw DataError("bad take"); }), DataError);
  try {
    run_together(one, [] { throw ConfigError("bad key"); });
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_STREQ(e.what(), "bad key");
    EXPECT_EQ(dynamic_cast<const AllRanks*>(&e), nullptr);  // one process: its own error
  }
  std::vector<float> a = {1, 2, 3}, b = {4, 5};
  const std::vector<nn::NamedTensor<float>> tensors = {{"encoder.x", "encoder", 1, 3, a.data()},
                                                       {"decoder.y", "decoder", 1, 2, b.data()}};
  GradientSum sum(tensors, 4e-6);  // 1 float per bucket: a bucket per tensor
  EXPECT_EQ(sum.buckets(), 2u);
  EXPECT_EQ(sum.bytes(), 5 * sizeof(float));
  double scalars[2] = {0.5, 1.5};
  sum.finish(one, scalars, 2);
  EXPECT_EQ(a, (std::vector<float>{1, 2, 3}));
  EXPECT_EQ(b, (std::vector<float>{4, 5}));
  EXPECT_EQ(scalars[1], 1.5);
}

TEST(AllRanksError, IsTheErrorKindItWraps) {
  try {
    throw_on_all_ranks(2, "rank 1 of 2: corpus differs");
  } catch (const DataError& e) {
    EXPECT_NE(dynamic_cast<const AllRanks*>(&e), nullptr);
    EXPECT_EQ(exit_code(e), 2);
  }
  try {
    throw_on_all_ranks(130, "stopped");
  } catch (const Interrupted& e) {
    EXPECT_EQ(exit_code(e), 130);
  }
}

}  // namespace
}  // namespace gesturegru::parallel
