// The `bench` executable still runs: a tiny run of the pipeline cases (a 3 s WAV, a 500-frame BVH)
// must exit 0 and print JSON with the keys compare.sh reads. No timing is checked (speed is the
// bench's own business, measured on a quiet machine).
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "common/process.h"
#include "common/test_util.h"

namespace gesturegru {
namespace {

namespace fs = std::filesystem;
using testing::slurp;

// Every key present and a finite number > 0.
void expect_positive(const nlohmann::json& j, const std::string& where, const std::vector<std::string>& keys) {
  for (const auto& key : keys) {
    ASSERT_TRUE(j.contains(key)) << where << " lacks \"" << key << "\": " << j.dump();
    ASSERT_TRUE(j[key].is_number()) << where << "." << key << " is not a number: " << j[key].dump();
    const double v = j[key].get<double>();
    EXPECT_TRUE(std::isfinite(v) && v > 0) << where << "." << key << " = " << v;
  }
}

TEST(Bench, TinyPipelineRunPrintsTheExpectedJson) {
  const std::string bench = testing::bin_dir() + "/bench";
  ASSERT_TRUE(fs::exists(bench)) << bench << " is not built (cmake --build <build> --target bench)";
  testing::TempDir dir;
  const std::string out = dir.file("stdout"), err = dir.file("stderr");
  const int code = testing::run_process({bench, "--iterations", "1", "--threads", "1", "--only", "predict,logmel,bvh",
                                        "--predict-minutes", "0.05", "--bvh-frames", "500", "--temp-dir",
                                        dir.path().string(), "--out", dir.file("bench.json")},
                                       out, err)
                       .exit_code;
  ASSERT_EQ(code, 0) << slurp(err);
  const nlohmann::json j = nlohmann::json::parse(slurp(out), nullptr, false);
  ASSERT_FALSE(j.is_discarded()) << "stdout is not JSON:\n" << slurp(out);
  EXPECT_EQ(j, nlohmann::json::parse(slurp(dir.file("bench.json")))) << "--out differs from stdout";
  EXPECT_EQ(j.value("implementation", ""), "gesturegru-eigen");
  EXPECT_EQ(j.value("threads", 0), 1);
  expect_positive(j, "top level", {"sgemm_gflops", "peak_rss_mb"});
  ASSERT_TRUE(j.contains("cases"));
  EXPECT_TRUE(j["cases"].empty()) << "--only left out the model cases";

  ASSERT_TRUE(j.contains("predict"));
  const nlohmann::json& p = j["predict"];
  expect_positive(p, "predict",
                  {"audio_seconds", "sample_rate", "wav_mb", "hidden", "encoder_steps", "decoder_steps", "input_dim",
                   "motion_dim", "parameters", "hop", "model_frames", "windows", "bvh_mb", "end_to_end_s",
                   "end_to_end_rtf", "end_to_end_peak_rss_mb", "read_audio_s", "logmel_s", "model_s", "model_rtf",
                   "write_bvh_s", "peak_rss_mb"});
  // Paper-size shallow model on 3 s of 44.1 kHz audio: 150 frames at 50 fps, ceil(130 / 20) + 1 windows.
  EXPECT_EQ(p.value("arrangement", ""), "speech_shallow");
  EXPECT_EQ(p.value("hidden", 0), 1024);
  EXPECT_EQ(p.value("motion_dim", 0), 54);
  EXPECT_EQ(p.value("input_dim", 0), 27);
  EXPECT_EQ(p.value("sample_rate", 0), 44100);
  EXPECT_NEAR(p.value("audio_seconds", 0.0), 3.0, 1e-9);
  EXPECT_EQ(p.value("model_frames", 0), 150);
  EXPECT_EQ(p.value("windows", 0), 8);

  ASSERT_TRUE(j.contains("logmel"));
  expect_positive(j["logmel"], "logmel",
                  {"audio_seconds", "frames", "bands", "read_audio_s", "read_audio_rtf", "compute_s", "compute_rtf",
                   "peak_rss_mb"});
  EXPECT_EQ(j["logmel"].value("frames", 0), 150);
  EXPECT_EQ(j["logmel"].value("bands", 0), 27);

  ASSERT_TRUE(j.contains("bvh"));
  expect_positive(j["bvh"], "bvh",
                  {"frames", "channels", "mb", "read_s", "read_mb_per_s", "read_frames_per_s", "encode_s",
                   "encode_frames_per_s", "peak_rss_mb"});
  EXPECT_EQ(j["bvh"].value("frames", 0), 500);

  // The temporary WAV / BVH files are removed again.
  for (const auto& entry : fs::directory_iterator(dir.path())) {
    EXPECT_EQ(entry.path().filename().string().rfind("gesturegru-bench-", 0), std::string::npos)
        << "left behind: " << entry.path();
  }
}

TEST(Bench, UnknownCaseIsAUsageError) {
  const std::string bench = testing::bin_dir() + "/bench";
  ASSERT_TRUE(fs::exists(bench)) << bench << " is not built (cmake --build <build> --target bench)";
  testing::TempDir dir;
  EXPECT_NE(testing::run_process({bench, "--only", "shallow,nonsense"}, dir.file("stdout"), dir.file("stderr")).exit_code, 0);
  EXPECT_EQ(slurp(dir.file("stdout")).find('{'), std::string::npos) << "no JSON for a rejected command line";
}

}  // namespace
}  // namespace gesturegru
