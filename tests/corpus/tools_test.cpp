// gesture-data and make-synthetic-corpus as built executables (skipped when not built).
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "common/process.h"
#include "common/test_util.h"
#include "corpus/corpus_test_util.h"
#include "gesturegru/motion/bvh.h"
#include "gesturegru/util/atomic_file.h"
#include "gesturegru/util/npy.h"

namespace gesturegru {
namespace {

namespace fs = std::filesystem;

std::string tool(const std::string& name) { return testing::bin_dir() + "/" + name; }

// Runs `command`, its stdout into `stdout_path` (discarded when empty); returns the exit code.
int run(const std::string& command, const std::string& stdout_path = "") {
  return testing::run_shell(command, stdout_path.empty() ? "/dev/null" : stdout_path, "/dev/null").exit_code;
}

#define REQUIRE_TOOL(name)                                                         \
  if (!fs::exists(tool(name))) GTEST_SKIP() << tool(name) << " not built: skipping"

TEST(Tools, SyntheticGeneratorIsDeterministic) {
  REQUIRE_TOOL("make-synthetic-corpus");
  testing::TempDir dir;
  const std::string args = " --takes 2 --seconds 3 --seed 5 --validation-takes 1";
  ASSERT_EQ(run(tool("make-synthetic-corpus") + " --out " + dir.file("a") + args), 0);
  ASSERT_EQ(run(tool("make-synthetic-corpus") + " --out " + dir.file("b") + args), 0);
  for (const char* f : {"take_000.wav", "take_000.bvh", "take_001.bvh", "corpus.json"}) {
    EXPECT_EQ(read_file(dir.file(std::string("a/") + f)), read_file(dir.file(std::string("b/") + f))) << f;
  }
  EXPECT_EQ(run(tool("make-synthetic-corpus") + " --takes 2"), 1) << "missing --out is a usage error";
  EXPECT_EQ(run(tool("make-synthetic-corpus") + " --out " + dir.file("c") + " --takes 0"), 1);
}

TEST(Tools, GestureDataConvertsAndRoundTrips) {
  REQUIRE_TOOL("gesture-data");
  REQUIRE_TOOL("make-synthetic-corpus");
  testing::TempDir dir;
  ASSERT_EQ(run(tool("make-synthetic-corpus") + " --out " + dir.path().string() +
                " --takes 1 --seconds 3 --validation-takes 0"),
            0);
  const std::string gd = tool("gesture-data");
  const std::string bvh = dir.file("take_000.bvh"), wav = dir.file("take_000.wav");

  ASSERT_EQ(run(gd + " logmel " + wav + " " + dir.file("mel.npy")), 0);
  const NpyArray mel = read_npy(dir.file("mel.npy"));
  EXPECT_EQ(mel.shape, (std::vector<std::int64_t>{150, 27}));  // 3 s at 50 fps
  const nlohmann::json mel_side = read_npy_sidecar(dir.file("mel.npy"));
  EXPECT_EQ(mel_side["columns"].size(), 27u);
  EXPECT_EQ(mel_side["fps"], 50.0);

  ASSERT_EQ(run(gd + " bvh2npy " + bvh + " " + dir.file("m.npy")), 0);
  const NpyArray m = read_npy(dir.file("m.npy"));
  const motion::BvhMotion original = motion::read_bvh(bvh);
  EXPECT_EQ(m.shape, (std::vector<std::int64_t>{original.num_frames(), 45}));
  const nlohmann::json side = read_npy_sidecar(dir.file("m.npy"));
  EXPECT_EQ(side["columns"][0], "Hips:Xposition");
  EXPECT_NEAR(side["fps"].get<double>(), 59.94, 1e-6);
  // Root position columns are the file's channel values.
  EXPECT_NEAR(m.data[1], original.frames(0, 1), 1e-4);

  ASSERT_EQ(run(gd + " npy2bvh " + dir.file("m.npy") + " --skeleton " + bvh + " " + dir.file("back.bvh")), 0);
  const motion::BvhMotion back = motion::read_bvh(dir.file("back.bvh"));
  ASSERT_EQ(back.num_frames(), original.num_frames());
  EXPECT_LT((back.frames - original.frames).cwiseAbs().maxCoeff(), 1e-3);  // degrees, float32 exp maps

  ASSERT_EQ(run(gd + " resample " + bvh + " --fps 50 " + dir.file("r.bvh")), 0);
  EXPECT_NEAR(motion::read_bvh(dir.file("r.bvh")).fps(), 50.0, 1e-9);

  ASSERT_EQ(run(gd + " info " + bvh, dir.file("info.json")), 0);
  const nlohmann::json info = nlohmann::json::parse(read_file(dir.file("info.json")));
  EXPECT_EQ(info["type"], "bvh");
  EXPECT_EQ(info["channels"], 45);

  // Errors map to the documented exit codes.
  EXPECT_EQ(run(gd + " info " + dir.file("missing.bvh")), 2);
  write_file_atomically(dir.file("bad.bvh"), std::string("HIERARCHY\nROOT"));
  EXPECT_EQ(run(gd + " bvh2npy " + dir.file("bad.bvh") + " " + dir.file("x.npy")), 2);
  EXPECT_EQ(run(gd + " frobnicate"), 1);
  const std::vector<float> narrow(10 * 7, 0.0f);
  write_npy(dir.file("narrow.npy"), narrow.data(), {10, 7});
  EXPECT_EQ(run(gd + " npy2bvh " + dir.file("narrow.npy") + " --skeleton " + bvh + " --fps 50 " + dir.file("n.bvh")), 2)
      << "7 columns do not fit the 45 of the skeleton";
  EXPECT_EQ(run(gd + " npy2bvh " + dir.file("narrow.npy") + " --skeleton " + bvh + " " + dir.file("n.bvh")), 1)
      << "no frame rate: neither --fps nor a sidecar";
  EXPECT_EQ(run(gd + " logmel " + wav + " " + dir.file("y.npy") + " --bands 0"), 1);
  // A sidecar whose values have the wrong type (nlohmann::json type_error) or a number beyond
  // double (out_of_range) is bad data, not a crash or a runtime failure.
  for (const std::string side_text : {R"({"motion": {"joints": [1, 2]}, "fps": 50})",
                                      R"({"columns": [null], "fps": 50})", R"({"fps": 1e400})", "[1, 2]"}) {
    fs::copy_file(dir.file("m.npy"), dir.file("typed.npy"), fs::copy_options::overwrite_existing);
    write_file_atomically(dir.file("typed.json"), side_text);
    EXPECT_EQ(run(gd + " npy2bvh " + dir.file("typed.npy") + " --skeleton " + bvh + " --fps 50 " + dir.file("t.bvh")), 2)
        << side_text;
    EXPECT_FALSE(fs::exists(dir.file("t.bvh"))) << side_text;
  }
}

TEST(Tools, GestureDataC3dToNpyMarksInvalidPointsAsNan) {
  REQUIRE_TOOL("gesture-data");
  GESTUREGRU_REALDATA_FILE(c3d, "c3d/Eb015pi.c3d");
  testing::TempDir dir;
  ASSERT_EQ(run(tool("gesture-data") + " c3d2npy " + c3d + " " + dir.file("c.npy")), 0);
  const NpyArray a = read_npy(dir.file("c.npy"));
  ASSERT_EQ(a.shape.size(), 3u);
  EXPECT_EQ(a.shape[2], 3);
  const nlohmann::json side = read_npy_sidecar(dir.file("c.npy"));
  EXPECT_EQ(side["columns"].size(), static_cast<std::size_t>(a.shape[1]));
  // Each invalid sample is NaN in all three coordinates; valid ones are finite.
  long nan_points = 0;
  for (std::int64_t i = 0; i < a.count(); i += 3) {
    const bool n0 = std::isnan(a.data[i]), n1 = std::isnan(a.data[i + 1]), n2 = std::isnan(a.data[i + 2]);
    EXPECT_EQ(n0, n1);
    EXPECT_EQ(n0, n2);
    nan_points += n0;
  }
  // The info subcommand counts the same invalid samples.
  ASSERT_EQ(run(tool("gesture-data") + " info " + c3d, dir.file("i.json")), 0);
  const nlohmann::json info = nlohmann::json::parse(read_file(dir.file("i.json")));
  EXPECT_EQ(info["invalid_samples"].get<long>(), nan_points);
  EXPECT_EQ(info["frames"].get<long>(), a.shape[0]);
}

// pose2bvh and cut as a user runs them: a 3-joint chain (30 s at 20 fps), then its cut; exit codes.
TEST(Tools, GestureDataPose2bvhAndCut) {
  REQUIRE_TOOL("gesture-data");
  testing::TempDir dir;
  const int T = 600, J = 3;
  std::vector<float> poses;
  for (int f = 0; f < T; ++f) {
    const double a = 0.01 * f;  // every joint turns about z by a more than its parent
    for (int j = 0; j < J; ++j) {
      // Global rotation about z by (j + 1) a; each bone 0.3 m along its parent's y.
      double x = 0.1 * std::sin(0.02 * f), y = 1.0;
      for (int k = 1; k <= j; ++k) {
        x += -0.3 * std::sin(k * a);
        y += 0.3 * std::cos(k * a);
      }
      const double h = 0.5 * (j + 1) * a;
      for (double v : {x, y, 0.0, 0.0, 0.0, std::sin(h), std::cos(h)}) poses.push_back(static_cast<float>(v));
    }
  }
  write_npy(dir.file("take.npy"), poses.data(), {T, J, 7});
  const std::string gd = tool("gesture-data");
  ASSERT_EQ(run(gd + " pose2bvh " + dir.file("take.npy") + " " + dir.file("take.bvh") +
                " --parents -1,0,1 --fps 20 --names root,mid,tip --position-scale 100"),
            0);
  const motion::BvhMotion m = motion::read_bvh(dir.file("take.bvh"));
  ASSERT_EQ(m.num_frames(), T);
  EXPECT_NEAR(m.fps(), 20.0, 1e-12);
  EXPECT_NEAR((m.skeleton.joints[2].offset - Eigen::Vector3d(0, 30, 0)).norm(), 0, 1e-4);
  EXPECT_NEAR(m.frames(100, 3), 180.0 / M_PI, 1e-4);  // the root's Zrotation: 1 rad at frame 100

  testing::write_test_wav(dir.file("take.wav"), 30.0);
  ASSERT_EQ(run(gd + " cut " + dir.file("take.wav") + " " + dir.file("take.bvh") + " " + dir.file("corpus") +
                " --min-seconds 10 --max-seconds 20 --validation 1"),
            0);
  const nlohmann::json manifest = nlohmann::json::parse(read_file(dir.file("corpus/corpus.json")));
  ASSERT_EQ(manifest["takes"].size(), 2u);
  EXPECT_EQ(manifest["takes"][1]["name"], "take_01");
  EXPECT_EQ(manifest["takes"][1]["split"], "validation");
  EXPECT_EQ(motion::read_bvh(dir.file("corpus/take_00.bvh")).num_frames(), 300);

  const std::string err = dir.file("err.txt");
  auto code = [&](const std::string& args) { return testing::run_shell(gd + " " + args, "/dev/null", err).exit_code; };
  EXPECT_EQ(code("pose2bvh " + dir.file("take.npy") + " " + dir.file("x.bvh") + " --parents 0,0 --fps 20"), 2);
  EXPECT_NE(read_file(err).find("take.npy': 3 joints, but --parents lists 2"), std::string::npos) << read_file(err);
  EXPECT_EQ(code("pose2bvh " + dir.file("take.npy") + " " + dir.file("x.bvh") + " --parents 0,2,1 --fps 20"), 1);
  EXPECT_EQ(code("pose2bvh " + dir.file("take.npy") + " " + dir.file("x.bvh") + " --parents 0,0,1 --fps 20 --quaternion-order abc"), 1);
  EXPECT_EQ(code("pose2bvh " + dir.file("take.npy") + " " + dir.file("x.bvh") + " --fps 20"), 1) << "--parents is required";
  EXPECT_FALSE(fs::exists(dir.file("x.bvh")));
  testing::write_test_wav(dir.file("short.wav"), 25.0);
  EXPECT_EQ(code("cut " + dir.file("short.wav") + " " + dir.file("take.bvh") + " " + dir.file("c2")), 2);
  EXPECT_NE(read_file(err).find("more than corpus.max_length_difference"), std::string::npos) << read_file(err);
  EXPECT_EQ(code("cut " + dir.file("short.wav") + " " + dir.file("take.bvh") + " " + dir.file("c2") +
                 " --set corpus.max_length_difference=6"),
            0);
  EXPECT_EQ(code("cut " + dir.file("take.wav") + " " + dir.file("take.bvh") + " " + dir.file("c3") + " --max-seconds 5"), 1);
}

}  // namespace
}  // namespace gesturegru
