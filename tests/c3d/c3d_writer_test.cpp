// read -> write -> read round trips (the writer produces Intel float files).
#include <gtest/gtest.h>

#include <cmath>

#include "common/test_util.h"
#include "gesturegru/motion/c3d.h"
#include "gesturegru/util/atomic_file.h"
#include "gesturegru/util/error.h"

namespace gesturegru::motion::c3d {
namespace {

// Positions equal where valid, NaN together where not; `tolerance` 0 asks for exact equality.
void expect_same_points(const PointData& a, const PointData& b, double tolerance) {
  ASSERT_EQ(a.num_frames(), b.num_frames());
  ASSERT_EQ(a.num_points(), b.num_points());
  for (int f = 0; f < a.num_frames(); ++f) {
    for (int p = 0; p < a.num_points(); ++p) {
      ASSERT_EQ(a.valid(f, p), b.valid(f, p)) << "frame " << f << " point " << p;
      if (!a.valid(f, p)) {
        EXPECT_TRUE(b.position(f, p).array().isNaN().all());
        continue;
      }
      for (int k = 0; k < 3; ++k) {
        const double x = a.position(f, p)[k];
        const double y = b.position(f, p)[k];
        if (tolerance == 0.0) {
          ASSERT_EQ(x, y) << "frame " << f << " point " << p << " axis " << k;
        } else {
          ASSERT_NEAR(x, y, tolerance * std::max(1.0, std::abs(x))) << "frame " << f << " point " << p;
        }
      }
      ASSERT_NEAR(a.residuals(f, p), b.residuals(f, p), 1e-9);
      ASSERT_EQ(a.camera_masks(f, p), b.camera_masks(f, p));
    }
  }
}

File round_trip(const File& f) { return parse_c3d(format_c3d(f), "written.c3d"); }

TEST(C3dWriter, SyntheticFileWithManyLabelsAnalogsAndEvents) {
  constexpr int kPoints = 300;  // more than 255: LABELS and LABELS2
  constexpr int kFrames = 7;
  std::vector<std::string> labels;
  for (int p = 0; p < kPoints; ++p) labels.push_back("M" + std::to_string(p));
  Eigen::MatrixXd positions(kFrames, 3 * kPoints);
  for (int f = 0; f < kFrames; ++f) {
    for (int c = 0; c < 3 * kPoints; ++c) positions(f, c) = 0.25 * c - 0.125 * f;
  }
  positions.block<1, 3>(3, 3 * 17).setConstant(std::nan(""));
  File file = make_point_file(labels, positions, 120.0, "m");
  file.point_descriptions[0] = "first";
  file.point_descriptions[280] = "in DESCRIPTIONS2";
  file.first_frame = 11;
  file.point_scale = -0.5;
  file.points.residuals(2, 5) = 3.5;  // 7 steps of 0.5
  file.points.camera_masks(2, 5) = 0x81;
  file.analog_rate = 360.0;
  file.analog_labels = {"FX", "FY"};
  file.analog_descriptions = {"force x", "force y"};
  file.analog_units = {"N", "N"};
  file.analogs.samples_per_frame = 3;
  file.analogs.scales = {0.5, -2.0};
  file.analogs.offsets = {10.0, -3.0};
  file.analogs.gen_scale = 2.0;
  file.analogs.values.resize(3 * kFrames, 2);
  for (int r = 0; r < 3 * kFrames; ++r) {
    file.analogs.values(r, 0) = (r - 10.0) * 0.5 * 2.0;
    file.analogs.values(r, 1) = (2 * r + 3.0) * -2.0 * 2.0;
  }
  file.header.events = {{"HS", 0.025f, true}, {"TO", 0.05f, false}};

  testing::TempDir dir;
  const std::string path = dir.file("synthetic.c3d");
  write_c3d(path, file);
  const File back = read_c3d(path);
  EXPECT_EQ(back.processor, Processor::kIntel);
  EXPECT_EQ(back.point_labels, labels);
  const Parameter* labels2 = back.parameters.find("POINT", "LABELS2");
  ASSERT_NE(labels2, nullptr);
  EXPECT_EQ(labels2->strings().size(), 45u);
  EXPECT_EQ(back.parameters.find("POINT", "LABELS")->strings().size(), 255u);
  EXPECT_EQ(back.point_descriptions, file.point_descriptions);
  ASSERT_NE(back.parameters.find("POINT", "DESCRIPTIONS2"), nullptr);
  EXPECT_EQ(back.parameters.find("POINT", "DESCRIPTIONS2")->strings().at(280 - 255), "in DESCRIPTIONS2");
  EXPECT_EQ(back.first_frame, 11);
  EXPECT_EQ(back.header.first_frame, 11);
  EXPECT_EQ(back.header.last_frame, 17);
  EXPECT_DOUBLE_EQ(back.point_rate, 120.0);
  EXPECT_DOUBLE_EQ(back.point_scale, -0.5);
  EXPECT_EQ(back.point_units, "m");
  expect_same_points(file.points, back.points, 0.0);
  EXPECT_FALSE(back.points.valid(3, 17));
  EXPECT_DOUBLE_EQ(back.points.residuals(2, 5), 3.5);
  EXPECT_EQ(back.points.camera_masks(2, 5), 0x81);
  EXPECT_DOUBLE_EQ(back.analog_rate, 360.0);
  EXPECT_EQ(back.analog_labels, file.analog_labels);
  EXPECT_EQ(back.analog_descriptions, file.analog_descriptions);
  EXPECT_EQ(back.analog_units, file.analog_units);
  EXPECT_EQ(back.analogs.samples_per_frame, 3);
  EXPECT_EQ(back.analogs.values, file.analogs.values);
  EXPECT_EQ(back.analogs.scales, file.analogs.scales);
  EXPECT_EQ(back.analogs.offsets, file.analogs.offsets);
  ASSERT_EQ(back.events.size(), 2u);
  EXPECT_EQ(back.events[1].label, "TO");
  EXPECT_FLOAT_EQ(static_cast<float>(back.events[1].time), 0.05f);
  EXPECT_FALSE(back.events[1].displayed);
  EXPECT_EQ(back.parameters.find("POINT", "FRAMES")->ints(), std::vector<int>{kFrames});
  EXPECT_EQ(back.parameters.find("POINT", "DATA_START")->ints(), std::vector<int>{back.header.data_block});

  // Written twice, identical bytes: nothing depends on uninitialised state.
  EXPECT_EQ(format_c3d(back), format_c3d(round_trip(back)));
}

// More frames than the header's 16-bit last frame: the Vicon convention (header 65535, the range
// in TRIAL:ACTUAL_START_FIELD / ACTUAL_END_FIELD, POINT:FRAMES as a float).
TEST(C3dWriter, LongTakeUsesTrialFields) {
  constexpr int kFrames = 70000;
  Eigen::MatrixXd positions(kFrames, 3);
  for (int f = 0; f < kFrames; ++f) positions.row(f) << f, -f, 0.5 * f;
  File file = make_point_file({"P"}, positions, 1000.0);
  const File back = round_trip(file);
  EXPECT_EQ(back.header.last_frame, 65535);
  EXPECT_EQ(back.parameters.find("TRIAL", "ACTUAL_END_FIELD")->ints(), (std::vector<int>{70000 - 65536, 1}));
  EXPECT_EQ(back.parameters.find("POINT", "FRAMES")->type, ParameterType::kFloat);
  ASSERT_EQ(back.num_frames(), kFrames);
  EXPECT_EQ(back.points.position(kFrames - 1, 0), positions.row(kFrames - 1).transpose());
}

TEST(C3dWriter, RejectsInconsistentFiles) {
  File file = make_point_file({"A"}, Eigen::MatrixXd::Zero(2, 3), 50.0);
  file.point_labels.push_back("extra");
  EXPECT_THROW(format_c3d(file), DataError);
  file.point_labels.pop_back();
  file.point_rate = 0.0;
  EXPECT_THROW(format_c3d(file), DataError);
  EXPECT_THROW(make_point_file({"A", "B"}, Eigen::MatrixXd::Zero(2, 3), 50.0), DataError);
}

void expect_real_round_trip(const std::string& path, double position_tolerance) {
  ::testing::internal::CaptureStderr();
  const File original = read_c3d(path);
  ::testing::internal::GetCapturedStderr();
  ::testing::internal::CaptureStderr();
  const File back = round_trip(original);
  EXPECT_EQ(::testing::internal::GetCapturedStderr(), "");  // the written frame count is right
  EXPECT_EQ(back.processor, Processor::kIntel);
  EXPECT_LT(back.point_scale, 0.0);
  EXPECT_DOUBLE_EQ(std::abs(back.point_scale), static_cast<double>(std::abs(static_cast<float>(original.point_scale))));
  EXPECT_EQ(back.first_frame, original.first_frame);
  EXPECT_DOUBLE_EQ(back.point_rate, static_cast<double>(static_cast<float>(original.point_rate)));
  EXPECT_EQ(back.point_units, original.point_units);
  EXPECT_EQ(back.point_labels, original.point_labels);
  EXPECT_EQ(back.point_descriptions, original.point_descriptions);
  expect_same_points(original.points, back.points, position_tolerance);
  EXPECT_EQ(back.analog_labels, original.analog_labels);
  EXPECT_EQ(back.analog_descriptions, original.analog_descriptions);
  EXPECT_EQ(back.analog_units, original.analog_units);
  EXPECT_DOUBLE_EQ(back.analog_rate, original.analog_rate);
  ASSERT_EQ(back.analogs.num_samples(), original.analogs.num_samples());
  ASSERT_EQ(back.analogs.num_channels(), original.analogs.num_channels());
  for (Eigen::Index i = 0; i < original.analogs.values.size(); ++i) {
    const double a = original.analogs.values.data()[i];
    ASSERT_NEAR(back.analogs.values.data()[i], a, 1e-6 * std::max(1.0, std::abs(a))) << "analog value " << i;
  }
  ASSERT_EQ(back.events.size(), original.events.size());
  for (std::size_t e = 0; e < original.events.size(); ++e) {
    EXPECT_EQ(back.events[e].label, original.events[e].label);
    EXPECT_FLOAT_EQ(static_cast<float>(back.events[e].time), static_cast<float>(original.events[e].time));
  }
  // Groups the writer does not rewrite are carried over value for value.
  for (const Group& g : original.parameters.groups) {
    const Group* copy = back.parameters.find(g.name);
    ASSERT_NE(copy, nullptr) << g.name;
    if (same_name(g.name, "POINT") || same_name(g.name, "ANALOG")) continue;
    ASSERT_EQ(copy->parameters.size(), g.parameters.size()) << g.name;
    for (std::size_t i = 0; i < g.parameters.size(); ++i) {
      const Parameter& p = g.parameters[i];
      const Parameter& q = copy->parameters[i];
      EXPECT_EQ(q.name, p.name);
      EXPECT_EQ(q.type, p.type);
      EXPECT_EQ(q.dimensions, p.dimensions);
      EXPECT_EQ(q.chars, p.chars);
      EXPECT_EQ(q.numbers, p.numbers) << g.name << ":" << p.name;
      EXPECT_EQ(q.description, p.description);
      EXPECT_EQ(q.locked, p.locked);
    }
  }
}

TEST(C3dWriter, Eb015piRoundTrip) {
  GESTUREGRU_REALDATA_FILE(path, "c3d/Eb015pi.c3d");
  // Integer coordinates x scale are rounded to float on writing.
  expect_real_round_trip(path, 1e-7);
}

TEST(C3dWriter, Eb015vrRoundTrip) {
  GESTUREGRU_REALDATA_FILE(path, "c3d/Eb015vr.c3d");
  expect_real_round_trip(path, 0.0);
}

TEST(C3dWriter, Eb015srRoundTrip) {
  GESTUREGRU_REALDATA_FILE(path, "c3d/Eb015sr.c3d");
  expect_real_round_trip(path, 0.0);
}

TEST(C3dWriter, OptotrakRoundTripWritesTheTrueFrameCount) {
  GESTUREGRU_REALDATA_FILE(path, "c3d/Optotrak.c3d");
  expect_real_round_trip(path, 0.0);
  ::testing::internal::CaptureStderr();
  const File back = round_trip(read_c3d(path));
  ::testing::internal::GetCapturedStderr();
  EXPECT_EQ(back.header.last_frame, 29);
  EXPECT_EQ(back.parameters.find("POINT", "FRAMES")->ints(), std::vector<int>{29});
}

TEST(C3dWriter, ViconRoundTrip) {
  GESTUREGRU_REALDATA_FILE(path, "c3d/Vicon.c3d");
  expect_real_round_trip(path, 0.0);
}

}  // namespace
}  // namespace gesturegru::motion::c3d
