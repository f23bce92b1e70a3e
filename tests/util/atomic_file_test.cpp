#include "gesturegru/util/atomic_file.h"

#include <gtest/gtest.h>

#include <filesystem>

#include "common/test_util.h"
#include "gesturegru/util/error.h"

namespace gesturegru {
namespace {

TEST(AtomicFile, WritesAndReadsBack) {
  testing::TempDir dir;
  const auto path = dir.file("a.txt");
  write_file_atomically(path, std::string("hello"));
  EXPECT_EQ(read_file(path), "hello");
}

TEST(AtomicFile, FailedWriteKeepsOldFileAndLeavesNoTemporary) {
  testing::TempDir dir;
  const auto path = dir.file("a.txt");
  write_file_atomically(path, std::string("old"));
  EXPECT_THROW(write_file_atomically(path, [](std::ostream& out) {
                 out << "partial";
                 throw RuntimeFailure("simulated failure");
               }),
               RuntimeFailure);
  EXPECT_EQ(read_file(path), "old");
  int entries = 0;
  for (auto& e : std::filesystem::directory_iterator(dir.path())) {
    (void)e;
    ++entries;
  }
  EXPECT_EQ(entries, 1);
}

TEST(AtomicFile, UnwritableFolderIsRuntimeFailure) {
  EXPECT_THROW(write_file_atomically("/nonexistent-folder/x.txt", std::string("x")), RuntimeFailure);
}

TEST(AtomicFile, MissingFileIsDataError) {
  testing::TempDir dir;
  try {
    read_file(dir.file("missing"));
    FAIL();
  } catch (const DataError& e) {
    EXPECT_NE(std::string(e.what()).find("missing"), std::string::npos);
  }
}

TEST(ExitCodes, MapKinds) {
  EXPECT_EQ(exit_code(ConfigError("x")), 1);
  EXPECT_EQ(exit_code(DataError("x")), 2);
  EXPECT_EQ(exit_code(RuntimeFailure("x")), 3);
  EXPECT_EQ(exit_code(Interrupted("x")), 130);
  EXPECT_EQ(exit_code(std::runtime_error("x")), 3);
}

}  // namespace
}  // namespace gesturegru
