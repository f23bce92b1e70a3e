// The training executables as a user runs them: exit codes, --dump-config, SIGTERM and --resume.
#include <signal.h>

#include <gtest/gtest.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

#include "common/process.h"
#include "common/test_util.h"
#include "gesturegru/corpus/synthetic.h"
#include "gesturegru/model/trained_model.h"

namespace gesturegru::train {
namespace {

namespace fs = std::filesystem;
using testing::executable;

struct Outcome {
  int code;
  std::string out, err;
};

Outcome run(const testing::TempDir& dir, std::vector<std::string> args) {
  const std::string out = dir.file("stdout.txt"), err = dir.file("stderr.txt");
  const int code = testing::run_process(args, out, err).exit_code;
  return {code, testing::slurp(out), testing::slurp(err)};
}

class ExecutablesTest : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!fs::exists(executable("pretrain-motion")) || !fs::exists(executable("train-speech2motion"))) {
      GTEST_SKIP() << "executables not built in " << testing::bin_dir() << " (build all targets)";
    }
  }
};

TEST_F(ExecutablesTest, ExitCodesAndDumpConfig) {
  testing::TempDir dir;
  const std::string pretrain = executable("pretrain-motion"), speech = executable("train-speech2motion");
  Outcome help = run(dir, {pretrain, "--help"});
  EXPECT_EQ(help.code, 0);
  EXPECT_NE(help.out.find("model.decoder_steps"), std::string::npos);

  Outcome dump = run(dir, {speech, "--dump-config", "--arch", "deep", "--set", "model.hidden=48"});
  ASSERT_EQ(dump.code, 0) << dump.err;
  const auto config = nlohmann::json::parse(dump.out);
  EXPECT_EQ(config["model"]["arrangement"], "speech_deep");
  EXPECT_EQ(config["model"]["hidden"], 48);
  EXPECT_EQ(config["model"]["decoder_steps"], 20);
  EXPECT_EQ(nlohmann::json::parse(run(dir, {pretrain, "--dump-config"}).out)["model"]["decoder_steps"], 15);

  Outcome unknown = run(dir, {pretrain, "--set", "model.hiden=3"});
  EXPECT_EQ(unknown.code, 1);
  EXPECT_NE(unknown.err.find("model.hiden"), std::string::npos) << unknown.err;
  EXPECT_EQ(run(dir, {speech, "--arch", "medium"}).code, 1);
  EXPECT_EQ(run(dir, {pretrain, "--bogus-flag"}).code, 1);
  EXPECT_EQ(run(dir, {pretrain, "--out", dir.file("r")}).code, 1);  // no corpus
  // A corpus folder without takes is bad data.
  fs::create_directories(dir.file("empty"));
  Outcome empty = run(dir, {pretrain, "--corpus", dir.file("empty"), "--out", dir.file("r2")});
  EXPECT_EQ(empty.code, 2) << empty.err;
}

TEST_F(ExecutablesTest, SigtermSavesAndResumeFinishes) {
  testing::TempDir dir;
  corpus::SyntheticCorpusOptions options;
  options.out_dir = dir.file("corpus");
  options.takes = 3;
  options.seconds = 8;
  options.sample_rate = 16000;
  options.validation_takes = 1;
  corpus::write_synthetic_corpus(options);
  const std::string out = dir.file("run");
  const std::vector<std::string> args = {executable("pretrain-motion"), "--corpus", options.out_dir, "--out", out,
                                         "--set", "model.hidden=8", "--set", "model.encoder_steps=20",
                                         "--set", "model.decoder_steps=5", "--set", "train.eval_every=5",
                                         "--iterations", "1000000", "--threads", "1", "--batch-size", "2"};
  testing::Process process(args, dir.file("o.txt"), dir.file("e.txt"));
  // Wait until training runs (the first evaluation has been logged), then ask it to stop.
  for (int i = 0; i < 600 && !fs::exists(out + "/train-log.jsonl"); ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  process.kill(SIGTERM);
  EXPECT_EQ(process.wait().exit_code, 130) << testing::slurp(dir.file("e.txt"));
  const std::string err = testing::slurp(dir.file("e.txt"));
  EXPECT_NE(err.find("--resume"), std::string::npos) << err;
  const long long stopped = model::load_trained_model(out, model::kLatestCheckpoint).iteration;
  EXPECT_GT(stopped, 0);

  // Resume to a finite end: it continues from the saved iteration.
  Outcome resumed = run(dir, {executable("pretrain-motion"), "--resume", out, "--iterations",
                          std::to_string(stopped + 7), "--quiet"});
  ASSERT_EQ(resumed.code, 0) << resumed.err;
  EXPECT_EQ(model::load_trained_model(out, model::kLatestCheckpoint).iteration, stopped + 7);
  // Reusing the folder without --resume is refused.
  EXPECT_EQ(run(dir, args).code, 1);
}

}  // namespace
}  // namespace gesturegru::train
