// The executables on bad data and failing runs: exit code 2 for a bad input file with its name
// in the message and no output or checkpoint left behind; exit code 3 naming the iteration when
// training diverges, the last good checkpoint kept; an unwritable run folder refused before any
// training.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "common/test_util.h"
#include "gesturegru/model/checkpoint.h"
#include "hostile_files.h"
#include "common/process.h"
#include "run_fixture.h"

namespace gesturegru {
namespace {

namespace fs = std::filesystem;
using testing::ProcessResult;
using testing::TempDir;
namespace hostile = testing::hostile;

std::vector<std::string> checkpoints_in(const std::string& dir) {
  std::vector<std::string> out;
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return out;
  for (const auto& e : fs::directory_iterator(dir)) {
    if (e.path().extension() == ".ckpt") out.push_back(e.path().filename().string());
  }
  return out;
}

TEST(BadDataExit, PretrainMotionOnCorpusWithTruncatedBvh) {
  TempDir dir;
  testing::MiniRun run(dir.path());
  const std::string broken = run.corpus + "/take_001.bvh";
  const std::string text = testing::slurp(broken);
  hostile::write_bytes(broken, text.substr(0, text.size() / 2));
  const ProcessResult r = run.pretrain({"--out", run.out});
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("take_001.bvh"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("line "), std::string::npos) << r.output;
  EXPECT_TRUE(checkpoints_in(run.out).empty());
}

TEST(BadDataExit, PretrainMotionOnCorpusWithNanInBvh) {
  TempDir dir;
  testing::MiniRun run(dir.path());
  const std::string broken = run.corpus + "/take_000.bvh";
  std::string text = testing::slurp(broken);
  // The first value of the tenth frame line becomes "nan".
  std::size_t at = text.find("Frame Time:");
  for (int line = 0; line < 10; ++line) at = text.find('\n', at) + 1;
  text.replace(at, text.find(' ', at) - at, "nan");
  hostile::write_bytes(broken, text);
  const ProcessResult r = run.pretrain({"--out", run.out});
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("take_000.bvh"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("nan"), std::string::npos) << r.output;
  EXPECT_TRUE(checkpoints_in(run.out).empty());
}

TEST(BadDataExit, GestureDataBvh2NpyOnBrokenBvh) {
  if (testing::executable("gesture-data").empty()) GTEST_SKIP() << "gesture-data is not built";
  TempDir dir;
  const auto cases = hostile::broken_bvh();
  for (std::size_t i = 0; i < cases.size(); i += 5) {
    const std::string in = dir.file("bad" + std::to_string(i) + ".bvh");
    const std::string out = dir.file("out" + std::to_string(i) + ".npy");
    hostile::write_bytes(in, cases[i].bytes);
    const ProcessResult r = testing::run_process({"gesture-data", "bvh2npy", in, out}, dir.file("log.txt"));
    EXPECT_EQ(r.exit_code, 2) << cases[i].name << ": " << r.output;
    EXPECT_NE(r.output.find(in), std::string::npos) << cases[i].name << ": " << r.output;
    EXPECT_FALSE(fs::exists(out)) << cases[i].name << ": partial output left behind";
  }
}

TEST(BadDataExit, GestureDataOnBrokenWavAndC3d) {
  if (testing::executable("gesture-data").empty()) GTEST_SKIP() << "gesture-data is not built";
  TempDir dir;
  auto wavs = hostile::broken_wav();
  for (auto& loud : hostile::unfeaturable_wav()) wavs.push_back(loud);  // readable, features rejected
  for (std::size_t i = 0; i < wavs.size(); ++i) {
    const std::string in = dir.file("bad" + std::to_string(i) + ".wav");
    const std::string out = dir.file("logmel" + std::to_string(i) + ".npy");
    hostile::write_bytes(in, wavs[i].bytes);
    const ProcessResult r = testing::run_process({"gesture-data", "logmel", in, out}, dir.file("log.txt"));
    EXPECT_EQ(r.exit_code, 2) << wavs[i].name << ": " << r.output;
    EXPECT_NE(r.output.find(in), std::string::npos) << wavs[i].name << ": " << r.output;
    EXPECT_NE(r.output.find(wavs[i].place), std::string::npos) << wavs[i].name << ": " << r.output;
    EXPECT_FALSE(fs::exists(out)) << wavs[i].name << ": partial output left behind";
  }
  const auto c3ds = hostile::broken_c3d();
  for (std::size_t i = 0; i < c3ds.size(); i += 3) {
    const std::string in = dir.file("bad" + std::to_string(i) + ".c3d");
    const std::string out = dir.file("markers" + std::to_string(i) + ".npy");
    hostile::write_bytes(in, c3ds[i].bytes);
    const ProcessResult r = testing::run_process({"gesture-data", "c3d2npy", in, out}, dir.file("log.txt"));
    EXPECT_EQ(r.exit_code, 2) << c3ds[i].name << ": " << r.output;
    EXPECT_NE(r.output.find(in), std::string::npos) << c3ds[i].name << ": " << r.output;
    EXPECT_FALSE(fs::exists(out)) << c3ds[i].name << ": partial output left behind";
  }
}

TEST(BadDataExit, PredictOnBrokenWav) {
  if (testing::executable("predict").empty() || testing::executable("train-speech2motion").empty()) {
    GTEST_SKIP() << "predict or train-speech2motion is not built";
  }
  TempDir dir;
  testing::MiniRun run(dir.path());
  // A tiny speech-to-motion model to predict with (the numbers do not matter here).
  const std::string speech_config = dir.file("speech.json");
  hostile::write_bytes(speech_config,
                       "{\"model\": {\"arrangement\": \"speech_shallow\", \"hidden\": 8, \"encoder_steps\": 20,"
                       " \"decoder_steps\": 5},\n \"corpus\": {\"folder\": \"" + run.corpus +
                           "\", \"num_validation_takes\": 1, \"audio\": true},\n"
                           " \"train\": {\"iterations\": 2, \"batch_size\": 2, \"eval_every\": 1, \"eval_windows\": 2,"
                           " \"checkpoint_every\": 0, \"threads\": 1}}\n");
  const std::string model = dir.file("speech-run");
  ProcessResult r = testing::run_process(
      {"train-speech2motion", "--config", speech_config, "--out", model, "--quiet"}, dir.file("train.log"));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  auto wavs = hostile::broken_wav();
  for (auto& loud : hostile::unfeaturable_wav()) wavs.push_back(loud);  // readable, features rejected
  for (std::size_t i = 0; i < wavs.size(); ++i) {
    const std::string in = dir.file("bad" + std::to_string(i) + ".wav");
    const std::string out = dir.file("predicted" + std::to_string(i));
    hostile::write_bytes(in, wavs[i].bytes);
    r = testing::run_process({"predict", "--model", model, "--out-dir", out, "--quiet", in}, dir.file("predict.log"));
    EXPECT_EQ(r.exit_code, 2) << wavs[i].name << ": " << r.output;
    EXPECT_NE(r.output.find(in), std::string::npos) << wavs[i].name << ": " << r.output;
    EXPECT_NE(r.output.find(wavs[i].place), std::string::npos) << wavs[i].name << ": " << r.output;
    EXPECT_FALSE(fs::exists(out + "/bad" + std::to_string(i) + ".bvh")) << wavs[i].name << ": output written";
  }
}

TEST(TrainingSurvives, HugeLearningRateStopsWithExitCode3NamingTheIteration) {
  TempDir dir;
  testing::MiniRun run(dir.path());
  const ProcessResult r = run.pretrain({"--out", run.out, "--learning-rate", "1e30", "--set", "optim.clip_global_norm=0"});
  EXPECT_EQ(r.exit_code, 3) << r.output;
  EXPECT_NE(r.output.find("iteration"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("diverged"), std::string::npos) << r.output;
}

TEST(TrainingSurvives, DivergenceAfterACheckpointKeepsIt) {
  TempDir dir;
  testing::MiniRun run(dir.path());
  ProcessResult r = run.pretrain({"--out", run.out, "--iterations", "10"});
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const std::string latest = run.out + "/" + model::kLatestCheckpoint;
  const std::string before = testing::slurp(latest);
  const std::string log_before = testing::slurp(run.out + "/train-log.jsonl");
  r = run.pretrain({"--resume", run.out, "--iterations", "30", "--learning-rate", "1e30", "--set",
                    "optim.clip_global_norm=0"});
  EXPECT_EQ(r.exit_code, 3) << r.output;
  EXPECT_NE(r.output.find("iteration 1"), std::string::npos) << r.output;  // 11 or later
  EXPECT_NE(r.output.find("last good checkpoint"), std::string::npos) << r.output;
  // The checkpoint from before the divergence is still the latest, and loads.
  EXPECT_EQ(testing::slurp(latest), before);
  EXPECT_EQ(model::read_checkpoint(latest).header.at("iteration").get<long long>(), 10);
  EXPECT_EQ(testing::slurp(run.out + "/train-log.jsonl"), log_before);
}

TEST(TrainingSurvives, OutputFolderUnderARegularFileIsRefusedBeforeTraining) {
  // Tests run as root, where a read-only folder does not stop writes; a path below a regular
  // file (ENOTDIR) cannot be created by anyone.
  TempDir dir;
  testing::MiniRun run(dir.path());
  const std::string file = dir.file("plain-file");
  hostile::write_bytes(file, "x");
  const std::string out = file + "/run";
  const ProcessResult r = run.pretrain({"--out", out});
  EXPECT_NE(r.exit_code, 0) << r.output;
  EXPECT_EQ(r.exit_code, 1) << "a run folder that cannot be made is a config error: " << r.output;
  EXPECT_NE(r.output.find(out), std::string::npos) << r.output;
  EXPECT_EQ(r.output.find("iteration"), std::string::npos) << "training started: " << r.output;
}

TEST(TrainingSurvives, OutputFolderInProcIsRefusedBeforeTraining) {
  TempDir dir;
  testing::MiniRun run(dir.path());
  const std::string out = "/proc/gesturegru-no-such-folder/run";
  const ProcessResult r = run.pretrain({"--out", out});
  EXPECT_NE(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find(out), std::string::npos) << r.output;
  EXPECT_EQ(r.output.find("iteration"), std::string::npos) << "training started: " << r.output;
}

}  // namespace
}  // namespace gesturegru
