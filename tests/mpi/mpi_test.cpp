// The training executables and predict under mpirun (-np 2 --oversubscribe, TCP over loopback):
// the same curves as one process, the overlapped gradient sum bit-identical to the plain one,
// rank-0 I/O, --resume across rank counts, signals, a dead or hung rank, refused mismatches and
// predict --shard. Skipped (visibly) when the build has no MPI or mpirun is
// missing, unless GESTUREGRU_REQUIRE_MPI=1 (tools/test.sh's MPI stage), which makes that a failure.
#include <signal.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

#include "common/process.h"
#include "common/test_util.h"
#include "gesturegru/corpus/synthetic.h"
#include "gesturegru/model/checkpoint.h"
#include "gesturegru/parallel/distributed.h"
#include "gesturegru/model/trained_model.h"

namespace gesturegru::train {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using testing::executable;

std::string find_on_path(const std::string& name) {
  const char* path = std::getenv("PATH");
  std::istringstream dirs(path ? path : "");
  std::string dir;
  while (std::getline(dirs, dir, ':')) {
    const fs::path candidate = fs::path(dir) / name;
    if (!dir.empty() && ::access(candidate.c_str(), X_OK) == 0) return candidate.string();
  }
  return "";
}

// mpirun for N ranks over TCP on the loopback interface (as on a cluster, but on one machine).
std::vector<std::string> mpirun(int ranks) {
  std::vector<std::string> args = {find_on_path("mpirun"), "--oversubscribe", "-np", std::to_string(ranks),
                                   "--mca", "btl", "self,tcp", "--mca", "btl_tcp_if_include", "lo",
                                   "--mca", "oob_tcp_if_include", "lo"};
  if (::geteuid() == 0) args.insert(args.begin() + 1, "--allow-run-as-root");
  return args;
}

std::vector<std::string> operator+(std::vector<std::string> a, const std::vector<std::string>& b) {
  a.insert(a.end(), b.begin(), b.end());
  return a;
}

struct Outcome {
  int code;
  std::string err;
};

Outcome run(const testing::TempDir& dir, const std::vector<std::string>& args) {
  const std::string out = dir.file("stdout.txt"), err = dir.file("stderr.txt");
  const int code = testing::run_process(args, out, err).exit_code;
  return {code, testing::slurp(err) + testing::slurp(out)};
}

std::vector<json> read_log(const std::string& run_dir) {
  std::ifstream in(run_dir + "/train-log.jsonl");
  std::vector<json> records;
  std::string line;
  while (std::getline(in, line)) {
    if (!line.empty()) records.push_back(json::parse(line));
  }
  return records;
}

// Every logged loss of `b` equals `a`'s within `tolerance` (relative), at the same iterations.
void expect_same_curve(const std::vector<json>& a, const std::vector<json>& b, double tolerance) {
  ASSERT_GE(a.size(), 2u);
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    ASSERT_EQ(a[i]["iteration"], b[i]["iteration"]);
    for (const char* key : {"train_mse", "train_angle_loss", "train_grad_norm", "validation_mse",
                            "validation_angle_loss", "learning_rate", "zero_velocity_mse", "mean_pose_mse"}) {
      const double x = a[i][key].get<double>(), y = b[i][key].get<double>();
      ASSERT_TRUE(std::isfinite(x)) << key;
      EXPECT_LE(std::abs(x - y), tolerance * std::abs(x))
          << key << " at iteration " << a[i]["iteration"] << ": " << x << " (1 process) vs " << y;
    }
  }
}

// Pids of the running `program` processes whose command line contains `marker`.
std::vector<pid_t> ranks_of(const std::string& program, const std::string& marker) {
  std::vector<pid_t> pids;
  for (const auto& entry : fs::directory_iterator("/proc")) {
    const std::string name = entry.path().filename().string();
    if (name.find_first_not_of("0123456789") != std::string::npos) continue;
    std::string cmdline = testing::slurp(entry.path().string() + "/cmdline");
    for (char& c : cmdline) c = c == '\0' ? ' ' : c;
    if (cmdline.rfind(program, 0) == 0 && cmdline.find(marker) != std::string::npos) pids.push_back(std::stoi(name));
  }
  return pids;
}

class MpiTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const char* require = std::getenv("GESTUREGRU_REQUIRE_MPI");
    const bool required = require && std::string(require) == "1";
    std::string missing;
    if (!parallel::mpi_available()) missing = "the build has no MPI (GESTUREGRU_MPI, libopenmpi-dev)";
    else if (find_on_path("mpirun").empty()) missing = "mpirun is not on PATH (openmpi-bin)";
    else if (executable("pretrain-motion").empty() || executable("train-speech2motion").empty()) {
      missing = "executables not built in " + testing::bin_dir();
    }
    if (!missing.empty()) {
      if (required) FAIL() << "GESTUREGRU_REQUIRE_MPI=1 but " << missing;
      GTEST_SKIP() << missing;
    }
    corpus::SyntheticCorpusOptions options;
    options.out_dir = corpus_ = dir_.file("corpus");
    options.takes = 4;
    options.seconds = 12;
    options.sample_rate = 16000;
    options.validation_takes = 1;
    corpus::write_synthetic_corpus(options);
  }

  // A mini pretraining run: 60 steps, evaluated every 20, 1 thread per process.
  std::vector<std::string> pretrain(const std::string& out, int batch = 16) const {
    return {executable("pretrain-motion"), "--config", testing::source_dir() + "/configs/mini/pretrain-motion.json",
            "--corpus", corpus_, "--out", out, "--set", "model.hidden=24", "--set", "model.encoder_steps=30",
            "--set", "train.eval_every=20", "--set", "corpus.num_validation_takes=1",
            "--iterations", "60", "--threads", "1", "--quiet", "--batch-size", std::to_string(batch)};
  }
  // Speech training with an odd batch (3 + 2 windows on 2 ranks), chained windows and seed noise.
  std::vector<std::string> speech(const std::string& out) const {
    return {executable("train-speech2motion"), "--config",
            testing::source_dir() + "/configs/mini/speech-shallow-scratch.json", "--corpus", corpus_, "--out", out,
            "--set", "model.hidden=24", "--set", "model.encoder_steps=30", "--set", "train.eval_every=20",
            "--set", "corpus.num_validation_takes=1", "--set", "train.chain_windows=2",
            "--set", "train.seed_noise=0.05", "--iterations", "60", "--threads", "1", "--quiet",
            "--batch-size", "5"};
  }

  // mpirun of two ranks of pretrain(run_dir) that train until stopped, `extra` flags last.
  std::vector<std::string> endless_job(const std::string& run_dir, const std::vector<std::string>& extra = {}) const {
    std::vector<std::string> args = pretrain(run_dir);
    args[args.size() - 6] = "1000000";  // --iterations: until stopped
    return mpirun(2) + args + extra;
  }
  // The pids of the two ranks training into run_dir (sorted; fewer when they did not start in 60 s).
  static std::vector<pid_t> running_ranks(const std::string& run_dir) {
    std::vector<pid_t> ranks;
    for (int i = 0; i < 1200 && ranks.size() < 2; ++i) {
      if (fs::exists(run_dir + "/train-log.jsonl")) ranks = ranks_of(executable("pretrain-motion"), run_dir);
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    std::sort(ranks.begin(), ranks.end());
    return ranks;
  }

  testing::TempDir dir_;
  std::string corpus_;
};

TEST_F(MpiTest, TwoRanksLogTheCurveOfOneProcess) {
  const std::string one = dir_.file("one"), two = dir_.file("two");
  Outcome a = run(dir_, pretrain(one));
  ASSERT_EQ(a.code, 0) << a.err;
  Outcome b = run(dir_, mpirun(2) + pretrain(two));
  ASSERT_EQ(b.code, 0) << b.err;
  expect_same_curve(read_log(one), read_log(two), 1e-5);
  // Rank 0 alone wrote the run folder: the same files as one process, no rank's leftovers.
  std::vector<std::string> files_one, files_two;
  for (const auto& e : fs::directory_iterator(one)) files_one.push_back(e.path().filename().string());
  for (const auto& e : fs::directory_iterator(two)) files_two.push_back(e.path().filename().string());
  std::sort(files_one.begin(), files_one.end());
  std::sort(files_two.begin(), files_two.end());
  EXPECT_EQ(files_one, files_two);
  EXPECT_EQ(testing::slurp(one + "/normalisation.json"), testing::slurp(two + "/normalisation.json"));
  EXPECT_EQ(read_log(two).size(), 3u);  // one record per evaluation, not one per rank
}

TEST_F(MpiTest, SpeechWithUnevenSharesChainsAndNoise) {
  const std::string one = dir_.file("one"), two = dir_.file("two");
  Outcome a = run(dir_, speech(one));
  ASSERT_EQ(a.code, 0) << a.err;
  Outcome b = run(dir_, mpirun(2) + speech(two));
  ASSERT_EQ(b.code, 0) << b.err;
  expect_same_curve(read_log(one), read_log(two), 1e-5);
}

