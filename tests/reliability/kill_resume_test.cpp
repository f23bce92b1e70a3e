// SIGKILL at an arbitrary moment of a real pretrain-motion run leaves a loadable latest
// checkpoint and log; --resume continues, and the finished curve (train-log.jsonl) equals that of
// a run that was never interrupted, record for record (timings aside).
#include <gtest/gtest.h>
#include <signal.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <random>
#include <thread>

#include <nlohmann/json.hpp>

#include "common/test_util.h"
#include "gesturegru/model/checkpoint.h"
#include "common/process.h"
#include "run_fixture.h"

namespace gesturegru {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using testing::Process;
using testing::ProcessResult;
using testing::TempDir;

constexpr int kIterations = 1200;  // long enough that an optimised build is still running when killed
constexpr int kEvalEvery = 20;

std::vector<json> read_log(const std::string& path) {
  std::vector<json> records;
  std::ifstream in(path);
  std::string line;
  while (std::getline(in, line)) {
    if (!line.empty()) records.push_back(json::parse(line));
  }
  return records;
}

// The record without its wall-clock fields.
json curve_fields(json record) {
  record.erase("seconds");
  record.erase("sequences_per_second");
  return record;
}

long long latest_iteration(const std::string& run) {
  return model::read_checkpoint(run + "/" + model::kLatestCheckpoint).header.at("iteration").get<long long>();
}

// Starts `argv`, waits until the run's latest checkpoint is past `after` iterations, waits
// `delay` more and kills it with SIGKILL. Returns false when the run ended before the kill.
bool kill_mid_run(const testing::MiniRun& run, const std::vector<std::string>& argv, long long after,
                  std::chrono::milliseconds delay, const std::string& log) {
  Process p(run.pretrain_argv(argv), log);
  const std::string latest = run.out + "/" + model::kLatestCheckpoint;
  const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(120);
  for (;;) {
    if (p.finished()) return false;
    if (std::chrono::steady_clock::now() > give_up) {
      ADD_FAILURE() << "no checkpoint after iteration " << after << " within 120 s";
      return false;
    }
    std::error_code ec;
    if (fs::exists(latest, ec)) {
      try {
        if (latest_iteration(run.out) > after) break;
      } catch (const std::exception&) {
        // read while it was being renamed into place: the old or new file, try again
      }
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  std::this_thread::sleep_for(delay);
  p.kill(SIGKILL);
  const ProcessResult r = p.wait();
  return r.signal == SIGKILL;
}

TEST(KillResume, KilledTwiceAndResumedGivesTheUninterruptedCurve) {
  TempDir dir;
  testing::MiniRun run(dir.path(), kIterations, kEvalEvery);

  const std::string reference = dir.file("reference");
  const ProcessResult ref = run.pretrain({"--out", reference, "--quiet"});
  ASSERT_EQ(ref.exit_code, 0) << ref.output;
  const std::vector<json> expected = read_log(reference + "/train-log.jsonl");
  ASSERT_EQ(expected.size(), static_cast<std::size_t>(kIterations / kEvalEvery));

  std::mt19937 rng(7);
  std::uniform_int_distribution<int> delay_ms(0, 40);
  long long killed_at = 0;
  int kills = 0;
  std::vector<std::string> argv = {"--out", run.out, "--quiet"};
  for (int attempt = 0; attempt < 2; ++attempt) {
    const bool killed = kill_mid_run(run, argv, killed_at, std::chrono::milliseconds(delay_ms(rng)),
                                     dir.file("killed-" + std::to_string(attempt) + ".log"));
    if (!killed) break;  // finished first: nothing left to interrupt
    ++kills;
    // What a kill leaves: a checkpoint that loads, and a log whose complete lines parse.
    const long long at = latest_iteration(run.out);
    EXPECT_GT(at, killed_at);
    EXPECT_LT(at, kIterations) << "the kill came after the end";
    killed_at = at;
    const model::Checkpoint c = model::read_checkpoint(run.out + "/" + model::kLatestCheckpoint);
    EXPECT_FALSE(c.tensors.empty());
    std::ifstream log(run.out + "/train-log.jsonl");
    std::string line;
    int complete = 0;
    while (std::getline(log, line)) {
      if (!line.empty() && !json::parse(line, nullptr, false).is_discarded()) ++complete;
    }
    EXPECT_GE(complete, killed_at / kEvalEvery);
    argv = {"--resume", run.out, "--quiet"};
  }
  ASSERT_GE(kills, 1) << "the run finished before it could be killed; make it longer";

  const ProcessResult resumed = run.pretrain({"--resume", run.out, "--quiet"});
  ASSERT_EQ(resumed.exit_code, 0) << resumed.output;
  const std::vector<json> got = read_log(run.out + "/train-log.jsonl");
  ASSERT_EQ(got.size(), expected.size());
  for (std::size_t i = 0; i < got.size(); ++i) {
    EXPECT_EQ(curve_fields(got[i]), curve_fields(expected[i])) << "record " << i << " after " << kills << " kills";
  }
  EXPECT_EQ(latest_iteration(run.out), kIterations);
}

}  // namespace
}  // namespace gesturegru
