// Helpers shared by all test executables: per-test temporary folders and access to the real files
// written by other software (GESTUREGRU_REALDATA or the CMake option GESTUREGRU_REALDATA_DIR).
#pragma once

#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <stdexcept>
#include <string>

namespace gesturegru::testing {

// A fresh folder for the running test, removed when the object goes out of scope.
class TempDir {
 public:
  TempDir() {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    std::string name = std::string(info ? info->test_suite_name() : "suite") + "." +
                       (info ? info->name() : "test");
    for (char& c : name) {
      if (c == '/') c = '_';
    }
    std::string templ = (std::filesystem::temp_directory_path() / ("gesturegru-" + name + "-XXXXXX")).string();
    char* made = ::mkdtemp(templ.data());
    if (!made) throw std::runtime_error("mkdtemp failed for " + templ);
    path_ = made;
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const std::filesystem::path& path() const { return path_; }
  std::string file(const std::string& name) const { return (path_ / name).string(); }

 private:
  std::filesystem::path path_;
};

// Folder of real data, or "" when unset.
inline std::string realdata_dir() {
  if (const char* env = std::getenv("GESTUREGRU_REALDATA"); env && *env) return env;
#ifdef GESTUREGRU_REALDATA_DEFAULT
  return GESTUREGRU_REALDATA_DEFAULT;
#else
  return "";
#endif
}

// Source tree (for committed fixtures under tests/fixtures).
inline std::string source_dir() { return GESTUREGRU_SOURCE_DIR; }
inline std::string fixture_path(const std::string& rel) { return source_dir() + "/tests/fixtures/" + rel; }

// The bytes of a file; std::runtime_error naming it when it cannot be read.
inline std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("test: cannot read " + path);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

// Folder with the built executables.
inline std::string bin_dir() {
  if (const char* env = std::getenv("GESTUREGRU_BIN_DIR"); env && *env) return env;
  return std::string(GESTUREGRU_BINARY_DIR) + "/bin";
}

// The message of the E that f() must throw ("" and a test failure when it throws nothing).
template <class E, class F>
std::string error_of(F f) {
  try {
    f();
  } catch (const E& e) {
    return e.what();
  }
  ADD_FAILURE() << "no exception";
  return "";
}

}  // namespace gesturegru::testing

// Resolves a real-data file into `var`: skips the test (visibly) when no real-data folder is set,
// fails it when the folder is set but the file is missing.
#define GESTUREGRU_REALDATA_FILE(var, rel)                                                   \
  std::string var;                                                                          \
  do {                                                                                      \
    const std::string dir_ = ::gesturegru::testing::realdata_dir();                         \
    if (dir_.empty()) {                                                                     \
      GTEST_SKIP() << "real data not configured (set GESTUREGRU_REALDATA): skipping " rel;  \
    }                                                                                       \
    var = dir_ + "/" + rel;                                                                 \
    ASSERT_TRUE(std::filesystem::exists(var)) << "real-data file missing: " << var;         \
  } while (0)