// train.allreduce_overlap starts a module's buckets from the backward pass: the same buckets,
// summed in the same order, so the runs are bit-identical (parameters and optimiser state of the
// last checkpoint, every logged number). The deep arrangement (decoder, middle, encoder), small
// buckets (many per module), chained windows (only the last window's backward may start them).
TEST_F(MpiTest, OverlappedGradientSumsAreBitIdentical) {
  std::vector<model::Checkpoint> checkpoints;
  std::vector<std::vector<json>> logs;
  for (const char* overlap : {"false", "true"}) {
    const std::string out = dir_.file(std::string("overlap-") + overlap);
    std::vector<std::string> args = speech(out);
    args.erase(std::find(args.begin(), args.end(), "--quiet"));  // for the line naming the buckets
    Outcome o = run(dir_, mpirun(2) + args +
                              std::vector<std::string>{"--set", "model.arrangement=speech_deep", "--set",
                                                       "train.allreduce_bucket_mb=0.002", "--set",
                                                       std::string("train.allreduce_overlap=") + overlap});
    ASSERT_EQ(o.code, 0) << o.err;
    // "... bytes of gradients summed per step in N buckets": several per module.
    const std::size_t at = o.err.find(" buckets");
    ASSERT_NE(at, std::string::npos) << o.err;
    EXPECT_GT(std::stoi(o.err.substr(o.err.rfind(' ', at - 1) + 1)), 6) << o.err;
    checkpoints.push_back(model::read_checkpoint(out + "/" + model::kLatestCheckpoint));
    logs.push_back(read_log(out));
  }
  ASSERT_EQ(checkpoints[0].tensors.size(), checkpoints[1].tensors.size());
  std::size_t compared = 0;
  for (std::size_t i = 0; i < checkpoints[0].tensors.size(); ++i) {
    const model::TensorData& a = checkpoints[0].tensors[i];
    const model::TensorData& b = checkpoints[1].tensors[i];
    ASSERT_EQ(a.name, b.name);
    ASSERT_EQ(a.values.size(), b.values.size()) << a.name;
    EXPECT_EQ(std::memcmp(a.values.data(), b.values.data(), a.values.size() * sizeof(float)), 0) << a.name;
    if (a.name.rfind("param/middle.", 0) == 0) ++compared;
  }
  EXPECT_GT(compared, 0u);  // the deep model's middle GRU was trained and compared
  ASSERT_EQ(logs[0].size(), 3u);
  ASSERT_EQ(logs[1].size(), logs[0].size());
  for (std::size_t i = 0; i < logs[0].size(); ++i) {
    for (const char* key : {"train_mse", "train_grad_norm", "validation_mse", "validation_angle_loss"}) {
      EXPECT_EQ(logs[0][i][key].get<double>(), logs[1][i][key].get<double>()) << key << " at record " << i;
    }
  }
}

TEST_F(MpiTest, ResumeWithAnotherNumberOfRanks) {
  // Two ranks, SIGTERM to rank 1 alone: every rank ends with 130 after one checkpoint.
  const std::string run_dir = dir_.file("interrupted");
  testing::Process job(endless_job(run_dir), dir_.file("o.txt"), dir_.file("e.txt"));
  const std::vector<pid_t> ranks = running_ranks(run_dir);
  ASSERT_EQ(ranks.size(), 2u);
  ::kill(ranks[1], SIGTERM);
  EXPECT_EQ(job.wait().exit_code, 130) << testing::slurp(dir_.file("e.txt"));
  const std::string err = testing::slurp(dir_.file("e.txt"));
  EXPECT_NE(err.find("--resume"), std::string::npos) << err;
  const long long stopped = model::load_trained_model(run_dir, model::kLatestCheckpoint).iteration;
  ASSERT_GT(stopped, 0);
  // Continued by one process, it logs the curve of one uninterrupted process.
  const std::string end = std::to_string(stopped + 40);
  Outcome resumed = run(dir_, {executable("pretrain-motion"), "--resume", run_dir, "--iterations", end, "--quiet"});
  ASSERT_EQ(resumed.code, 0) << resumed.err;
  const std::string reference = dir_.file("reference");
  std::vector<std::string> whole = pretrain(reference);
  whole[whole.size() - 6] = end;
  ASSERT_EQ(run(dir_, whole).code, 0);
  expect_same_curve(read_log(reference), read_log(run_dir), 1e-5);

  // One process stopped at 40, continued to 60 by two ranks: the curve of one process to 60.
  const std::string short_run = dir_.file("short"), sixty = dir_.file("sixty");
  std::vector<std::string> first = pretrain(short_run);
  first[first.size() - 6] = "40";
  ASSERT_EQ(run(dir_, first).code, 0);
  ASSERT_EQ(run(dir_, pretrain(sixty)).code, 0);
  Outcome continued =
      run(dir_, mpirun(2) + std::vector<std::string>{executable("pretrain-motion"), "--resume", short_run,
                                                     "--iterations", "60", "--quiet"});
  ASSERT_EQ(continued.code, 0) << continued.err;
  expect_same_curve(read_log(sixty), read_log(short_run), 1e-5);
}

