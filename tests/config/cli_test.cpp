#include "gesturegru/config/cli.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <iostream>

#include "common/test_util.h"
#include "gesturegru/util/error.h"

namespace gesturegru::config {
namespace {

using nlohmann::json;

std::optional<int> parse(CommandLine& cli, std::vector<std::string> args) {
  args.insert(args.begin(), "prog");
  std::vector<const char*> argv;
  for (const auto& a : args) argv.push_back(a.c_str());
  return cli.parse(static_cast<int>(argv.size()), argv.data(), std::cout, std::cerr);
}

TEST(CommandLine, FlagsOverSetOverFilesOverTaskDefaults) {
  testing::TempDir dir;
  const std::string file = dir.file("c.json");
  std::ofstream(file) << R"({"train": {"iterations": 50, "seed": 3, "batch_size": 2}, "optim": {"learning_rate": 0.1}})";
  CommandLine cli("prog", "test", json{{"model", {{"decoder_steps", 15}}}});
  std::string arch;
  cli.add_key_flag("--arch", "model.arrangement", "arch", [](const std::string& v) { return json("speech_" + v); });
  const auto code = parse(cli, {"--config", file, "--set", "train.seed=4", "--set", "train.batch_size=5",
                                "--seed", "7", "--learning-rate", "0.25", "--quiet", "--arch", "deep", "--out", "run"});
  ASSERT_FALSE(code.has_value());
  const Config& c = cli.config();
  EXPECT_EQ(c.model.decoder_steps, 15);
  EXPECT_EQ(c.train.iterations, 50);
  EXPECT_EQ(c.train.batch_size, 5);
  EXPECT_EQ(c.train.seed, 7);
  EXPECT_DOUBLE_EQ(c.optim.learning_rate, 0.25);
  EXPECT_TRUE(c.train.quiet);
  EXPECT_EQ(c.train.out, "run");
  EXPECT_EQ(c.model.arrangement, nn::Arrangement::kSpeechDeep);
}

TEST(CommandLine, DumpConfigPrintsMergedJson) {
  CommandLine cli("prog", "test");
  ::testing::internal::CaptureStdout();
  const auto code = parse(cli, {"--dump-config", "--set", "model.hidden=33", "--iterations", "12"});
  const std::string out = ::testing::internal::GetCapturedStdout();
  ASSERT_TRUE(code.has_value());
  EXPECT_EQ(*code, 0);
  const json dumped = json::parse(out);
  EXPECT_EQ(dumped["model"]["hidden"], 33);
  EXPECT_EQ(dumped["train"]["iterations"], 12);
  // Every registered key is in the dump, and the dump is a valid config.
  EXPECT_EQ(flatten_config(dumped, "dump").size(), config_keys().size());
}

TEST(CommandLine, HelpListsKeysAndBadInputFails) {
  CommandLine cli("prog", "test", json{{"train.iterations", 777}});
  ::testing::internal::CaptureStdout();
  const auto code = parse(cli, {"--help"});
  const std::string out = ::testing::internal::GetCapturedStdout();
  ASSERT_TRUE(code.has_value());
  EXPECT_EQ(*code, 0);
  EXPECT_NE(out.find("--set"), std::string::npos);
  EXPECT_NE(out.find("model.hidden"), std::string::npos);
  EXPECT_NE(out.find("777"), std::string::npos);  // the executable's default, not the struct's

  CommandLine bad("prog", "test");
  ::testing::internal::CaptureStderr();
  const auto bad_code = parse(bad, {"--no-such-flag"});
  ::testing::internal::GetCapturedStderr();
  ASSERT_TRUE(bad_code.has_value());
  EXPECT_NE(*bad_code, 0);

  CommandLine typed("prog", "test");
  EXPECT_THROW(parse(typed, {"--iterations", "lots"}), ConfigError);
  CommandLine unknown("prog", "test");
  EXPECT_THROW(parse(unknown, {"--set", "train.iteration=5"}), ConfigError);
}

TEST(CommandLine, ResumeFromARunWhoseConfigIsBrokenIsBadData) {
  testing::TempDir dir;
  const std::string run = dir.file("run");
  std::filesystem::create_directories(run);
  auto expect_bad = [&](const std::string& text, const std::string& needle) {
    std::ofstream(run + "/config.json") << text;
    try {
      read_run_config(run);
      ADD_FAILURE() << "expected DataError for " << text;
    } catch (const DataError& e) {
      EXPECT_NE(std::string(e.what()).find(run + "/config.json"), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  expect_bad("{\"train\": ", "byte");
  // nlohmann::json::out_of_range 406, which is not a parse_error.
  expect_bad("{\"train\": {\"iterations\": 1e400}}", "not valid JSON");
}

}  // namespace
}  // namespace gesturegru::config
