// Replays, through the fuzz targets' own bodies (tools/fuzz/fuzz_targets.h), every seed input
// (tools/fuzz/corpus/<target>/) and every input a fuzzer once crashed on
// (tools/fuzz/regressions/<target>/, named after what went wrong): each must now be accepted or
// rejected with the toolkit's error kinds. Runs in the ordinary (and sanitizer) build, no clang
// or libFuzzer needed.
#include <gtest/gtest.h>

#include <filesystem>
#include <functional>
#include <map>

#include "../../tools/fuzz/fuzz_targets.h"
#include "common/test_util.h"
#include "hostile_files.h"

namespace gesturegru {
namespace {

namespace fs = std::filesystem;

using Target = std::function<void(const std::uint8_t*, std::size_t)>;

const std::map<std::string, Target>& targets() {
  static const std::map<std::string, Target> all = {
      {"bvh", fuzz::run_bvh},       {"c3d", fuzz::run_c3d},
      {"audio", fuzz::run_audio},   {"config", fuzz::run_config},
      {"checkpoint", fuzz::run_checkpoint},
  };
  return all;
}

// Runs every file of <root>/<target>/ through the target; returns how many there were.
int replay(const std::string& root, const std::string& target) {
  const fs::path dir = fs::path(root) / target;
  int count = 0;
  if (!fs::is_directory(dir)) return 0;
  for (const auto& entry : fs::directory_iterator(dir)) {
    if (!entry.is_regular_file()) continue;
    ++count;
    const std::string bytes = testing::slurp(entry.path().string());
    try {
      targets().at(target)(reinterpret_cast<const std::uint8_t*>(bytes.data()), bytes.size());
    } catch (const fuzz::FuzzFinding& e) {
      ADD_FAILURE() << entry.path() << ": " << e.what();
    } catch (const std::exception& e) {
      ADD_FAILURE() << entry.path() << ": unexpected exception: " << e.what();
    }
  }
  return count;
}

class FuzzInputs : public ::testing::TestWithParam<std::string> {};

TEST_P(FuzzInputs, SeedsPass) {
  const std::string root = testing::source_dir() + "/tools/fuzz/corpus";
  if (!fs::is_directory(fs::path(root) / GetParam())) {
    GTEST_SKIP() << "no seed corpus for " << GetParam() << " yet (tools/fuzz.sh seeds writes it)";
  }
  const int n = replay(root, GetParam());
  EXPECT_GE(n, 2) << "seed corpus of " << GetParam() << " missing";
}

TEST_P(FuzzInputs, SavedCrashesStayFixed) {
  const std::string root = testing::source_dir() + "/tools/fuzz/regressions";
  if (!fs::is_directory(fs::path(root) / GetParam())) {
    GTEST_SKIP() << "no saved crash input for " << GetParam() << " (tools/fuzz/regressions/" << GetParam() << "/)";
  }
  const int n = replay(root, GetParam());
  EXPECT_GE(n, 1) << "tools/fuzz/regressions/" << GetParam() << "/ holds no input";
  RecordProperty("inputs", n);
}

// Every folder of saved crashes belongs to a target (so none is silently left out), and there are some.
TEST(FuzzRegressions, EveryFolderIsATarget) {
  const fs::path root = fs::path(testing::source_dir()) / "tools/fuzz/regressions";
  ASSERT_TRUE(fs::is_directory(root)) << root;
  int folders = 0;
  for (const auto& entry : fs::directory_iterator(root)) {
    if (!entry.is_directory()) continue;
    ++folders;
    EXPECT_EQ(targets().count(entry.path().filename().string()), 1u) << entry.path() << " names no fuzz target";
  }
  EXPECT_GE(folders, 1);
}

INSTANTIATE_TEST_SUITE_P(Targets, FuzzInputs,
                         ::testing::Values("bvh", "c3d", "audio", "config", "checkpoint"),
                         [](const ::testing::TestParamInfo<std::string>& info) { return info.param; });

}  // namespace
}  // namespace gesturegru
