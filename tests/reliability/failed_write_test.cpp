// A write that fails part-way (the writer throws, the file size limit is hit as on a full disk,
// the folder is missing) never replaces or corrupts the file already there, and leaves no
// temporary file behind.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/resource.h>
#include <unistd.h>

#include <filesystem>

#include "common/test_util.h"
#include "gesturegru/model/checkpoint.h"
#include "gesturegru/util/atomic_file.h"
#include "gesturegru/util/error.h"
#include "hostile_files.h"

namespace gesturegru {
namespace {

namespace fs = std::filesystem;
using testing::TempDir;
namespace hostile = testing::hostile;

model::Checkpoint checkpoint_of(int floats, float value) {
  model::Checkpoint c;
  c.header = {{"iteration", floats}};
  c.tensors.push_back({"param/w", 1, floats, std::vector<float>(static_cast<std::size_t>(floats), value)});
  return c;
}

std::vector<std::string> leftovers(const fs::path& dir) {
  std::vector<std::string> out;
  for (const auto& e : fs::directory_iterator(dir)) {
    if (e.path().filename().string().find(".tmp-") != std::string::npos) out.push_back(e.path().string());
  }
  return out;
}

TEST(FailedWrite, WriterThatThrowsHalfWayLeavesTheOldCheckpoint) {
  TempDir dir;
  const std::string path = dir.file("checkpoint-latest.ckpt");
  model::write_checkpoint(path, checkpoint_of(100, 1.0f));
  const std::string before = testing::slurp(path);
  const std::string replacement = model::encode_checkpoint(checkpoint_of(1000, 2.0f));
  EXPECT_THROW(write_file_atomically(path,
                                     [&](std::ostream& out) {
                                       out.write(replacement.data(), 3000);  // half of the new file
                                       throw RuntimeFailure("simulated failure while writing");
                                     }),
               RuntimeFailure);
  EXPECT_EQ(testing::slurp(path), before);
  EXPECT_EQ(model::read_checkpoint(path).tensors.at(0).values.size(), 100u);
  EXPECT_TRUE(leftovers(dir.path()).empty());
}

TEST(FailedWrite, FullDiskLeavesTheOldCheckpoint) {
  // RLIMIT_FSIZE makes write() fail with EFBIG past 64 kB, as a full disk fails with ENOSPC.
  // Done in a child process so that the limit does not outlive the test.
  GTEST_FLAG_SET(death_test_style, "threadsafe");
  TempDir dir;
  const std::string path = dir.file("checkpoint-latest.ckpt");
  model::write_checkpoint(path, checkpoint_of(100, 1.0f));
  const std::string before = testing::slurp(path);
  auto child = [&] {
    ::signal(SIGXFSZ, SIG_IGN);
    const rlimit limit{64 * 1024, 64 * 1024};
    ::setrlimit(RLIMIT_FSIZE, &limit);
    try {
      model::write_checkpoint(path, checkpoint_of(200000, 2.0f));  // 800 kB
    } catch (const RuntimeFailure& e) {
      const std::string message = e.what();
      ::_exit(message.find(path) != std::string::npos ? 0 : 4);
    } catch (...) {
      ::_exit(5);
    }
    ::_exit(6);  // the write "succeeded" past the limit
  };
  EXPECT_EXIT(child(), ::testing::ExitedWithCode(0), "");
  EXPECT_EQ(testing::slurp(path), before);
  EXPECT_EQ(model::read_checkpoint(path).tensors.at(0).values.size(), 100u);
  EXPECT_TRUE(leftovers(dir.path()).empty());
}

TEST(FailedWrite, MissingFolderNamesThePath) {
  TempDir dir;
  const std::string path = dir.file("no-such-folder/checkpoint-latest.ckpt");
  try {
    model::write_checkpoint(path, checkpoint_of(10, 1.0f));
    FAIL() << "wrote into a missing folder";
  } catch (const RuntimeFailure& e) {
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
  }
}

TEST(FailedWrite, TruncatedOrCorruptedCheckpointIsRejected) {
  // The reader's side of the same guarantee: a checkpoint cut short or with a flipped bit never
  // loads as if it were complete.
  TempDir dir;
  const std::string good = model::encode_checkpoint(checkpoint_of(64, 0.5f));
  for (std::size_t n : {std::size_t{0}, std::size_t{7}, std::size_t{20}, good.size() / 2, good.size() - 1}) {
    EXPECT_THROW(model::decode_checkpoint(good.substr(0, n), "cut.ckpt"), DataError) << "cut at " << n;
  }
  for (std::uint64_t seed = 1; seed <= 200; ++seed) {
    EXPECT_THROW(model::decode_checkpoint(hostile::bit_flipped(good, seed, 1), "flipped.ckpt"), DataError)
        << "seed " << seed;
  }
}

}  // namespace
}  // namespace gesturegru
