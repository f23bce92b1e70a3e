// The "markers" motion representation: gap filling, resampling, root-relative features and the
// save -> load and to_json -> from_json round trips.
#include <gtest/gtest.h>

#include <cmath>

#include "common/test_util.h"
#include "gesturegru/motion/c3d.h"
#include "gesturegru/motion/c3d_markers.h"
#include "gesturegru/motion/representation.h"
#include "gesturegru/util/error.h"

namespace gesturegru::motion {
namespace {

const double kNaN = std::nan("");

TEST(MarkerSignals, FillGapsInterpolatesInsideAndHoldsAtTheEnds) {
  Eigen::MatrixXd x(6, 6);  // two markers
  x.col(0) << kNaN, 1, kNaN, kNaN, 4, kNaN;
  x.col(1) << kNaN, 10, kNaN, kNaN, 40, kNaN;
  x.col(2) << kNaN, -1, kNaN, kNaN, -4, kNaN;
  x.rightCols(3).setConstant(kNaN);
  const auto never = c3d::fill_gaps(x);
  ASSERT_EQ(never, std::vector<int>{1});
  Eigen::VectorXd expected(6);
  expected << 1, 1, 2, 3, 4, 4;
  EXPECT_TRUE(x.col(0).isApprox(expected));
  EXPECT_TRUE(x.col(1).isApprox(10 * expected));
  EXPECT_TRUE(x.col(2).isApprox(-expected));
  EXPECT_TRUE(x.rightCols(3).array().isNaN().all());
}

TEST(MarkerSignals, ResampleLinear) {
  Eigen::MatrixXd ramp(5, 1);  // 5 frames at 50 Hz: t = 0 .. 0.08 s
  ramp << 0, 2, 4, 6, 8;
  const Eigen::MatrixXd up = c3d::resample_linear(ramp, 50.0, 125.0);
  ASSERT_EQ(up.rows(), 11);  // t = 0, 0.008, ..., 0.08
  for (Eigen::Index k = 0; k < up.rows(); ++k) EXPECT_NEAR(up(k, 0), 0.8 * k, 1e-12);
  const Eigen::MatrixXd down = c3d::resample_linear(ramp, 50.0, 20.0);
  ASSERT_EQ(down.rows(), 2);  // t = 0, 0.05
  EXPECT_NEAR(down(1, 0), 5.0, 1e-12);
  EXPECT_EQ(c3d::resample_linear(ramp, 50.0, 50.0), ramp);
}

TEST(MarkerSignals, MatchLabelIgnoresSubjectPrefixWhenUnique) {
  const std::vector<std::string> labels = {"boite:gauche_ext", "boite:droite_ext", "RFT1"};
  EXPECT_EQ(c3d::match_label(labels, "boite:droite_ext"), 1);
  EXPECT_EQ(c3d::match_label(labels, "droite_ext"), 1);
  EXPECT_EQ(c3d::match_label(labels, "other:gauche_ext"), 0);
  EXPECT_EQ(c3d::match_label(labels, "rft1"), 2);
  EXPECT_EQ(c3d::match_label(labels, "missing"), -1);
  EXPECT_EQ(c3d::match_label({"a:X", "b:X"}, "X"), -1);  // ambiguous
}

// A smooth synthetic take: marker m at frame f = (m + sin(f/10), 2m + cos(f/7), f/3), in mm.
Eigen::MatrixXd synthetic_positions(int frames, int markers) {
  Eigen::MatrixXd x(frames, 3 * markers);
  for (int f = 0; f < frames; ++f) {
    for (int m = 0; m < markers; ++m) {
      x(f, 3 * m) = 100.0 * m + 50.0 * std::sin(f / 10.0);
      x(f, 3 * m + 1) = 200.0 * m + 30.0 * std::cos(f / 7.0 + m);
      x(f, 3 * m + 2) = f / 3.0 + m;
    }
  }
  return x;
}

std::string write_synthetic(const testing::TempDir& dir, const std::string& name, const Eigen::MatrixXd& x,
                            double rate, const std::string& units = "mm") {
  std::vector<std::string> labels;
  for (Eigen::Index m = 0; m < x.cols() / 3; ++m) labels.push_back("subject:M" + std::to_string(m));
  const std::string path = dir.file(name);
  c3d::write_c3d(path, c3d::make_point_file(labels, x, rate, units));
  return path;
}

TEST(MarkerRepresentation, ColumnsAndRootRelativeValues) {
  testing::TempDir dir;
  const Eigen::MatrixXd x = synthetic_positions(40, 4);
  const std::string path = write_synthetic(dir, "take.c3d", x, 100.0);
  RepresentationOptions options;
  options.markers = {"M0", "M2", "subject:M3"};
  options.root_marker = "M2";
  const auto rep = make_marker_representation(path, options);
  EXPECT_EQ(rep->kind(), "markers");
  EXPECT_EQ(rep->formats(), std::vector<std::string>{"c3d"});
  EXPECT_EQ(rep->column_names(), (std::vector<std::string>{"root:x", "root:y", "root:z", "subject:M0:x",
                                                           "subject:M0:y", "subject:M0:z", "subject:M3:x",
                                                           "subject:M3:y", "subject:M3:z"}));
  const FrameMatrix frames = rep->load(path, 100.0);
  ASSERT_EQ(frames.rows(), 40);
  ASSERT_EQ(frames.cols(), rep->dim());
  for (int f = 0; f < 40; ++f) {
    for (int k = 0; k < 3; ++k) {
      EXPECT_NEAR(frames(f, k), x(f, 6 + k), 1e-4);
      EXPECT_NEAR(frames(f, 3 + k), x(f, k) - x(f, 6 + k), 1e-4);
      EXPECT_NEAR(frames(f, 6 + k), x(f, 9 + k) - x(f, 6 + k), 1e-4);
    }
  }
}

TEST(MarkerRepresentation, CentroidRootAndResampling) {
  testing::TempDir dir;
  const Eigen::MatrixXd x = synthetic_positions(41, 3);
  const std::string path = write_synthetic(dir, "take.c3d", x, 100.0);
  const auto rep = make_marker_representation(path, {});
  EXPECT_EQ(rep->dim(), 3 + 9);
  const FrameMatrix at100 = rep->load(path, 100.0);
  const FrameMatrix at50 = rep->load(path, 50.0);
  const FrameMatrix at200 = rep->load(path, 200.0);
  ASSERT_EQ(at50.rows(), 21);
  ASSERT_EQ(at200.rows(), 81);
  for (int f = 0; f < 41; ++f) {
    const Eigen::Vector3d centroid = (x.block<1, 3>(f, 0) + x.block<1, 3>(f, 3) + x.block<1, 3>(f, 6)).transpose() / 3.0;
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(at100(f, k), centroid[k], 1e-3);
    // Positions relative to the centroid sum to zero.
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(at100(f, 3 + k) + at100(f, 6 + k) + at100(f, 9 + k), 0.0, 1e-3);
    EXPECT_TRUE(at200.row(2 * f).isApprox(at100.row(f), 1e-6));
    if (f % 2 == 0) {
      EXPECT_TRUE(at50.row(f / 2).isApprox(at100.row(f), 1e-6));
    }
    if (f < 40) {
      EXPECT_TRUE(at200.row(2 * f + 1).isApprox(0.5f * (at100.row(f) + at100.row(f + 1)), 1e-5));
    }
  }
}

TEST(MarkerRepresentation, InvalidSamplesAreInterpolatedAndNeverValidIsAnError) {
  testing::TempDir dir;
  Eigen::MatrixXd x = synthetic_positions(20, 2);
  const Eigen::MatrixXd truth = x;
  x.block(5, 3, 3, 3).setConstant(kNaN);  // M1 invalid in frames 5-7
  const std::string path = write_synthetic(dir, "gappy.c3d", x, 50.0);
  RepresentationOptions options;
  options.root_marker = "M0";
  const auto rep = make_marker_representation(path, options);
  const FrameMatrix frames = rep->load(path, 50.0);
  ASSERT_TRUE(frames.allFinite());
  for (int f = 5; f <= 7; ++f) {
    const double w = (f - 4) / 4.0;
    for (int k = 0; k < 3; ++k) {
      const double filled = (1 - w) * truth(4, 3 + k) + w * truth(8, 3 + k);
      EXPECT_NEAR(frames(f, 3 + k), filled - truth(f, k), 1e-3);
    }
  }
  x.middleCols(3, 3).setConstant(kNaN);
  const std::string dead = write_synthetic(dir, "dead.c3d", x, 50.0);
  try {
    rep->load(dead, 50.0);
    FAIL() << "expected DataError";
  } catch (const DataError& e) {
    EXPECT_NE(std::string(e.what()).find("subject:M1"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("dead.c3d"), std::string::npos) << e.what();
  }
}

TEST(MarkerRepresentation, SaveLoadRoundTripForEveryRootMode) {
  testing::TempDir dir;
  const Eigen::MatrixXd x = synthetic_positions(30, 3);
  const std::string path = write_synthetic(dir, "take.c3d", x, 60.0);
  for (const char* mode : {"absolute", "velocity", "none"}) {
    for (const char* root : {"", "M1"}) {
      RepresentationOptions options;
      options.root_position = mode;
      options.root_marker = root;
      const auto rep = make_marker_representation(path, options);
      const FrameMatrix frames = rep->load(path, 30.0);
      const std::string out = dir.file(std::string("out-") + mode + root + ".c3d");
      rep->save(frames, 30.0, out, "c3d");
      const c3d::File written = c3d::read_c3d(out);
      EXPECT_DOUBLE_EQ(written.point_rate, 30.0);
      EXPECT_EQ(written.num_frames(), frames.rows());
      EXPECT_EQ(written.point_units, "mm");
      const FrameMatrix again = rep->load(out, 30.0);
      ASSERT_EQ(again.rows(), frames.rows());
      EXPECT_LT((again - frames).cwiseAbs().maxCoeff(), 1e-3) << mode << " root '" << root << "'";
      if (std::string(mode) == "absolute") {
        // The markers land where they were.
        for (int k = 0; k < 3; ++k) EXPECT_NEAR(written.points.position(3, 2)[k], x(6, 6 + k), 1e-3);
      }
    }
  }
}

TEST(MarkerRepresentation, UnitsAreConvertedToTheReference) {
  testing::TempDir dir;
  const Eigen::MatrixXd x = synthetic_positions(10, 2);
  const std::string mm = write_synthetic(dir, "mm.c3d", x, 50.0, "mm");
  const std::string m = write_synthetic(dir, "m.c3d", x / 1000.0, 50.0, "m");
  const auto rep = make_marker_representation(mm, {});
  EXPECT_LT((rep->load(m, 50.0) - rep->load(mm, 50.0)).cwiseAbs().maxCoeff(), 1e-3);
  const std::string odd = write_synthetic(dir, "odd.c3d", x, 50.0, "furlong");
  EXPECT_THROW(rep->load(odd, 50.0), DataError);
}

TEST(MarkerRepresentation, ConfigErrors) {
  testing::TempDir dir;
  const std::string path = write_synthetic(dir, "take.c3d", synthetic_positions(10, 2), 50.0);
  auto message_of = [&](const RepresentationOptions& options) -> std::string {
    try {
      make_marker_representation(path, options);
    } catch (const ConfigError& e) {
      return e.what();
    }
    return "";
  };
  RepresentationOptions o;
  o.markers = {"M0", "nope"};
  EXPECT_NE(message_of(o).find("motion.markers: 'nope'"), std::string::npos);
  o = {};
  o.markers = {"M0", "subject:M0"};
  EXPECT_NE(message_of(o).find("selected twice"), std::string::npos);
  o = {};
  o.root_marker = "nope";
  EXPECT_NE(message_of(o).find("motion.root_marker"), std::string::npos);
  o = {};
  o.root_position = "sideways";
  EXPECT_NE(message_of(o).find("motion.root_position"), std::string::npos);

  const auto rep = make_marker_representation(path, {});
  const FrameMatrix frames = rep->load(path, 50.0);
  EXPECT_THROW(rep->save(frames, 50.0, dir.file("x.bvh"), "bvh"), ConfigError);
  EXPECT_THROW(rep->save(frames.leftCols(2), 50.0, dir.file("x.c3d"), "c3d"), DataError);
  EXPECT_THROW(rep->load(path, 0.0), ConfigError);
  // A take without one of the reference's markers.
  const std::string other = write_synthetic(dir, "one.c3d", synthetic_positions(10, 1), 50.0);
  EXPECT_THROW(rep->load(other, 50.0), DataError);
}

TEST(MarkerRepresentation, JsonRoundTrip) {
  testing::TempDir dir;
  const std::string path = write_synthetic(dir, "take.c3d", synthetic_positions(25, 3), 50.0);
  RepresentationOptions options;
  options.markers = {"M2", "M0"};
  options.root_marker = "M1";
  options.root_position = "velocity";
  const auto rep = make_marker_representation(path, options);
  const nlohmann::json j = rep->to_json();
  EXPECT_EQ(j["kind"], "markers");
  const auto back = marker_representation_from_json(nlohmann::json::parse(j.dump()));
  EXPECT_EQ(back->to_json(), j);
  EXPECT_EQ(back->column_names(), rep->column_names());
  EXPECT_EQ(back->load(path, 40.0), rep->load(path, 40.0));

  nlohmann::json broken = j;
  broken.erase("markers");
  EXPECT_THROW(marker_representation_from_json(broken), DataError);
  broken = j;
  broken["root_position"] = "up";
  EXPECT_THROW(marker_representation_from_json(broken), DataError);
  broken = j;
  broken["markers"] = {1, 2};
  EXPECT_THROW(marker_representation_from_json(broken), DataError);
  EXPECT_THROW(marker_representation_from_json(nlohmann::json::array()), DataError);
}

TEST(MarkerRepresentation, Eb015piRootRelativeToRFT1) {
  GESTUREGRU_REALDATA_FILE(path, "c3d/Eb015pi.c3d");
  RepresentationOptions options;
  options.markers = {"RFT1", "LFT1", "RTH4"};
  options.root_marker = "RFT1";
  const auto rep = make_marker_representation(path, options);
  ASSERT_EQ(rep->dim(), 9);
  const FrameMatrix frames = rep->load(path, 50.0);
  ASSERT_EQ(frames.rows(), 450);
  // OpenMA's values: RFT1 frame 0 (248.5833, 226.8333, 37.4167); RTH4 frame 16 (285, 222.4166, 564.4166).
  EXPECT_NEAR(frames(0, 0), 248.5833, 1e-3);
  EXPECT_NEAR(frames(0, 1), 226.8333, 1e-3);
  EXPECT_NEAR(frames(0, 2), 37.4167, 1e-3);
  const c3d::File file = c3d::read_c3d(path);
  for (int k = 0; k < 3; ++k) {
    EXPECT_NEAR(frames(16, 6 + k), file.points.position(16, 17)[k] - file.points.position(16, 0)[k], 1e-3);
  }
  const FrameMatrix at120 = rep->load(path, 120.0);
  EXPECT_EQ(at120.rows(), 1 + static_cast<int>(std::floor(449 * 120.0 / 50.0 + 1e-9)));
  EXPECT_TRUE(at120.allFinite());
}

TEST(MarkerRepresentation, ViconAllMarkersWithGaps) {
  GESTUREGRU_REALDATA_FILE(path, "c3d/Vicon.c3d");
  const auto rep = make_marker_representation(path, {});
  EXPECT_EQ(rep->dim(), 3 + 51 * 3);
  EXPECT_EQ(rep->column_names()[3], c3d::read_c3d(path).point_labels[0] + ":x");
  const FrameMatrix frames = rep->load(path, 50.0);
  EXPECT_EQ(frames.rows(), 290);  // 580 frames at 100 Hz span 5.79 s
  EXPECT_TRUE(frames.allFinite());  // 305 invalid samples filled
  RepresentationOptions by_short_name;
  by_short_name.markers = {"gauche_ext"};
  EXPECT_EQ(make_marker_representation(path, by_short_name)->column_names()[3], "boite:gauche_ext:x");
}

}  // namespace
}  // namespace gesturegru::motion
