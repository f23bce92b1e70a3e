// BVH reader/writer: the values other projects and the manifest's helper reader assert about the
// real files, round trips, and errors with line numbers on broken inputs built here.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <random>
#include <sstream>

#include "common/test_util.h"
#include "gesturegru/motion/bvh.h"
#include "gesturegru/motion/rotation.h"
#include "gesturegru/util/atomic_file.h"
#include "gesturegru/util/error.h"

namespace gesturegru::motion {
namespace {

using gesturegru::testing::TempDir;

double value(const BvhMotion& m, int frame, const std::string& joint, Channel ch) {
  const int j = m.skeleton.find(joint);
  EXPECT_GE(j, 0) << joint;
  if (j < 0) return NAN;
  const Joint& jt = m.skeleton.joints[j];
  for (size_t k = 0; k < jt.channels.size(); ++k) {
    if (jt.channels[k] == ch) return m.frames(frame, jt.first_channel + static_cast<int>(k));
  }
  ADD_FAILURE() << joint << " has no channel " << channel_name(ch);
  return NAN;
}

Eigen::Vector3d expmap_of(const BvhMotion& m, int frame, const std::string& joint) {
  const Joint& jt = m.skeleton.joints[m.skeleton.find(joint)];
  const JointChannelLayout l = JointChannelLayout::of_joint(jt);
  double a[3];
  for (int i = 0; i < l.order.size; ++i) a[i] = deg2rad(m.frames(frame, jt.first_channel + l.rotation_column[i]));
  return matrix_to_expmap(euler_to_matrix(l.order, a));
}

void expect_vec(const Eigen::Vector3d& got, double x, double y, double z, double tol) {
  EXPECT_NEAR(got.x(), x, tol);
  EXPECT_NEAR(got.y(), y, tol);
  EXPECT_NEAR(got.z(), z, tol);
}

void expect_same_motion(const BvhMotion& a, const BvhMotion& b) {
  ASSERT_EQ(a.skeleton.joints.size(), b.skeleton.joints.size());
  for (size_t j = 0; j < a.skeleton.joints.size(); ++j) {
    const Joint& x = a.skeleton.joints[j];
    const Joint& y = b.skeleton.joints[j];
    EXPECT_EQ(x.name, y.name);
    EXPECT_EQ(x.parent, y.parent);
    EXPECT_EQ(x.offset, y.offset) << x.name;
    EXPECT_EQ(x.channels, y.channels) << x.name;
    EXPECT_EQ(x.first_channel, y.first_channel);
    EXPECT_EQ(x.has_end_site, y.has_end_site);
    EXPECT_EQ(x.end_site, y.end_site);
  }
  EXPECT_EQ(a.frame_time, b.frame_time);
  ASSERT_EQ(a.frames.rows(), b.frames.rows());
  ASSERT_EQ(a.frames.cols(), b.frames.cols());
  EXPECT_TRUE(a.frames == b.frames) << "max diff " << (a.frames - b.frames).cwiseAbs().maxCoeff();
}

int count_end_sites(const Skeleton& s) {
  int n = 0;
  for (const Joint& j : s.joints) n += j.has_end_site;
  return n;
}

// ---------------------------------------------------------------- real files

TEST(BvhRealData, MocapbankStructureAndValues) {
  GESTUREGRU_REALDATA_FILE(path, "bvh/test_mocapbank.bvh");
  const BvhMotion m = read_bvh(path);
  const Skeleton& s = m.skeleton;
  ASSERT_EQ(s.joints.size(), 19u);
  EXPECT_EQ(count_end_sites(s), 5);
  EXPECT_EQ(s.num_channels(), 60);
  EXPECT_EQ(m.num_frames(), 455);
  EXPECT_EQ(m.frame_time, 0.033333);
  const char* order[] = {"Hips", "Chest", "Chest2", "LeftCollar", "LeftShoulder", "LeftElbow", "LeftWrist",
                         "RightCollar", "RightShoulder", "RightElbow", "RightWrist", "Neck", "Head",
                         "LeftHip", "LeftKnee", "LeftAnkle", "RightHip", "RightKnee", "RightAnkle"};
  for (int j = 0; j < 19; ++j) EXPECT_EQ(s.joints[j].name, order[j]);
  EXPECT_EQ(s.joints[0].offset, Eigen::Vector3d::Zero());
  // L69: 18 JOINT entries (everything but the root).
  int non_root = 0;
  for (const Joint& j : s.joints) non_root += j.parent >= 0;
  EXPECT_EQ(non_root, 18);
  EXPECT_EQ(s.joints[s.find("RightElbow")].offset, Eigen::Vector3d(-2.6865, -25.0857, 1.2959));
  using C = Channel;
  EXPECT_EQ(s.joints[s.find("LeftElbow")].channels, (std::vector<C>{C::kZrotation, C::kXrotation, C::kYrotation}));
  EXPECT_EQ(s.joints[0].channels, (std::vector<C>{C::kXposition, C::kYposition, C::kZposition, C::kZrotation,
                                                  C::kXrotation, C::kYrotation}));
  for (size_t j = 1; j < s.joints.size(); ++j) {
    EXPECT_EQ(s.joints[j].channels, (std::vector<C>{C::kZrotation, C::kXrotation, C::kYrotation})) << s.joints[j].name;
  }
  EXPECT_EQ(value(m, 22, "Hips", C::kXrotation), -20.98);
  EXPECT_EQ(value(m, 22, "Chest", C::kXrotation), 17.65);
  EXPECT_EQ(value(m, 22, "Neck", C::kXrotation), -6.77);
  EXPECT_EQ(value(m, 22, "Head", C::kYrotation), 8.47);
  EXPECT_NEAR(m.frames.col(0).sum(), -19735.9027, 1e-4);
  EXPECT_EQ(s.joints[17].name, "RightKnee");
  EXPECT_EQ(s.joints[s.find("Hips")].parent, -1);
  EXPECT_EQ(s.joints[s.find("Chest")].parent, 0);
  EXPECT_EQ(s.joints[s.find("LeftShoulder")].parent, 3);
  EXPECT_EQ(s.joints[s.joints[s.find("Chest")].parent].name, "Hips");
  EXPECT_EQ(value(m, 30, "Head", C::kXrotation), 1.77);
  EXPECT_EQ(value(m, 30, "Head", C::kYrotation), 13.94);
  EXPECT_EQ(value(m, 30, "Head", C::kZrotation), -7.42);
  EXPECT_EQ(s.children(s.find("Chest")), std::vector<int>{s.find("Chest2")});
  EXPECT_EQ(s.children(0), (std::vector<int>{s.find("Chest"), s.find("LeftHip"), s.find("RightHip")}));
  EXPECT_TRUE(s.children(s.find("RightWrist")).empty());
  // Helper values.
  const double first6[] = {-44.0003, 93.5663, 229.0256, -7.98, -20.33, -7.46};
  for (int c = 0; c < 6; ++c) EXPECT_EQ(m.frames(0, c), first6[c]);
  EXPECT_EQ(value(m, 22, "Hips", C::kZrotation), -5.99);
  EXPECT_EQ(value(m, 22, "Hips", C::kYrotation), -3.71);
  expect_vec(expmap_of(m, 0, "Hips"), -0.362620, -0.103920, -0.114524, 1e-6);
  expect_vec(expmap_of(m, 22, "Hips"), -0.369015, -0.044829, -0.091484, 1e-6);
  expect_vec(expmap_of(m, 30, "Head"), 0.046448, 0.240938, -0.125095, 1e-6);
  EXPECT_EQ(value(m, 100, "LeftElbow", C::kZrotation), 8.04);
  EXPECT_EQ(value(m, 100, "LeftElbow", C::kXrotation), -47.97);
  EXPECT_EQ(value(m, 100, "LeftElbow", C::kYrotation), -3.84);
  expect_vec(expmap_of(m, 100, "LeftElbow"), -0.831359, -0.121710, 0.160036, 1e-6);
}

TEST(BvhRealData, FreebvhStructureAndValues) {
  GESTUREGRU_REALDATA_FILE(path, "bvh/test_freebvh.bvh");
  EXPECT_EQ(read_file(path).size(), 98838u);
  const BvhMotion m = read_bvh(path);
  const Skeleton& s = m.skeleton;
  ASSERT_EQ(s.joints.size(), 55u);
  EXPECT_EQ(count_end_sites(s), 15);
  EXPECT_EQ(s.num_channels(), 168);
  EXPECT_EQ(m.num_frames(), 69);
  EXPECT_EQ(m.frame_time, 0.0333333);
  EXPECT_EQ(s.joints[0].name, "mixamorig:Hips");
  EXPECT_EQ(s.joints[17].name, "mixamorig:LeftHandThumb2");
  EXPECT_EQ(s.joints[22].name, "mixamorig:LeftHandRing1");
  EXPECT_EQ(s.joints[30].name, "mixamorig:RightForeArm");
  using C = Channel;
  for (const Joint& j : s.joints) {
    const AxisOrder o = AxisOrder::of_joint(j);
    EXPECT_EQ(o.to_string(), "ZYX") << j.name;
  }
  EXPECT_EQ(value(m, 22, "mixamorig:Hips", C::kXposition), 4.3314);
  const double first6[] = {-0.2399, 98.2948, -0.5224, 3.8145, 5.7945, -9.238};
  for (int c = 0; c < 6; ++c) EXPECT_EQ(m.frames(0, c), first6[c]);
  EXPECT_EQ(value(m, 22, "mixamorig:Hips", C::kZrotation), 9.3279);
  EXPECT_EQ(value(m, 22, "mixamorig:Hips", C::kYrotation), 61.6605);
  EXPECT_EQ(value(m, 22, "mixamorig:Hips", C::kXrotation), -0.8288);
  EXPECT_EQ(value(m, 22, "mixamorig:LeftArm", C::kZrotation), -60.0644);
  EXPECT_EQ(value(m, 22, "mixamorig:LeftArm", C::kYrotation), -40.5158);
  EXPECT_EQ(value(m, 22, "mixamorig:LeftArm", C::kXrotation), 43.2358);
  EXPECT_EQ(value(m, 68, "mixamorig:RightUpLeg", C::kZrotation), -4.1277);
  EXPECT_EQ(value(m, 68, "mixamorig:RightUpLeg", C::kYrotation), -6.4236);
  EXPECT_EQ(value(m, 68, "mixamorig:RightUpLeg", C::kXrotation), -3.4209);
  expect_vec(expmap_of(m, 0, "mixamorig:Hips"), -0.164403, 0.095518, 0.074528, 1e-6);
  expect_vec(expmap_of(m, 22, "mixamorig:Hips"), -0.100615, 1.072740, 0.154545, 1e-6);
  expect_vec(expmap_of(m, 22, "mixamorig:LeftArm"), 0.294228, -0.962126, -0.694590, 1e-6);
  expect_vec(expmap_of(m, 68, "mixamorig:RightUpLeg"), -0.063656, -0.109885, -0.075292, 1e-6);
}

TEST(BvhRealData, SinusoidalStructureValuesAndXyzRoundTrip) {
  GESTUREGRU_REALDATA_FILE(path, "bvh/sinusoidal.bvh");
  const BvhMotion m = read_bvh(path);
  const Skeleton& s = m.skeleton;
  ASSERT_EQ(s.joints.size(), 4u);
  EXPECT_EQ(count_end_sites(s), 0);
  EXPECT_EQ(s.num_channels(), 15);
  EXPECT_EQ(m.num_frames(), 120);
  EXPECT_EQ(m.frame_time, 0.016666666666666666);
  EXPECT_EQ(s.joints[s.find("child1")].offset, Eigen::Vector3d(0, 5, 0));
  EXPECT_EQ(s.joints[s.find("child2")].offset, Eigen::Vector3d(-5, 0, 0));
  EXPECT_EQ(s.joints[s.find("child3")].offset, Eigen::Vector3d(0, 3, 0));
  EXPECT_EQ(s.joints[3].parent, 2);
  using C = Channel;
  double lo = 1e9, hi = -1e9;
  for (int f = 0; f < 120; ++f) {
    EXPECT_EQ(m.frames(f, 0), -3);
    EXPECT_EQ(m.frames(f, 1), 6);
    EXPECT_EQ(m.frames(f, 2), 5);
    const double x2 = value(m, f, "child2", C::kXrotation);
    lo = std::min(lo, x2);
    hi = std::max(hi, x2);
    for (int c = 3; c < 15; ++c) {
      if (c != s.joints[s.find("child2")].first_channel) {
        EXPECT_EQ(m.frames(f, c), 0) << f << " " << c;
      }
    }
  }
  EXPECT_GE(lo, -90);
  EXPECT_LE(hi, -45);
  EXPECT_EQ(value(m, 0, "child2", C::kXrotation), -90);
  EXPECT_NEAR(value(m, 60, "child2", C::kXrotation), -60, 1e-9);
  EXPECT_NEAR(value(m, 119, "child2", C::kXrotation), -61, 1e-9);
  expect_vec(expmap_of(m, 0, "child2"), -1.570796, 0, 0, 1e-6);
  expect_vec(expmap_of(m, 60, "child2"), -1.047198, 0, 0, 1e-6);
  expect_vec(expmap_of(m, 60, "child1"), 0, 0, 0, 1e-12);
  expect_vec(expmap_of(m, 119, "child3"), 0, 0, 0, 1e-12);
  // fairmotion L16-32: local rotation matrix back to XYZ Euler angles equals the file, 7 decimals.
  for (const Joint& j : s.joints) {
    const JointChannelLayout l = JointChannelLayout::of_joint(j);
    ASSERT_EQ(l.order.to_string(), "XYZ");
    for (int f = 0; f < m.num_frames(); ++f) {
      double a[3], back[3];
      for (int i = 0; i < 3; ++i) a[i] = deg2rad(m.frames(f, j.first_channel + l.rotation_column[i]));
      matrix_to_euler(l.order, euler_to_matrix(l.order, a), back);
      for (int i = 0; i < 3; ++i) EXPECT_NEAR(rad2deg(back[i]), rad2deg(a[i]), 1e-7) << j.name << " " << f;
    }
  }
}

TEST(BvhRealData, ReadWriteReadIsIdentical) {
  GESTUREGRU_REALDATA_FILE(dir_probe, "bvh/sinusoidal.bvh");
  const std::string dir = dir_probe.substr(0, dir_probe.size() - std::string("sinusoidal.bvh").size());
  TempDir tmp;
  for (const char* name : {"test_mocapbank.bvh", "test_freebvh.bvh", "sinusoidal.bvh"}) {
    SCOPED_TRACE(name);
    const BvhMotion a = read_bvh(dir + name);
    const std::string out = tmp.file(name);
    write_bvh(out, a);
    const BvhMotion b = read_bvh(out);
    expect_same_motion(a, b);
    // Writing again gives the same bytes.
    EXPECT_EQ(format_bvh(b), read_file(out));
  }
}

// ---------------------------------------------------------------- synthetic inputs

const char* kSmall =
    "HIERARCHY\n"
    "ROOT Hips\n"
    "{\n"
    "\tOFFSET 0 0 0\n"
    "\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n"
    "\tJOINT Spine\n"
    "\t{\n"
    "\t\tOFFSET 0 10 0\n"
    "\t\tCHANNELS 3 Zrotation Xrotation Yrotation\n"
    "\t\tEnd Site\n"
    "\t\t{\n"
    "\t\t\tOFFSET 0 5 0\n"
    "\t\t}\n"
    "\t}\n"
    "}\n"
    "MOTION\n"
    "Frames: 2\n"
    "Frame Time: 0.02\n"
    "1 2 3 4 5 6 7 8 9\n"
    "1 2 3 4 5 6 7 8 9\n";

std::string replace(std::string s, const std::string& from, const std::string& to) {
  const size_t p = s.find(from);
  EXPECT_NE(p, std::string::npos) << from;
  if (p != std::string::npos) s.replace(p, from.size(), to);
  return s;
}

// The DataError message from parsing `text`, "" when it parses.
std::string parse_error(const std::string& text) {
  try {
    parse_bvh(text, "broken.bvh");
  } catch (const DataError& e) {
    return e.what();
  }
  return "";
}

// A MOTION header that lies: strict reading refuses it naming both counts; frames_as_found reads
// every frame line the file holds and keeps the declared count for the caller's report.
TEST(BvhParse, HeaderThatLiesIsRefusedOrReadAsFound) {
  const std::string fewer = replace(kSmall, "Frames: 2", "Frames: 3");  // 2 lines follow
  const std::string error = parse_error(fewer);
  EXPECT_NE(error.find("broken.bvh"), std::string::npos) << error;
  EXPECT_NE(error.find("after 2 frame lines"), std::string::npos) << error;
  EXPECT_NE(error.find("declared 3"), std::string::npos) << error;
  BvhReadOptions as_found;
  as_found.frames_as_found = true;
  const BvhMotion a = parse_bvh(fewer, "fewer.bvh", as_found);
  EXPECT_EQ(a.num_frames(), 2);
  EXPECT_EQ(a.declared_frames, 3);
  EXPECT_TRUE(a.frames == parse_bvh(kSmall, "small.bvh").frames);
  const std::string more = replace(kSmall, "Frames: 2", "Frames: 1");
  EXPECT_NE(parse_error(more).find("more frame lines than the 1 declared"), std::string::npos) << parse_error(more);
  const BvhMotion b = parse_bvh(more + "\n\n", "more.bvh", as_found);  // trailing blank lines are not frames
  EXPECT_EQ(b.num_frames(), 2);
  EXPECT_EQ(b.declared_frames, 1);
  EXPECT_EQ(parse_bvh(kSmall, "small.bvh").declared_frames, 2);
}

TEST(BvhRealData, BeatCacheWithALyingHeader) {
  GESTUREGRU_REALDATA_FILE(path, "bvh/2_scott_0_1_1_lying_header.bvh");
  // MANIFEST.md: "Frames: 7669" and "Frame Time: 0.008333" over 957 frame lines of 228 channels.
  try {
    read_bvh(path);
    FAIL() << "the lying header was accepted";
  } catch (const DataError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find(path), std::string::npos) << what;
    EXPECT_NE(what.find("7669"), std::string::npos) << what;
  }
  BvhReadOptions as_found;
  as_found.frames_as_found = true;
  const BvhMotion m = read_bvh(path, as_found);
  EXPECT_EQ(m.declared_frames, 7669);
  EXPECT_EQ(m.num_frames(), 957);
  EXPECT_EQ(m.skeleton.joints.size(), 75u);
  EXPECT_EQ(m.frames.cols(), 228);
  EXPECT_NEAR(m.frame_time, 0.008333, 1e-9);
}

TEST(BvhParse, SmallFileAndQuirks) {
  const BvhMotion m = parse_bvh(kSmall, "small.bvh");
  ASSERT_EQ(m.skeleton.joints.size(), 2u);
  EXPECT_EQ(m.skeleton.joints[1].first_channel, 6);
  EXPECT_TRUE(m.skeleton.joints[1].has_end_site);
  EXPECT_EQ(m.skeleton.joints[1].end_site, Eigen::Vector3d(0, 5, 0));
  EXPECT_EQ(m.frame_time, 0.02);
  EXPECT_EQ(m.frames(1, 8), 9);
  // CRLF, leading tabs on frame lines, trailing spaces, "Frames:<TAB>", blank lines at the end.
  std::string crlf;
  for (char c : std::string(kSmall)) {
    if (c == '\n') crlf += "\r\n";
    else crlf += c;
  }
  crlf = replace(crlf, "Frames: 2", "Frames:\t2");
  crlf = replace(crlf, "1 2 3 4 5 6 7 8 9\r\n1", "\t1 2 3\t4 5 6 7 8 9  \r\n  1");
  crlf += "\r\n\r\n";
  const BvhMotion c = parse_bvh(crlf, "crlf.bvh");
  EXPECT_TRUE(c.frames == m.frames);
  // Name with a colon, a channel subset in any order on any joint, '+' signs and exponents.
  std::string odd = replace(kSmall, "JOINT Spine", "JOINT mixamorig:Spine");
  odd = replace(odd, "CHANNELS 3 Zrotation Xrotation Yrotation", "CHANNELS 4 Yrotation Zposition Xrotation Xposition");
  odd = replace(odd, "Frames: 2", "Frames: 1");
  odd = replace(odd, "1 2 3 4 5 6 7 8 9\n1 2 3 4 5 6 7 8 9\n", "1 2 3 4 5 6 +7 8e1 -9E-1 1.5\n");
  const BvhMotion o = parse_bvh(odd, "odd.bvh");
  EXPECT_EQ(o.skeleton.find("mixamorig:Spine"), 1);
  EXPECT_EQ(AxisOrder::of_joint(o.skeleton.joints[1]).to_string(), "YX");
  EXPECT_EQ(o.frames(0, 7), 80);
  EXPECT_EQ(o.frames(0, 8), -0.9);
  EXPECT_EQ(o.frames(0, 9), 1.5);
  // Zero frames.
  const BvhMotion z = parse_bvh(replace(replace(kSmall, "Frames: 2", "Frames: 0"),
                                        "1 2 3 4 5 6 7 8 9\n1 2 3 4 5 6 7 8 9\n", ""),
                                "empty.bvh");
  EXPECT_EQ(z.num_frames(), 0);
  EXPECT_EQ(z.frames.cols(), 9);
}

TEST(BvhParse, ErrorsNameFileLineAndExpectation) {
  // Missing closing brace of the root: end of file inside a joint, pointing at its '{'.
  std::string e = parse_error(replace(kSmall, "\t}\n}\nMOTION", "\t}\nMOTION"));
  EXPECT_NE(e.find("broken.bvh"), std::string::npos) << e;
  EXPECT_NE(e.find("'}'"), std::string::npos) << e;
  EXPECT_NE(e.find("line 15"), std::string::npos) << e;  // MOTION where '}' or a child was expected
  // Missing opening brace.
  e = parse_error(replace(kSmall, "\tJOINT Spine\n\t{\n", "\tJOINT Spine\n"));
  EXPECT_NE(e.find("line 7"), std::string::npos) << e;  // the OFFSET that moved up one line
  EXPECT_NE(e.find("expected '{'"), std::string::npos) << e;
  // Wrong channel count on a frame line (line 20 is the second frame).
  e = parse_error(replace(kSmall, "1 2 3 4 5 6 7 8 9\n1 2 3 4 5 6 7 8 9\n", "1 2 3 4 5 6 7 8 9\n1 2 3 4 5 6 7 8\n"));
  EXPECT_NE(e.find("line 20"), std::string::npos) << e;
  EXPECT_NE(e.find("8 values, expected 9"), std::string::npos) << e;
  e = parse_error(replace(kSmall, "1 2 3 4 5 6 7 8 9\n1 2 3 4 5 6 7 8 9\n", "1 2 3 4 5 6 7 8 9 10\n1 2 3 4 5 6 7 8 9\n"));
  EXPECT_NE(e.find("line 19"), std::string::npos) << e;
  EXPECT_NE(e.find("10 values, expected 9"), std::string::npos) << e;
  // Fewer frame lines than declared.
  e = parse_error(replace(kSmall, "Frames: 2", "Frames: 3"));
  EXPECT_NE(e.find("after 2 frame lines"), std::string::npos) << e;
  EXPECT_NE(e.find("line 17"), std::string::npos) << e;  // where Frames: was declared
  EXPECT_NE(e.find("declared 3"), std::string::npos) << e;
  // More frame lines than declared.
  e = parse_error(replace(kSmall, "Frames: 2", "Frames: 1"));
  EXPECT_NE(e.find("line 20"), std::string::npos) << e;
  EXPECT_NE(e.find("more frame lines"), std::string::npos) << e;
  // A non-number in a frame and in an OFFSET.
  e = parse_error(replace(kSmall, "1 2 3 4 5 6 7 8 9\n1 2 3 4 5 6 7 8 9\n", "1 2 3 4 5 6 7 8 9\n1 2 3 4 5 x6 7 8 9\n"));
  EXPECT_NE(e.find("line 20"), std::string::npos) << e;
  EXPECT_NE(e.find("expected a number"), std::string::npos) << e;
  EXPECT_NE(e.find("'x6'"), std::string::npos) << e;
  EXPECT_NE(e.find("Hips:Yrotation"), std::string::npos) << e;  // column 5
  e = parse_error(replace(kSmall, "OFFSET 0 10 0", "OFFSET 0 1O 0"));
  EXPECT_NE(e.find("line 8"), std::string::npos) << e;
  EXPECT_NE(e.find("OFFSET of Spine"), std::string::npos) << e;
  // NaN and infinity.
  for (const char* bad : {"nan", "NaN", "inf", "-Infinity", "1e999"}) {
    e = parse_error(replace(kSmall, "1 2 3 4 5 6 7 8 9\n1 2 3 4 5 6 7 8 9\n",
                            std::string("1 2 3 4 5 6 7 8 9\n1 2 3 ") + bad + " 5 6 7 8 9\n"));
    EXPECT_NE(e.find("line 20"), std::string::npos) << bad << ": " << e;
    EXPECT_NE(e.find("Hips:Zrotation"), std::string::npos) << bad << ": " << e;
  }
  // Several roots.
  e = parse_error(replace(kSmall, "}\nMOTION", "}\nROOT Other\n{\n\tOFFSET 0 0 0\n}\nMOTION"));
  EXPECT_NE(e.find("line 16"), std::string::npos) << e;
  EXPECT_NE(e.find("second ROOT"), std::string::npos) << e;
  // Wrong declared channel count, unknown channel, repeated channel.
  e = parse_error(replace(kSmall, "CHANNELS 3 Zrotation", "CHANNELS 4 Zrotation"));
  EXPECT_NE(e.find("line 10"), std::string::npos) << e;
  EXPECT_NE(e.find("expected a channel name"), std::string::npos) << e;
  e = parse_error(replace(kSmall, "Zrotation Xrotation Yrotation\n\t\tEnd", "Zrotation Xrotation Xrotation\n\t\tEnd"));
  EXPECT_NE(e.find("listed twice"), std::string::npos) << e;
  e = parse_error(replace(kSmall, "CHANNELS 3", "CHANNELS 7"));
  EXPECT_NE(e.find("expected 0 to 6"), std::string::npos) << e;
  // Missing header, missing MOTION, bad frame time.
  e = parse_error(std::string(kSmall).substr(10));
  EXPECT_NE(e.find("line 1"), std::string::npos) << e;
  EXPECT_NE(e.find("HIERARCHY"), std::string::npos) << e;
  e = parse_error(replace(kSmall, "MOTION", "MOTON"));
  EXPECT_NE(e.find("expected 'MOTION'"), std::string::npos) << e;
  e = parse_error(replace(kSmall, "Frame Time: 0.02", "Frame Time: 0"));
  EXPECT_NE(e.find("line 18"), std::string::npos) << e;
  e = parse_error(replace(kSmall, "Frame Time: 0.02", "Frame Time: 0.02 junk"));
  EXPECT_NE(e.find("line 18"), std::string::npos) << e;
  e = parse_error(replace(kSmall, "Frames: 2", "Frames: two"));
  EXPECT_NE(e.find("expected an integer for the frame count"), std::string::npos) << e;
  // Truncated inside the header.
  e = parse_error(std::string(kSmall).substr(0, 36));
  EXPECT_NE(e.find("end of file"), std::string::npos) << e;
}

TEST(BvhParse, SkeletonWithoutChannels) {
  // No channels at all: the frames are empty lines; the count survives a round trip.
  const std::string text = "HIERARCHY\nROOT A\n{\n OFFSET 1 2 3\n CHANNELS 0\n JOINT B\n {\n  OFFSET 0 1 0\n }\n}\n"
                           "MOTION\nFrames: 3\nFrame Time: 0.5\n\n\n\n";
  const BvhMotion m = parse_bvh(text, "still.bvh");
  EXPECT_EQ(m.num_frames(), 3);
  EXPECT_EQ(m.frames.cols(), 0);
  EXPECT_TRUE(m.skeleton.joints[1].channels.empty());
  const BvhMotion back = parse_bvh(format_bvh(m), "still-again.bvh");
  EXPECT_EQ(back.num_frames(), 3);
  EXPECT_EQ(back.skeleton.joints[1].offset, Eigen::Vector3d(0, 1, 0));
  EXPECT_NE(parse_error(text + "1\n").find("1 values, expected 0"), std::string::npos);
}

TEST(BvhParse, AbsurdFrameCountIsRejectedWithoutAllocating) {
  // 10^15 frames of 9 channels would need 72 PB; the check must come before any allocation.
  const std::string e = parse_error(replace(kSmall, "Frames: 2", "Frames: 1000000000000000"));
  EXPECT_NE(e.find("line 17"), std::string::npos) << e;
  EXPECT_NE(e.find("can hold at most"), std::string::npos) << e;
  const std::string e2 = parse_error(replace(kSmall, "Frames: 2", "Frames: 99999999999999999999999"));
  EXPECT_NE(e2.find("frame count"), std::string::npos) << e2;
}

TEST(BvhWrite, RoundTripIsExactForAwkwardValues) {
  BvhMotion m = parse_bvh(kSmall, "small.bvh");
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-400, 400);
  m.frames.resize(50, 9);
  for (int f = 0; f < 50; ++f) {
    for (int c = 0; c < 9; ++c) m.frames(f, c) = u(rng) * std::pow(10.0, (f % 7) - 3);
  }
  m.frames(0, 0) = 1e-300;
  m.frames(0, 1) = -0.1;
  m.frame_time = 1.0 / 120.0;
  m.skeleton.joints[1].offset = Eigen::Vector3d(1.0 / 3.0, -2.0 / 7.0, 1e-17);
  TempDir tmp;
  write_bvh(tmp.file("a.bvh"), m);
  const BvhMotion back = read_bvh(tmp.file("a.bvh"));
  expect_same_motion(m, back);
  EXPECT_EQ(back.frame_time, 1.0 / 120.0);
  EXPECT_EQ(back.frame_time * 120.0, 1.0);
}

