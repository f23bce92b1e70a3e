// Values that other projects' test suites (OpenMA, ezc3d, py-c3d) and an independent reader
// assert about five real C3D files; see /work/shared/realdata/MANIFEST.md, c3d section.
#include <gtest/gtest.h>

#include <algorithm>
#include <sstream>
#include <cmath>
#include <set>

#include "common/test_util.h"
#include "gesturegru/motion/c3d.h"

namespace gesturegru::motion::c3d {
namespace {

std::vector<std::string> group_names(const File& f) {
  std::vector<std::string> names;
  for (const auto& g : f.parameters.groups) names.push_back(g.name);
  std::sort(names.begin(), names.end());
  return names;
}

const Parameter& param(const File& f, const std::string& group, const std::string& name) {
  const Parameter* p = f.parameters.find(group, name);
  if (!p) throw std::runtime_error("missing parameter " + group + ":" + name);
  return *p;
}

// The Sample01 assertions of OpenMA's c3dhandlerTest_def.h (L34-84), run for every variant,
// plus the manifest's helper values.
void expect_sample01(const File& f, bool float_storage) {
  const Header& h = f.header;
  EXPECT_EQ(h.parameter_block, 2);
  EXPECT_EQ(h.data_block, 11);
  EXPECT_EQ(h.num_points, 26);
  EXPECT_EQ(h.analog_words_per_frame, 64);
  EXPECT_EQ(h.first_frame, 1);
  EXPECT_EQ(h.last_frame, 450);
  EXPECT_EQ(h.max_gap, 10);
  EXPECT_NEAR(h.scale, float_storage ? -0.0833333 : 0.0833333, 1e-7);
  EXPECT_FLOAT_EQ(h.frame_rate, 50.0f);
  EXPECT_EQ(h.four_char_key, 12345);

  ASSERT_EQ(h.events.size(), 3u);
  const char* labels[] = {"RIC", "RHS", "RTO"};
  const float times[] = {2.72f, 5.40f, 7.32f};
  for (int e = 0; e < 3; ++e) {
    EXPECT_EQ(h.events[e].label, labels[e]);
    EXPECT_NEAR(h.events[e].time, times[e], 1e-5);
    EXPECT_TRUE(h.events[e].displayed);
    ASSERT_EQ(f.events.size(), 3u);
    EXPECT_EQ(f.events[e].label, labels[e]);
    EXPECT_NEAR(f.events[e].time, times[e], 1e-5);
  }

  EXPECT_EQ(group_names(f), (std::vector<std::string>{"ANALOG", "FORCE_PLATFORM", "FPLOC", "POINT", "SUBJECT"}));
  EXPECT_EQ(param(f, "POINT", "USED").ints(), std::vector<int>{26});
  EXPECT_EQ(param(f, "POINT", "FRAMES").ints(), std::vector<int>{450});
  EXPECT_DOUBLE_EQ(param(f, "POINT", "RATE").numbers.at(0), 50.0);
  EXPECT_EQ(param(f, "POINT", "UNITS").string(), "mm");
  EXPECT_EQ(f.point_units, "mm");
  EXPECT_DOUBLE_EQ(f.point_rate, 50.0);
  // AMASS writes 48 labels for 26 used points; only the first 26 are the points'.
  EXPECT_EQ(param(f, "POINT", "LABELS").strings().size(), 48u);
  ASSERT_EQ(f.point_labels.size(), 26u);
  EXPECT_EQ(std::vector<std::string>(f.point_labels.begin(), f.point_labels.begin() + 6),
            (std::vector<std::string>{"RFT1", "RFT2", "RFT3", "LFT1", "LFT2", "LFT3"}));
  EXPECT_EQ(f.point_descriptions.at(0), "DIST/LAT FOOT");

  EXPECT_EQ(param(f, "ANALOG", "USED").ints(), std::vector<int>{16});
  EXPECT_DOUBLE_EQ(param(f, "ANALOG", "RATE").numbers.at(0), 200.0);
  EXPECT_DOUBLE_EQ(f.analog_rate, 200.0);
  EXPECT_DOUBLE_EQ(f.analogs.gen_scale, 0.5);
  ASSERT_EQ(f.analogs.offsets.size(), 16u);
  EXPECT_DOUBLE_EQ(f.analogs.offsets[0], 2048.0);
  EXPECT_NEAR(f.analogs.scales[0], -0.86, 1e-6);
  EXPECT_NEAR(f.analogs.scales[1], -0.884, 1e-6);
  EXPECT_NEAR(f.analogs.scales[2], -1.488, 1e-6);
  EXPECT_EQ(param(f, "ANALOG", "LABELS").strings().size(), 32u);
  ASSERT_EQ(f.analog_labels.size(), 16u);
  EXPECT_EQ(std::vector<std::string>(f.analog_labels.begin(), f.analog_labels.begin() + 4),
            (std::vector<std::string>{"FX1", "FY1", "FZ1", "MX1"}));
  EXPECT_EQ(f.analog_labels[15], "CH16");
  EXPECT_EQ(f.analog_descriptions[2], "FORCE Z-COMP 1");
  EXPECT_EQ(param(f, "FORCE_PLATFORM", "TYPE").ints(), (std::vector<int>{2, 2}));
  EXPECT_EQ(param(f, "FORCE_PLATFORM", "ZERO").ints(), (std::vector<int>{1, 10}));

  // Data.
  ASSERT_EQ(f.num_frames(), 450);
  ASSERT_EQ(f.num_points(), 26);
  ASSERT_EQ(f.analogs.num_channels(), 16);
  EXPECT_EQ(f.analogs.samples_per_frame, 4);
  EXPECT_EQ(f.analogs.num_samples(), 450 * 4);
  const int rft1 = f.find_point("RFT1");
  ASSERT_EQ(rft1, 0);
  EXPECT_NEAR(f.points.position(8, rft1).x(), 250.4166, 1e-4);
  EXPECT_NEAR(f.points.residuals(0, rft1), 1.3333, 1e-4);
  EXPECT_NEAR(f.points.residuals(20, 14), 1.91667, 1e-4);
  EXPECT_EQ(f.point_labels[17], "RTH4");
  EXPECT_NEAR(f.points.position(16, 17).x(), 285.0, 1e-4);
  EXPECT_NEAR(f.points.position(16, 17).y(), 222.4166, 1e-4);
  EXPECT_NEAR(f.points.position(16, 17).z(), 564.4166, 1e-4);
  EXPECT_NEAR(f.points.position(0, rft1).x(), 248.5833, 1e-4);
  EXPECT_NEAR(f.points.position(0, rft1).y(), 226.8333, 1e-4);
  EXPECT_NEAR(f.points.position(0, rft1).z(), 37.4167, 1e-4);
  // (raw - offset) * scale * gen_scale with raw 2110 and 2108.
  EXPECT_NEAR(f.analogs.values(0, 0), -26.6599, 1e-3);
  EXPECT_NEAR(f.analogs.values(1, 0), -25.8, 1e-3);
  EXPECT_NEAR(f.analogs.values(0, 0), (2110 - 2048) * f.analogs.scales[0] * 0.5, 1e-9);
  EXPECT_NEAR(f.analogs.values(1, 0), (2108 - 2048) * f.analogs.scales[0] * 0.5, 1e-9);
  // OpenMA's soft-reset samples {0, 9} are FORCE_PLATFORM:ZERO made 0-based.
  std::vector<int> zero = param(f, "FORCE_PLATFORM", "ZERO").ints();
  for (int& z : zero) z -= 1;
  EXPECT_EQ(zero, (std::vector<int>{0, 9}));
  EXPECT_EQ(param(f, "FORCE_PLATFORM", "TYPE").ints().size(), 2u);  // 2 force plates
}

TEST(C3dRealData, Eb015piIntelInteger) {
  GESTUREGRU_REALDATA_FILE(path, "c3d/Eb015pi.c3d");
  const File f = read_c3d(path);
  EXPECT_EQ(f.processor, Processor::kIntel);
  EXPECT_GT(f.point_scale, 0.0);
  expect_sample01(f, false);
}

TEST(C3dRealData, Eb015vrDecFloat) {
  GESTUREGRU_REALDATA_FILE(path, "c3d/Eb015vr.c3d");
  const File f = read_c3d(path);
  EXPECT_EQ(f.processor, Processor::kDec);
  EXPECT_LT(f.point_scale, 0.0);
  expect_sample01(f, true);
}

TEST(C3dRealData, Eb015srMipsFloat) {
  GESTUREGRU_REALDATA_FILE(path, "c3d/Eb015sr.c3d");
  const File f = read_c3d(path);
  EXPECT_EQ(f.processor, Processor::kMips);
  EXPECT_LT(f.point_scale, 0.0);
  expect_sample01(f, true);
}

// py-c3d test_proc_format.py and ezc3d L2351-2368: all variants hold the same data. Integer
// storage keeps multiples of the scale 0.0833333 (a float), float storage the decoded values;
// they agree to the float rounding of those multiples (coordinates below 1000 mm, so a few
// float ulps ~ 1e-4).
TEST(C3dRealData, Sample01VariantsHoldTheSameData) {
  GESTUREGRU_REALDATA_FILE(pi_path, "c3d/Eb015pi.c3d");
  GESTUREGRU_REALDATA_FILE(vr_path, "c3d/Eb015vr.c3d");
  GESTUREGRU_REALDATA_FILE(sr_path, "c3d/Eb015sr.c3d");
  const File pi = read_c3d(pi_path);
  const File vr = read_c3d(vr_path);
  const File sr = read_c3d(sr_path);
  for (const File* other : {&vr, &sr}) {
    ASSERT_EQ(other->num_frames(), pi.num_frames());
    ASSERT_EQ(other->num_points(), pi.num_points());
    EXPECT_EQ(other->point_labels, pi.point_labels);
    EXPECT_EQ(other->analog_labels, pi.analog_labels);
    double max_position_diff = 0.0;
    for (int fr = 0; fr < pi.num_frames(); ++fr) {
      for (int p = 0; p < pi.num_points(); ++p) {
        ASSERT_EQ(other->points.valid(fr, p), pi.points.valid(fr, p)) << "frame " << fr << " point " << p;
        if (!pi.points.valid(fr, p)) continue;
        max_position_diff = std::max(max_position_diff, (other->points.position(fr, p) - pi.points.position(fr, p)).cwiseAbs().maxCoeff());
        EXPECT_NEAR(other->points.residuals(fr, p), pi.points.residuals(fr, p), 1e-6);
        EXPECT_EQ(other->points.camera_masks(fr, p), pi.points.camera_masks(fr, p));
      }
    }
    EXPECT_LT(max_position_diff, 2e-4);
    EXPECT_LT((other->analogs.values - pi.analogs.values).cwiseAbs().maxCoeff(), 1e-4);
  }
  // DEC and MIPS float files must agree exactly: same floats, different encodings.
  EXPECT_EQ(vr.points.residuals, sr.points.residuals);
  EXPECT_TRUE(((vr.points.positions.array() == sr.points.positions.array()) ||
               (vr.points.positions.array().isNaN() && sr.points.positions.array().isNaN())).all());
  EXPECT_EQ(vr.analogs.values, sr.analogs.values);
}

TEST(C3dRealData, OptotrakFrameCountIsCappedToTheFramesPresent) {
  GESTUREGRU_REALDATA_FILE(path, "c3d/Optotrak.c3d");
  std::ostringstream log;
  const File f = read_c3d(path, log);
  const std::string warning = log.str();
  EXPECT_NE(warning.find("1149"), std::string::npos) << warning;
  EXPECT_NE(warning.find("holds only 29"), std::string::npos) << warning;

  EXPECT_EQ(f.processor, Processor::kIntel);
  EXPECT_EQ(f.header.num_points, 54);
  EXPECT_EQ(f.header.analog_words_per_frame, 0);
  EXPECT_EQ(f.header.first_frame, 1);
  EXPECT_EQ(f.header.last_frame, 1149);
  EXPECT_EQ(f.header.data_block, 8);
  EXPECT_EQ(f.header.four_char_key, 12345);
  EXPECT_NEAR(f.header.scale, -7.8661418, 1e-6);
  EXPECT_FLOAT_EQ(f.header.frame_rate, 30.0f);
  EXPECT_EQ(param(f, "POINT", "FRAMES").ints(), std::vector<int>{1149});  // as stored
  EXPECT_EQ(f.num_frames(), 29);
  EXPECT_EQ(f.analogs.num_channels(), 0);
  EXPECT_EQ(group_names(f), (std::vector<std::string>{"ANALOG", "FORCE_PLATFORM", "POINT"}));
  EXPECT_TRUE(f.parameters.find("ANALOG")->parameters.empty());
  ASSERT_EQ(f.parameters.find("FORCE_PLATFORM")->parameters.size(), 1u);
  EXPECT_EQ(f.parameters.find("FORCE_PLATFORM")->parameters[0].name, "USED");
  const auto units = param(f, "POINT", "UNITS").strings();
  EXPECT_EQ(units.size(), 54u);
  EXPECT_TRUE(std::all_of(units.begin(), units.end(), [](const std::string& u) { return u == "mm"; }));
  EXPECT_EQ(f.point_units, "mm");
  ASSERT_EQ(f.point_labels.size(), 54u);
  for (int p = 0; p < 54; ++p) EXPECT_EQ(f.point_labels[p], "Marker_" + std::to_string(p + 1));

  EXPECT_DOUBLE_EQ(f.points.position(0, 0).x(), 326.3137512207031);
  EXPECT_DOUBLE_EQ(f.points.position(0, 0).y(), 328.6311340332031);
  EXPECT_DOUBLE_EQ(f.points.position(0, 0).z(), -366.1706237792969);
  for (int p = 51; p < 54; ++p) {
    EXPECT_FALSE(f.points.valid(0, p));
    EXPECT_TRUE(std::isnan(f.points.position(0, p).x()));
  }
  int invalid = 0;
  double sum = 0.0;
  bool found_residual_byte_127_mask_1 = false;
  const double step = std::abs(f.point_scale);
  for (int fr = 0; fr < f.num_frames(); ++fr) {
    for (int p = 0; p < f.num_points(); ++p) {
      if (!f.points.valid(fr, p)) {
        ++invalid;
        continue;
      }
      sum += f.points.position(fr, p).sum();
      const double r = f.points.residuals(fr, p) / step;
      EXPECT_NEAR(r, std::round(r), 1e-9);  // a residual byte times |scale|
      if (std::lround(r) == 127 && f.points.camera_masks(fr, p) == 1) found_residual_byte_127_mask_1 = true;
    }
  }
  EXPECT_EQ(invalid, 59);
  EXPECT_NEAR(sum, 415916.3024228811, 1e-6);
  EXPECT_TRUE(found_residual_byte_127_mask_1);  // the raw float 383.0 = 0x17F
  EXPECT_TRUE(f.events.empty());
}

TEST(C3dRealData, ViconNexus) {
  GESTUREGRU_REALDATA_FILE(path, "c3d/Vicon.c3d");
  const File f = read_c3d(path);
  EXPECT_EQ(f.processor, Processor::kIntel);
  EXPECT_EQ(f.header.num_points, 51);
  EXPECT_EQ(f.header.max_gap, 0);
  EXPECT_NEAR(f.header.scale, -0.01, 1e-9);
  EXPECT_FLOAT_EQ(f.header.frame_rate, 100.0f);
  EXPECT_EQ(f.header.analog_words_per_frame, 760);
  EXPECT_EQ(f.header.data_block, 29);
  EXPECT_EQ(f.header.four_char_key, 12345);
  EXPECT_EQ(f.header.first_frame, 1);
  EXPECT_EQ(f.header.last_frame, 580);
  EXPECT_TRUE(f.header.events.empty());
  EXPECT_TRUE(f.events.empty());
  EXPECT_EQ(f.num_frames(), 580);
  EXPECT_EQ(f.analogs.samples_per_frame, 20);
  EXPECT_EQ(f.analogs.num_channels(), 38);
  EXPECT_EQ(group_names(f), (std::vector<std::string>{"ANALOG", "ANALYSIS", "EVENT", "EVENT_CONTEXT",
                                                      "FORCE_PLATFORM", "MANUFACTURER", "POINT", "SUBJECTS",
                                                      "TRIAL"}));
  EXPECT_EQ(param(f, "POINT", "FRAMES").ints(), std::vector<int>{580});
  EXPECT_EQ(param(f, "ANALOG", "USED").ints(), std::vector<int>{38});
  EXPECT_DOUBLE_EQ(f.analog_rate, 2000.0);
  EXPECT_DOUBLE_EQ(f.analogs.gen_scale, 1.0);
  for (int c = 0; c < 38; ++c) {
    EXPECT_DOUBLE_EQ(f.analogs.scales[c], 1.0);
    EXPECT_DOUBLE_EQ(f.analogs.offsets[c], 0.0);
    EXPECT_EQ(f.analog_units[c], "V");
  }
  EXPECT_EQ(f.analog_labels.front(), "Voltage.1");
  EXPECT_EQ(f.analog_labels.back(), "Sensor 9.IM EMG9");
  EXPECT_EQ(param(f, "MANUFACTURER", "COMPANY").string(), "Vicon");
  EXPECT_EQ(param(f, "MANUFACTURER", "SOFTWARE").string(), "Vicon Nexus");
  EXPECT_EQ(param(f, "MANUFACTURER", "VERSION_LABEL").string(), "2.4.0.91647h");
  // Nexus prefixes labels with the subject name.
  EXPECT_NE(f.find_point("boite:gauche_ext"), -1);

  EXPECT_DOUBLE_EQ(f.points.position(0, 0).x(), 44.16278839111328);
  EXPECT_DOUBLE_EQ(f.points.position(0, 0).y(), -276.8619384765625);
  EXPECT_DOUBLE_EQ(f.points.position(0, 0).z(), 675.6968383789062);
  EXPECT_DOUBLE_EQ(f.points.residuals(0, 0), 0.0);
  EXPECT_DOUBLE_EQ(f.points.position(579, 50).x(), 623.7515258789062);
  EXPECT_DOUBLE_EQ(f.points.position(579, 50).y(), 610.8447265625);
  EXPECT_DOUBLE_EQ(f.points.position(579, 50).z(), 99.682586669921875);

  int invalid = 0;
  int first_invalid_frame = -1, first_invalid_point = -1;
  double sum = 0.0;
  for (int fr = 0; fr < f.num_frames(); ++fr) {
    for (int p = 0; p < f.num_points(); ++p) {
      if (!f.points.valid(fr, p)) {
        EXPECT_TRUE(f.points.position(fr, p).array().isNaN().all());
        if (invalid++ == 0) {
          first_invalid_frame = fr;
          first_invalid_point = p;
        }
        continue;
      }
      sum += f.points.position(fr, p).sum();
    }
  }
  EXPECT_EQ(invalid, 305);
  EXPECT_EQ(first_invalid_frame, 118);
  EXPECT_EQ(first_invalid_point, 48);
  // ezc3d asserts this with EXPECT_FLOAT_EQ; summed in double it holds to 1e-6 here.
  EXPECT_NEAR(sum, 42506014.918278672, 1e-6);
}

}  // namespace
}  // namespace gesturegru::motion::c3d