TEST_F(MpiTest, ADeadRankEndsTheJob) {
  const std::string run_dir = dir_.file("killed");
  testing::Process job(endless_job(run_dir), dir_.file("o.txt"), dir_.file("e.txt"));
  const std::vector<pid_t> ranks = running_ranks(run_dir);
  ASSERT_EQ(ranks.size(), 2u);
  ::kill(ranks[1], SIGKILL);
  // The job ends (no rank waits forever); 120 s bounds a hang, it is no speed check.
  bool ended = false;
  for (int i = 0; i < 1200 && !ended; ++i) {
    ended = job.finished();
    if (!ended) std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  ASSERT_TRUE(ended) << "rank 0 still runs 120 s after rank 1 was killed";
  const testing::ProcessResult result = job.wait();
  EXPECT_NE(result.exit_code, 0);
  EXPECT_TRUE(ranks_of(executable("pretrain-motion"), run_dir).empty());
  const std::string err = testing::slurp(dir_.file("e.txt"));
  EXPECT_NE(err.find("rank 1"), std::string::npos) << err;
}

// With and without train.allreduce_overlap: rank 0 then waits in non-blocking sums started from
// the backward pass (polled by the progress thread too), or in the sums started after it.
TEST_F(MpiTest, AHungRankEndsTheJobAfterTheTimeout) {
  for (const char* overlap : {"true", "false"}) {
    SCOPED_TRACE(std::string("train.allreduce_overlap=") + overlap);
    const std::string run_dir = dir_.file(std::string("hung-") + overlap);
    const std::string out = dir_.file(std::string("o-") + overlap), err_file = dir_.file(std::string("e-") + overlap);
    testing::Process job(endless_job(run_dir, {"--set", "train.rank_timeout_seconds=3", "--set",
                                               std::string("train.allreduce_overlap=") + overlap}),
                         out, err_file);
    const std::vector<pid_t> ranks = running_ranks(run_dir);
    ASSERT_EQ(ranks.size(), 2u);
    ::kill(ranks[1], SIGSTOP);  // alive, but never joins the next sum
    bool ended = false;
    for (int i = 0; i < 1200 && !ended; ++i) {  // 120 s bounds a hang; the timeout is 3 s
      ended = job.finished();
      if (!ended) std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    if (!ended) ::kill(ranks[1], SIGKILL);
    ASSERT_TRUE(ended) << "the job still runs 120 s after rank 1 stopped";
    EXPECT_EQ(job.wait().exit_code, 3);
    const std::string err = testing::slurp(err_file);
    EXPECT_NE(err.find("rank 0 of 2: the other ranks did not complete the gradient sum within 3"), std::string::npos)
        << err;
    EXPECT_TRUE(ranks_of(executable("pretrain-motion"), run_dir).empty());
  }
}

TEST_F(MpiTest, DivergenceStopsEveryRankAtTheSameStep) {
  Outcome o = run(dir_, mpirun(2) + pretrain(dir_.file("diverged")) +
                            std::vector<std::string>{"--learning-rate", "1e30", "--set", "optim.clip_global_norm=0"});
  EXPECT_EQ(o.code, 3) << o.err;
  const std::size_t first = o.err.find("training diverged at iteration");
  ASSERT_NE(first, std::string::npos) << o.err;
  // Printed once (by rank 0): every rank stopped with the same error.
  EXPECT_EQ(o.err.find("training diverged at iteration", first + 1), std::string::npos) << o.err;
}

TEST_F(MpiTest, RanksThatDifferAreRefused) {
  // A different config (MPMD: one more --set on rank 1).
  std::vector<std::string> rank0 = pretrain(dir_.file("c"));
  std::vector<std::string> args = mpirun(1) + rank0 + std::vector<std::string>{":", "-np", "1"} + rank0 +
                                  std::vector<std::string>{"--seed", "7"};
  Outcome config = run(dir_, args);
  EXPECT_EQ(config.code, 1) << config.err;
  EXPECT_NE(config.err.find("train.seed"), std::string::npos) << config.err;
  EXPECT_FALSE(fs::exists(dir_.file("c") + "/train-log.jsonl"));

  // The same corpus folder name, another file behind it (ranks started in different folders).
  const std::string other = dir_.file("elsewhere");
  fs::create_directories(other);
  fs::copy(corpus_, other + "/corpus", fs::copy_options::recursive);
  corpus::SyntheticCorpusOptions options;
  options.out_dir = dir_.file("other-corpus");
  options.takes = 4;
  options.seconds = 12;
  options.sample_rate = 16000;
  options.seed = 99;
  corpus::write_synthetic_corpus(options);
  fs::copy_file(options.out_dir + "/take_001.bvh", other + "/corpus/take_001.bvh",
                fs::copy_options::overwrite_existing);
  fs::remove_all(other + "/corpus/.gesturegru-cache");
  std::vector<std::string> relative = pretrain(dir_.file("d"));
  relative[4] = "corpus";  // --corpus
  args = mpirun(1) + std::vector<std::string>{"-wdir", dir_.path().string()} + relative +
         std::vector<std::string>{":", "-np", "1", "-wdir", other} + relative;
  Outcome data = run(dir_, args);
  EXPECT_EQ(data.code, 2) << data.err;
  EXPECT_NE(data.err.find("take_001"), std::string::npos) << data.err;
  EXPECT_NE(data.err.find("differs from rank 0"), std::string::npos) << data.err;

  // A corpus that only rank 0 can read: every rank stops with rank 1's error, none waits.
  const std::string empty = dir_.file("no-corpus-here");
  fs::create_directories(empty);
  args = mpirun(1) + std::vector<std::string>{"-wdir", dir_.path().string()} + relative +
         std::vector<std::string>{":", "-np", "1", "-wdir", empty} + relative;
  Outcome missing = run(dir_, args);
  EXPECT_EQ(missing.code, 2) << missing.err;
  EXPECT_NE(missing.err.find("rank 1 of 2: "), std::string::npos) << missing.err;
}

TEST_F(MpiTest, PredictShardsWriteWhatOneProcessWrites) {
  if (executable("predict").empty()) GTEST_SKIP() << "predict not built";
  const std::string model = dir_.file("speech");
  std::vector<std::string> train = speech(model);
  ASSERT_EQ(run(dir_, train).code, 0);
  // Five inputs in groups of two rows (--batch 2): shares of 2 + 1 groups.
  const std::string inputs = dir_.file("inputs");
  fs::create_directories(inputs);
  for (int t = 0; t < 4; ++t) {
    fs::copy_file(corpus_ + "/take_00" + std::to_string(t) + ".wav", inputs + "/t" + std::to_string(t) + ".wav");
  }
  fs::copy_file(corpus_ + "/take_000.wav", inputs + "/t4.wav");
  const std::vector<std::string> predict = {executable("predict"), "--model", model, "--quiet", "--threads", "1",
                                            "--batch", "2"};
  ASSERT_EQ(run(dir_, predict + std::vector<std::string>{"--out-dir", dir_.file("one"), inputs}).code, 0);
  for (const char* shard : {"0/2", "1/2"}) {
    Outcome o = run(dir_, predict + std::vector<std::string>{"--out-dir", dir_.file("shards"), "--shard", shard, inputs});
    ASSERT_EQ(o.code, 0) << o.err;
  }
  Outcome m = run(dir_, mpirun(2) + predict + std::vector<std::string>{"--out-dir", dir_.file("ranks"), inputs});
  ASSERT_EQ(m.code, 0) << m.err;
  int compared = 0;
  for (const auto& e : fs::directory_iterator(dir_.file("one"))) {
    const std::string name = e.path().filename().string();
    const std::string expected = testing::slurp(e.path().string());
    ASSERT_FALSE(expected.empty());
    EXPECT_EQ(testing::slurp(dir_.file("shards") + "/" + name), expected) << name;
    EXPECT_EQ(testing::slurp(dir_.file("ranks") + "/" + name), expected) << name;
    ++compared;
  }
  EXPECT_EQ(compared, 5);
  EXPECT_EQ(run(dir_, predict + std::vector<std::string>{"--out-dir", dir_.file("x"), "--shard", "2/2", inputs}).code, 1);
}

}  // namespace
}  // namespace gesturegru::train