TEST(BvhWrite, RejectsInconsistentMotion) {
  BvhMotion m = parse_bvh(kSmall, "small.bvh");
  m.frames(1, 3) = NAN;
  EXPECT_THROW(format_bvh(m), DataError);
  m = parse_bvh(kSmall, "small.bvh");
  m.frames.conservativeResize(2, 8);
  EXPECT_THROW(format_bvh(m), DataError);
  m = parse_bvh(kSmall, "small.bvh");
  m.skeleton.joints[1].name = "Left Arm";
  EXPECT_THROW(format_bvh(m), DataError);
}

TEST(BvhWrite, LongTakeRoundTrip) {
  // One minute at 120 fps of a 60-channel skeleton: exercise the fast paths on a realistic size.
  BvhMotion m;
  m.skeleton = parse_bvh(kSmall, "small.bvh").skeleton;
  m.frame_time = 1.0 / 120.0;
  const int F = 7200;
  m.frames.resize(F, 9);
  for (int f = 0; f < F; ++f) {
    for (int c = 0; c < 9; ++c) m.frames(f, c) = 100.0 * std::sin(0.001 * f * (c + 1)) + c;
  }
  const std::string text = format_bvh(m);
  const BvhMotion back = parse_bvh(text, "long.bvh");
  expect_same_motion(m, back);
}

}  // namespace
}  // namespace gesturegru::motion
