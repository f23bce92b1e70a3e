// The expmap representation: columns, values on real files, BVH round trips, joint selection,
// root position modes, resampling on load, JSON round trip and the errors.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <functional>

#include "common/test_util.h"
#include "gesturegru/motion/bvh.h"
#include "gesturegru/motion/expmap_representation.h"
#include "gesturegru/motion/representation.h"
#include "gesturegru/motion/rotation.h"
#include "gesturegru/util/atomic_file.h"
#include "gesturegru/util/error.h"

namespace gesturegru::motion {
namespace {

using gesturegru::testing::TempDir;

int column(const MotionRepresentation& rep, const std::string& name) {
  const auto& names = rep.column_names();
  for (size_t i = 0; i < names.size(); ++i) {
    if (names[i] == name) return static_cast<int>(i);
  }
  ADD_FAILURE() << "no column " << name;
  return -1;
}

void expect_expmap(const FrameMatrix& x, int frame, int col, double ex, double ey, double ez) {
  ASSERT_GE(col, 0);
  EXPECT_NEAR(x(frame, col), ex, 1e-6);
  EXPECT_NEAR(x(frame, col + 1), ey, 1e-6);
  EXPECT_NEAR(x(frame, col + 2), ez, 1e-6);
}

std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}

TEST(ExpmapRepresentation, ColumnsAndValuesOnMocapbank) {
  GESTUREGRU_REALDATA_FILE(path, "bvh/test_mocapbank.bvh");
  const auto rep = create_representation(path, RepresentationOptions{});
  EXPECT_EQ(rep->kind(), "expmap");
  EXPECT_EQ(rep->dim(), 3 + 19 * 3);
  EXPECT_EQ(rep->column_names()[0], "Hips:Xposition");
  EXPECT_EQ(rep->column_names()[2], "Hips:Zposition");
  EXPECT_EQ(rep->column_names()[3], "Hips:expmap_x");
  EXPECT_EQ(rep->column_names()[5], "Hips:expmap_z");
  EXPECT_EQ(rep->column_names().back(), "RightAnkle:expmap_z");
  EXPECT_EQ(rep->formats(), std::vector<std::string>{"bvh"});
  const FrameMatrix x = rep->load(path, 1.0 / 0.033333);  // its own rate: no resampling
  ASSERT_EQ(x.rows(), 455);
  EXPECT_FLOAT_EQ(x(0, 0), -44.0003f);
  EXPECT_FLOAT_EQ(x(0, 2), 229.0256f);
  expect_expmap(x, 0, column(*rep, "Hips:expmap_x"), -0.362620, -0.103920, -0.114524);
  expect_expmap(x, 22, column(*rep, "Hips:expmap_x"), -0.369015, -0.044829, -0.091484);
  expect_expmap(x, 30, column(*rep, "Head:expmap_x"), 0.046448, 0.240938, -0.125095);
  expect_expmap(x, 100, column(*rep, "LeftElbow:expmap_x"), -0.831359, -0.121710, 0.160036);
}

TEST(ExpmapRepresentation, ValuesOnFreebvhAndSinusoidal) {
  GESTUREGRU_REALDATA_FILE(path, "bvh/test_freebvh.bvh");
  const auto rep = create_representation(path, RepresentationOptions{});
  EXPECT_EQ(rep->column_names()[0], "mixamorig:Hips:Xposition");
  const FrameMatrix x = rep->load(path, 1.0 / 0.0333333);
  ASSERT_EQ(x.rows(), 69);
  expect_expmap(x, 0, column(*rep, "mixamorig:Hips:expmap_x"), -0.164403, 0.095518, 0.074528);
  expect_expmap(x, 22, column(*rep, "mixamorig:Hips:expmap_x"), -0.100615, 1.072740, 0.154545);
  expect_expmap(x, 22, column(*rep, "mixamorig:LeftArm:expmap_x"), 0.294228, -0.962126, -0.694590);
  expect_expmap(x, 68, column(*rep, "mixamorig:RightUpLeg:expmap_x"), -0.063656, -0.109885, -0.075292);

  GESTUREGRU_REALDATA_FILE(sin_path, "bvh/sinusoidal.bvh");
  const auto srep = create_representation(sin_path, RepresentationOptions{});
  const FrameMatrix s = srep->load(sin_path, 60);
  ASSERT_EQ(s.rows(), 120);
  expect_expmap(s, 0, column(*srep, "child2:expmap_x"), -1.570796, 0, 0);
  expect_expmap(s, 60, column(*srep, "child2:expmap_x"), -1.047198, 0, 0);
  expect_expmap(s, 60, column(*srep, "child1:expmap_x"), 0, 0, 0);
  expect_expmap(s, 119, column(*srep, "child3:expmap_x"), 0, 0, 0);
  // Resampled to the model's 50 fps: floor(119 * 50 / 60) + 1 frames; a single-axis rotation
  // interpolates linearly in its angle.
  const FrameMatrix r = srep->load(sin_path, 50);
  ASSERT_EQ(r.rows(), 100);
  const BvhMotion m = read_bvh(sin_path);
  const int c2 = m.skeleton.joints[m.skeleton.find("child2")].first_channel;
  for (int n = 0; n < 100; ++n) {
    const double s_in = n * 1.2;
    const int k = static_cast<int>(std::floor(s_in + 1e-12));
    const double w = s_in - k;
    const double deg = w < 1e-12 ? m.frames(k, c2) : (1 - w) * m.frames(k, c2) + w * m.frames(k + 1, c2);
    EXPECT_NEAR(r(n, column(*srep, "child2:expmap_x")), deg2rad(deg), 1e-6) << n;
  }
}

TEST(ExpmapRepresentation, SaveLoadRoundTripOnRealFiles) {
  GESTUREGRU_REALDATA_FILE(probe, "bvh/sinusoidal.bvh");
  const std::string dir = probe.substr(0, probe.size() - std::string("bvh/sinusoidal.bvh").size());
  TempDir tmp;
  for (const char* name : {"bvh/test_mocapbank.bvh", "bvh/test_freebvh.bvh", "bvh/sinusoidal.bvh"}) {
    SCOPED_TRACE(name);
    const std::string path = dir + name;
    const BvhMotion original = read_bvh(path);
    const auto rep = create_representation(path, RepresentationOptions{});
    const FrameMatrix x = rep->load(path, original.fps());
    const std::string out = tmp.file("out.bvh");
    rep->save(x, original.fps(), out, "bvh");
    const BvhMotion back = read_bvh(out);
    ASSERT_EQ(back.skeleton.joints.size(), original.skeleton.joints.size());
    for (size_t j = 0; j < original.skeleton.joints.size(); ++j) {
      const Joint& a = original.skeleton.joints[j];
      const Joint& b = back.skeleton.joints[j];
      EXPECT_EQ(a.name, b.name);
      EXPECT_EQ(a.parent, b.parent);
      EXPECT_EQ(a.offset, b.offset);
      EXPECT_EQ(a.channels, b.channels);
      EXPECT_EQ(a.has_end_site, b.has_end_site);
      EXPECT_EQ(a.end_site, b.end_site);
    }
    EXPECT_NEAR(back.frame_time, original.frame_time, 1e-15);
    ASSERT_EQ(back.num_frames(), original.num_frames());
    // Float storage: positions to ~1e-5 of their size. Angles are the same rotation; the output
    // track is continuous, so where the file wraps at +-180 the output may differ by 360.
    double err = 0;
    for (const Joint& j : original.skeleton.joints) {
      for (size_t k = 0; k < j.channels.size(); ++k) {
        const int c = j.first_channel + static_cast<int>(k);
        for (int f = 0; f < original.num_frames(); ++f) {
          double d = back.frames(f, c) - original.frames(f, c);
          if (is_rotation(j.channels[k])) d -= 360.0 * std::round(d / 360.0);
          err = std::max(err, std::fabs(d));
        }
      }
    }
    EXPECT_LT(err, 2e-4) << "max channel difference " << err;
    // Sinusoidal (small values): float exp maps carry about 1e-5 degrees.
    if (std::string(name) == "bvh/sinusoidal.bvh") {
      EXPECT_LT(err, 1e-4);
    }
  }
}

BvhMotion spinning_take() {
  // Root (position + ZXY) and two children; the arm turns about Y through 400 degrees. (With a
  // varying axis the continuous exp map would pass near |r| = 2 pi, where every direction means
  // the identity and small rotation changes move the vector far: inherent to exp maps.)
  const std::string text =
      "HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n"
      " JOINT Arm\n {\n  OFFSET 0 10 0\n  CHANNELS 3 Zrotation Xrotation Yrotation\n"
      "  JOINT Hand\n  {\n   OFFSET 0 5 0\n   CHANNELS 4 Xposition Zrotation Xrotation Yrotation\n"
      "   End Site\n   {\n    OFFSET 0 2 0\n   }\n  }\n }\n}\nMOTION\nFrames: 1\nFrame Time: 0.02\n"
      "0 0 0 0 0 0 0 0 0 0 0 0 0\n";
  BvhMotion m = parse_bvh(text, "spin.bvh");
  const int F = 101;
  m.frames = Eigen::MatrixXd::Zero(F, 13);
  for (int f = 0; f < F; ++f) {
    m.frames(f, 0) = 100 + 0.5 * f;
    m.frames(f, 1) = 90 + std::sin(0.1 * f);
    m.frames(f, 2) = -3.0 * f;
    m.frames(f, 3) = 10 * std::sin(0.05 * f);
    m.frames(f, 4) = 5;
    m.frames(f, 5) = -20 + 0.2 * f;
    m.frames(f, 6) = 0;
    m.frames(f, 7) = 0;
    m.frames(f, 8) = 4.0 * f;  // 0 .. 400 degrees about Y only (see ContinuousBeyond180AndBack)
    m.frames(f, 9) = 1.5;      // Hand Xposition: held at the reference on output
    m.frames(f, 10) = 30;
    m.frames(f, 11) = -15 * std::cos(0.03 * f);
    m.frames(f, 12) = 7;
  }
  return m;
}

TEST(ExpmapRepresentation, ContinuousBeyond180AndBack) {
  const BvhMotion m = spinning_take();
  const ExpmapRepresentation rep(m, RepresentationOptions{}, "spin.bvh");
  const FrameMatrix x = rep.encode(m, 50, "spin.bvh");
  ASSERT_EQ(x.rows(), 101);
  const int c = column(rep, "Arm:expmap_x");
  // The arm's exp map keeps growing past pi instead of flipping (no jump between frames).
  float max_step = 0, max_norm = 0;
  for (int f = 1; f < 101; ++f) {
    max_step = std::max(max_step, (x.block<1, 3>(f, c) - x.block<1, 3>(f - 1, c)).norm());
    max_norm = std::max(max_norm, x.block<1, 3>(f, c).norm());
  }
  EXPECT_LT(max_step, 0.1f);
  EXPECT_GT(max_norm, 6.5f);  // about 400 degrees
  // Back to Euler angles continuous with the previous frame: the original angles, beyond 180 too.
  const BvhMotion back = rep.decode(x, 50);
  for (int f = 0; f < 101; ++f) {
    for (int k = 0; k < 13; ++k) {
      if (k == 9) {
        EXPECT_EQ(back.frames(f, k), 1.5);  // non-root position channel held at the reference pose
      } else {
        EXPECT_NEAR(back.frames(f, k), m.frames(f, k), 1e-3 * std::max(1.0, std::fabs(m.frames(f, k))))
            << "frame " << f << " channel " << k;
      }
    }
  }
}

TEST(ExpmapRepresentation, JointSelectionAndRootModes) {
  BvhMotion m = spinning_take();
  m.frames(0, 9) = 2.5;  // the reference pose's Hand Xposition
  RepresentationOptions o;
  o.joints = {"Hand"};
  const ExpmapRepresentation rep(m, o, "spin.bvh");
  // The root's rotation is always kept: Hips and Hand, not Arm.
  EXPECT_EQ(rep.selected_joints(), (std::vector<int>{0, 2}));
  EXPECT_EQ(rep.column_names(), (std::vector<std::string>{"Hips:Xposition", "Hips:Yposition", "Hips:Zposition",
                                                          "Hips:expmap_x", "Hips:expmap_y", "Hips:expmap_z",
                                                          "Hand:expmap_x", "Hand:expmap_y", "Hand:expmap_z"}));
  const BvhMotion back = rep.decode(rep.encode(m, 50, "spin.bvh"), 50);
  for (int f = 0; f < m.num_frames(); ++f) {
    for (int k : {6, 7, 8}) EXPECT_EQ(back.frames(f, k), m.frames(0, k));  // Arm held at the reference
    EXPECT_EQ(back.frames(f, 9), 2.5);
    EXPECT_NEAR(back.frames(f, 11), m.frames(f, 11), 1e-3);
  }

  // velocity: per-frame displacement, first frame 0, integrated from the reference position.
  RepresentationOptions v;
  v.root_position = "velocity";
  const ExpmapRepresentation vrep(m, v, "spin.bvh");
  EXPECT_EQ(vrep.column_names()[0], "Hips:Xposition_delta");
  const FrameMatrix dx = vrep.encode(m, 50, "spin.bvh");
  EXPECT_EQ(dx(0, 0), 0);
  EXPECT_EQ(dx(0, 2), 0);
  EXPECT_NEAR(dx(10, 0), 0.5, 1e-6);
  EXPECT_NEAR(dx(10, 2), -3.0, 1e-6);
  const BvhMotion vback = vrep.decode(dx, 50);
  for (int f = 0; f < m.num_frames(); ++f) {
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(vback.frames(f, k), m.frames(f, k), 1e-3) << f;
  }

  // none: no position columns; the root stays at the reference position.
  RepresentationOptions n;
  n.root_position = "none";
  const ExpmapRepresentation nrep(m, n, "spin.bvh");
  EXPECT_EQ(nrep.dim(), 9);
  EXPECT_EQ(nrep.column_names()[0], "Hips:expmap_x");
  const BvhMotion nback = nrep.decode(nrep.encode(m, 50, "spin.bvh"), 50);
  for (int f = 0; f < m.num_frames(); ++f) {
    for (int k = 0; k < 3; ++k) EXPECT_EQ(nback.frames(f, k), m.frames(0, k));
  }
}

TEST(ExpmapRepresentation, JsonRoundTrip) {
  TempDir tmp;
  const BvhMotion m = spinning_take();
  write_bvh(tmp.file("ref.bvh"), m);
  RepresentationOptions o;
  o.root_position = "velocity";
  o.joints = {"Arm"};
  const auto rep = create_representation(tmp.file("ref.bvh"), o);
  const nlohmann::json j = rep->to_json();
  const auto again = representation_from_json(nlohmann::json::parse(j.dump()));
  EXPECT_EQ(again->kind(), "expmap");
  EXPECT_EQ(again->column_names(), rep->column_names());
  EXPECT_EQ(again->to_json(), j);
  const FrameMatrix x = rep->load(tmp.file("ref.bvh"), 50);
  const FrameMatrix y = again->load(tmp.file("ref.bvh"), 50);
  EXPECT_TRUE(x == y);
  rep->save(x, 50, tmp.file("a.bvh"), "bvh");
  again->save(x, 50, tmp.file("b.bvh"), "BVH");
  EXPECT_EQ(read_file(tmp.file("a.bvh")), read_file(tmp.file("b.bvh")));
  // The description carries the hierarchy: End Sites, channel orders, offsets.
  const BvhMotion b = read_bvh(tmp.file("b.bvh"));
  EXPECT_TRUE(b.skeleton.joints[2].has_end_site);
  EXPECT_EQ(b.skeleton.joints[2].end_site, Eigen::Vector3d(0, 2, 0));
  EXPECT_EQ(b.skeleton.joints[2].channels, m.skeleton.joints[2].channels);
  EXPECT_EQ(b.skeleton.joints[1].offset, Eigen::Vector3d(0, 10, 0));

  // Malformed descriptions are DataErrors naming the key.
  nlohmann::json bad = j;
  bad["skeleton"][1].erase("channels");
  EXPECT_NE(error_of([&] { representation_from_json(bad); }).find("skeleton[1]: missing \"channels\""),
            std::string::npos);
  bad = j;
  bad["reference_pose"].erase(0);
  EXPECT_THROW(representation_from_json(bad), DataError);
  bad = j;
  bad["options"]["joints"] = {"Nope"};
  EXPECT_THROW(representation_from_json(bad), DataError);
  bad = j;
  bad["columns"][0] = "Hips:Xposition";
  EXPECT_THROW(representation_from_json(bad), DataError);
  bad = j;
  bad["skeleton"][1]["parent"] = 5;
  EXPECT_THROW(representation_from_json(bad), DataError);
}

TEST(ExpmapRepresentation, Errors) {
  TempDir tmp;
  const BvhMotion m = spinning_take();
  write_bvh(tmp.file("ref.bvh"), m);
  RepresentationOptions o;
  o.joints = {"Elbow"};
  std::string e = error_of([&] { create_representation(tmp.file("ref.bvh"), o); });
  EXPECT_NE(e.find("motion.joints"), std::string::npos) << e;
  EXPECT_NE(e.find("'Elbow'"), std::string::npos) << e;
  EXPECT_THROW(create_representation(tmp.file("ref.bvh"), o), ConfigError);
  o.joints = {"Arm", "Arm"};
  EXPECT_THROW(create_representation(tmp.file("ref.bvh"), o), ConfigError);
  o = RepresentationOptions{};
  o.root_position = "relative";
  e = error_of([&] { create_representation(tmp.file("ref.bvh"), o); });
  EXPECT_NE(e.find("motion.root_position"), std::string::npos) << e;

  const auto rep = create_representation(tmp.file("ref.bvh"), RepresentationOptions{});
  // A file on another skeleton.
  BvhMotion other = m;
  other.skeleton.joints[2].name = "Paw";
  write_bvh(tmp.file("other.bvh"), other);
  e = error_of([&] { rep->load(tmp.file("other.bvh"), 50); });
  EXPECT_NE(e.find("other.bvh"), std::string::npos) << e;
  EXPECT_NE(e.find("'Paw', expected 'Hand'"), std::string::npos) << e;
  other = m;
  other.skeleton.joints[1].channels = {Channel::kXrotation, Channel::kYrotation, Channel::kZrotation};
  write_bvh(tmp.file("other.bvh"), other);
  e = error_of([&] { rep->load(tmp.file("other.bvh"), 50); });
  EXPECT_NE(e.find("joint 'Arm' has channels Xrotation Yrotation Zrotation, expected Zrotation"), std::string::npos)
      << e;
  // A broken file: the BVH parser's line number comes through.
  write_file_atomically(tmp.file("broken.bvh"), "HIERARCHY\nROOT Hips\n{\n OFFSET 0 0\n}\n");
  e = error_of([&] { rep->load(tmp.file("broken.bvh"), 50); });
  EXPECT_NE(e.find("broken.bvh' line 5"), std::string::npos) << e;
  // No frames.
  BvhMotion empty = m;
  empty.frames.resize(0, 13);
  write_bvh(tmp.file("empty.bvh"), empty);
  EXPECT_THROW(rep->load(tmp.file("empty.bvh"), 50), DataError);
  // Saving: wrong format, wrong width, non-finite values.
  FrameMatrix x = rep->load(tmp.file("ref.bvh"), 50);
  EXPECT_THROW(rep->save(x, 50, tmp.file("x.c3d"), "c3d"), ConfigError);
  EXPECT_THROW(rep->save(x.leftCols(5), 50, tmp.file("x.bvh"), "bvh"), DataError);
  x(3, 4) = NAN;
  e = error_of([&] { rep->save(x, 50, tmp.file("x.bvh"), "bvh"); });
  EXPECT_NE(e.find("frame 3"), std::string::npos) << e;
  EXPECT_NE(e.find("Hips:expmap_y"), std::string::npos) << e;
  EXPECT_FALSE(std::filesystem::exists(tmp.file("x.bvh")));
}

}  // namespace
}  // namespace gesturegru::motion
