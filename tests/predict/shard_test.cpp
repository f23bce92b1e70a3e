// shard_inputs (predict --shard i/n): shares are whole batch groups of the predictor's order
// (longest first), together every input once; skipped inputs are warned about by share 0 only.
#include "gesturegru/predict/predictor.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <sstream>

#include "common/test_util.h"
#include "gesturegru/audio/audio_file.h"
#include "gesturegru/audio/logmel.h"
#include "gesturegru/util/error.h"

namespace gesturegru::predict {
namespace {

constexpr int kShardTestRate = 16000;

std::string wav(const testing::TempDir& dir, const std::string& name, double seconds) {
  const std::string path = dir.file(name);
  audio::write_wav(path, audio::make_test_signal(seconds, kShardTestRate, 1), kShardTestRate);
  return path;
}

TEST(ShardInputs, DefaultBatchIsOneFact) {
  config::PredictOptions options;
  EXPECT_EQ(config::predict_batch_rows(options), config::kDefaultPredictBatch);
  options.batch = 3;
  EXPECT_EQ(config::predict_batch_rows(options), 3);
}

TEST(ShardInputs, SharesAreWholeGroupsLongestFirst) {
  testing::TempDir dir;
  // Lengths 1..5 s in a mixed order: longest first the groups of 2 rows are [e d] [c b] [a].
  const std::vector<std::string> inputs = {wav(dir, "b.wav", 2), wav(dir, "e.wav", 5), wav(dir, "a.wav", 1),
                                           wav(dir, "d.wav", 4), wav(dir, "c.wav", 3), dir.file("missing.wav")};
  std::ostringstream log0, log1;
  const InputShare first = shard_inputs(inputs, "0/2", 2, log0);
  const InputShare second = shard_inputs(inputs, "1/2", 2, log1);
  EXPECT_EQ(first.label, "shard 0/2");
  EXPECT_EQ(second.label, "shard 1/2");
  // share_of: 3 groups over 2 shares, the first share one group larger.
  EXPECT_EQ(first.inputs, (std::vector<std::string>{inputs[1], inputs[3], inputs[4], inputs[0]}));
  EXPECT_EQ(second.inputs, (std::vector<std::string>{inputs[2]}));
  EXPECT_EQ(first.skipped, 1);
  EXPECT_NE(log0.str().find("warning: skipping '" + inputs[5] + "': no such file or folder"), std::string::npos)
      << log0.str();
  EXPECT_EQ(second.skipped, 0);
  EXPECT_EQ(log1.str(), "");
}

TEST(ShardInputs, AnOutputNameClaimedTwiceBelongsToNoShare) {
  testing::TempDir dir;
  const std::string one = wav(dir, "take.wav", 2);
  std::filesystem::create_directories(dir.file("more"));
  const std::string other = wav(dir, "more/take.wav", 3);
  std::ostringstream log;
  const InputShare share = shard_inputs({one, other}, "0/3", 1, log);
  EXPECT_EQ(share.inputs, std::vector<std::string>{one});
  EXPECT_EQ(share.skipped, 1);
  EXPECT_NE(log.str().find("already written for '" + one + "'"), std::string::npos) << log.str();
  std::ostringstream quiet;
  EXPECT_TRUE(shard_inputs({one, other}, "1/3", 1, quiet).inputs.empty());  // one group for three shares
}

TEST(ShardInputs, OneShareOrNoneKeepsTheInputsAsGiven) {
  const std::vector<std::string> inputs = {"folder", "x.wav"};  // not even read
  std::ostringstream log;
  for (const char* spec : {"0/1", ""}) {
    const InputShare share = shard_inputs(inputs, spec, 8, log);
    EXPECT_EQ(share.inputs, inputs) << spec;
    EXPECT_EQ(share.label, "") << spec;
    EXPECT_EQ(share.skipped, 0) << spec;
  }
  EXPECT_EQ(log.str(), "");
}

TEST(ShardInputs, MalformedSpecIsAConfigError) {
  std::ostringstream log;
  for (const char* spec : {"1", "a/b", "2/2", "-1/2", "0/0", "1/2x", "/2", "/", "0/"}) {
    EXPECT_THROW(shard_inputs({"x.wav"}, spec, 8, log), ConfigError) << spec;
  }
}

}  // namespace
}  // namespace gesturegru::predict
