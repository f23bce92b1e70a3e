#include "gesturegru/nn/float_mode.h"

#include <gtest/gtest.h>

#include "gesturegru/nn/tensor.h"

namespace gesturegru::nn {
namespace {

#define REQUIRE_FLOAT_MODE()                                                          \
  if (!float_mode_supported()) GTEST_SKIP() << "no MXCSR on this CPU: nothing to set"

TEST(FloatMode, ScopedModeSetsEveryTeamThreadAndRestores) {
  REQUIRE_FLOAT_MODE();
  const ScopedThreadCount two(2);
  ASSERT_FALSE(float_mode().flushing()) << "the process starts without FTZ/DAZ";
  for (bool flushes : team_flushes_subnormals(2)) EXPECT_FALSE(flushes);
  {
    const ScopedFloatMode scoped(true, 2);
    EXPECT_TRUE(float_mode().flushing());
    const auto modes = team_float_modes(2);
    ASSERT_EQ(modes.size(), 2u);
    for (const FloatMode& m : modes) EXPECT_TRUE(m.flushing());
    for (bool flushes : team_flushes_subnormals(2)) EXPECT_TRUE(flushes);
    {
      const ScopedFloatMode off(false, 2);  // nested: nn.flush_denormals false inside
      for (const FloatMode& m : team_float_modes(2)) EXPECT_FALSE(m.flushing());
      for (bool flushes : team_flushes_subnormals(2)) EXPECT_FALSE(flushes);
    }
    for (const FloatMode& m : team_float_modes(2)) EXPECT_TRUE(m.flushing());
  }
  EXPECT_FALSE(float_mode().flushing());
  for (const FloatMode& m : team_float_modes(2)) EXPECT_FALSE(m.flushing());
}

// A scope of one thread sets the calling thread only: a worker of an earlier team of two keeps its
// mode, as no team is started for one thread.
TEST(FloatMode, ScopeOfOneThreadStartsNoTeam) {
  REQUIRE_FLOAT_MODE();
  ASSERT_EQ(team_float_modes(2).size(), 2u);  // the OpenMP pool now holds a worker
  {
    const ScopedFloatMode scoped(true, 1);
    EXPECT_TRUE(float_mode().flushing());
    const std::vector<FloatMode> modes = team_float_modes(2);
    ASSERT_EQ(modes.size(), 2u);
    EXPECT_FALSE(modes[1].flushing()) << "the worker was set: a team was started for one thread";
  }
  EXPECT_FALSE(float_mode().flushing());
}

// The scope sets the default count and puts back what was there, also "none set".
TEST(ThreadCount, ScopePutsBackThePreviousCount) {
  const int before = num_threads();
  {
    const ScopedThreadCount three(3);
    EXPECT_EQ(num_threads(), 3);
    {
      const ScopedThreadCount one(1);
      EXPECT_EQ(num_threads(), 1);
    }
    EXPECT_EQ(num_threads(), 3);
  }
  EXPECT_EQ(num_threads(), before);
}

TEST(FloatMode, SetAndReadTheCallingThread) {
  REQUIRE_FLOAT_MODE();
  const FloatMode before = float_mode();
  set_float_mode({true, false});
  EXPECT_TRUE(float_mode().flush_to_zero);
  EXPECT_FALSE(float_mode().denormals_are_zero);
  set_float_mode({false, true});
  EXPECT_FALSE(float_mode().flush_to_zero);
  EXPECT_TRUE(float_mode().denormals_are_zero);
  set_float_mode(before);
  EXPECT_EQ(float_mode(), before);
}

}  // namespace
}  // namespace gesturegru::nn
