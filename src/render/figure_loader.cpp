#include "gesturegru/render/figure_loader.h"

#include <cmath>
#include <filesystem>
#include <fstream>

#include "gesturegru/motion/c3d.h"
#include "gesturegru/motion/expmap_representation.h"
#include "gesturegru/motion/kinematics.h"
#include "gesturegru/util/error.h"
#include "gesturegru/util/npy.h"
#include "gesturegru/util/text.h"

namespace gesturegru::render {

namespace {

namespace fs = std::filesystem;
using nlohmann::json;

int find_head(const motion::Skeleton& s) {
  int first = -1;  // the first whose name contains "head"
  for (std::size_t j = 0; j < s.joints.size(); ++j) {
    const std::string name = lowercase(s.joints[j].name);
    if (name == "head") return static_cast<int>(j);
    if (first < 0 && name.find("head") != std::string::npos) first = static_cast<int>(j);
  }
  return first;
}

// True when a strict ancestor of `joint` has "hand" in its name.
bool below_hand(const motion::Skeleton& s, int joint) {
  for (int p = s.joints[joint].parent; p >= 0; p = s.joints[p].parent) {
    if (lowercase(s.joints[p].name).find("hand") != std::string::npos) return true;
  }
  return false;
}

Figure markers_from_npy(const NpyArray& a, const json& side, const FigureLoadOptions& options, const std::string& path) {
  const std::int64_t F = a.shape[0], P = a.shape[1];
  std::vector<std::string> labels;
  if (side.contains("columns") && side["columns"].is_array() && side["columns"].size() == static_cast<std::size_t>(P)) {
    for (const auto& c : side["columns"]) labels.push_back(c.is_string() ? c.get<std::string>() : std::string());
  }  // else figure_from_markers names them "point<p>"
  if (!side.contains("fps") || !side["fps"].is_number()) {
    throw DataError("'" + npy_sidecar_path(path) + "': expected the frame rate as \"fps\" (a number)");
  }
  const Eigen::MatrixXd positions = Eigen::Map<const motion::FrameMatrix>(a.data.data(), F, 3 * P).cast<double>();
  return figure_from_markers(labels, positions, side["fps"].get<double>(), options.c3d_up, path);
}

Figure expmap_from_npy(const NpyArray& a, const json& side, const FigureLoadOptions& options, const std::string& path) {
  const auto [rows, cols] = npy_matrix_shape(a, path);
  if (side.value("representation", std::string()) == "markers") {
    throw DataError("'" + path + "': a marker-representation array (predict --format npy); render the .c3d that " +
                    "predict --format c3d writes instead");
  }
  std::string skeleton = options.skeleton;
  if (skeleton.empty() && side.contains("source") && side["source"].is_string() &&
      lower_extension(side["source"].get<std::string>()) == ".bvh") {
    skeleton = side["source"].get<std::string>();
  }
  if (skeleton.empty()) {
    throw DataError("'" + path + "': an exponential-map array needs its reference skeleton (--skeleton BVH); the " +
                    "sidecar names no BVH source");
  }
  double fps = 0;
  if (side.contains("fps") && side["fps"].is_number()) fps = side["fps"].get<double>();
  if (!(fps > 0)) throw DataError("'" + npy_sidecar_path(path) + "': expected a positive frame rate as \"fps\"");
  motion::RepresentationOptions o;
  try {
    if (side.contains("motion") && side["motion"].is_object()) {
      o.root_position = side["motion"].value("root_position", o.root_position);
      o.joints = side["motion"].value("joints", o.joints);
    }
  } catch (const json::exception& e) {
    throw DataError("'" + npy_sidecar_path(path) + "': expected \"motion\" {root_position, joints} strings: " +
                    e.what());
  }
  const motion::BvhMotion reference = motion::read_bvh(skeleton);
  const motion::ExpmapRepresentation rep(reference, o, skeleton);
  if (cols != rep.dim()) {
    throw DataError("'" + path + "': " + std::to_string(cols) + " columns, but the skeleton '" + skeleton +
                    "' with the sidecar's motion options has " + std::to_string(rep.dim()));
  }
  if (rows == 0) throw DataError("'" + path + "': no frames to draw");
  const motion::FrameMatrix frames = Eigen::Map<const motion::FrameMatrix>(a.data.data(), rows, cols);
  for (std::int64_t r = 0; r < rows; ++r) {
    for (std::int64_t c = 0; c < cols; ++c) {
      if (!std::isfinite(frames(r, c))) {
        throw DataError("'" + path + "': row " + std::to_string(r) + ", column " + std::to_string(c) + " ('" +
                        rep.column_names()[c] + "') is " + std::to_string(frames(r, c)) + ", expected a finite value");
      }
    }
  }
  return figure_from_bvh(rep.decode(frames, fps), path);
}

Figure load_npy(const std::string& path, const FigureLoadOptions& options) {
  const NpyArray a = read_npy(path);
  json side = json::object();
  if (std::ifstream(npy_sidecar_path(path)).good()) side = read_npy_sidecar(path);
  if (!side.is_object()) throw DataError("'" + npy_sidecar_path(path) + "': expected a JSON object");
  if (a.shape.size() == 3 && a.shape[2] == 3) return markers_from_npy(a, side, options, path);
  if (a.shape.size() > 2) {
    throw DataError("'" + path + "': expected frames x columns (exponential maps) or frames x points x 3, got rank " +
                    std::to_string(a.shape.size()));
  }
  return expmap_from_npy(a, side, options, path);
}

}  // namespace

void FigureLoadOptions::validate() const {
  if (c3d_up != "z" && c3d_up != "y") throw ConfigError("--c3d-up: expected z or y, got '" + c3d_up + "'");
}

Figure figure_from_bvh(const motion::BvhMotion& m, const std::string& source) {
  const motion::Skeleton& s = m.skeleton;
  const int F = m.num_frames(), J = static_cast<int>(s.joints.size());
  if (F == 0) throw DataError("'" + source + "': no frames to draw");
  if (J == 0) throw DataError("'" + source + "': the skeleton has no joints");
  if (!(m.frame_time > 0) || !std::isfinite(m.frame_time)) {
    throw DataError("'" + source + "': Frame Time " + std::to_string(m.frame_time) + ", expected > 0");
  }
  for (int f = 0; f < F; ++f) {
    for (const auto& joint : s.joints) {
      for (std::size_t c = 0; c < joint.channels.size(); ++c) {
        const double v = m.frames(f, joint.first_channel + static_cast<int>(c));
        if (!std::isfinite(v)) {
          throw DataError("'" + source + "': frame " + std::to_string(f) + ", channel " + joint.name + " " +
                          motion::channel_name(joint.channels[c]) + " is " + std::to_string(v) +
                          ", expected a finite value");
        }
      }
    }
  }
  Figure fig;
  fig.title = fs::path(source).stem().string();
  fig.fps = m.fps();
  const int head = find_head(s);
  // Head circle: around the middle of the head's bone to its End Site, else to its first child.
  int head_child = -1;
  if (head >= 0 && !s.joints[head].has_end_site) {
    const auto children = s.children(head);
    if (!children.empty()) head_child = children.front();
  }
  const bool head_uses_end = head >= 0 && s.joints[head].has_end_site;
  // Points: joints 0..J-1, then End Sites (not the head's, which the circle replaces), then the
  // head's centre.
  auto add_point = [&fig](const std::string& name, Side side) {
    fig.point_names.push_back(name);
    fig.sides.push_back(side);
    return static_cast<int>(fig.point_names.size()) - 1;
  };
  std::vector<int> end_point(J, -1);
  for (int j = 0; j < J; ++j) add_point(s.joints[j].name, side_of(s.joints[j].name));
  for (int j = 0; j < J; ++j) {
    if (s.joints[j].has_end_site && !(head_uses_end && j == head)) {
      end_point[j] = add_point(s.joints[j].name + " End Site", side_of(s.joints[j].name));
    }
  }
  if (head >= 0 && (head_uses_end || head_child >= 0)) {
    fig.head = add_point(s.joints[head].name + " centre", Side::kCentre);
  }
  for (int j = 0; j < J; ++j) {
    const int p = s.joints[j].parent;
    if (p >= 0) fig.bones.push_back({p, j, below_hand(s, p)});
    if (end_point[j] >= 0) fig.bones.push_back({j, end_point[j], below_hand(s, j)});
  }
  const int P = static_cast<int>(fig.point_names.size());
  fig.points.resize(F, 3 * P);
  const motion::ForwardKinematics fk(s);
  motion::WorldPose pose;
  double head_length = 0;
  Eigen::VectorXd channels(m.frames.cols());  // C: one frame (frames is column-major)
  for (int f = 0; f < F; ++f) {
    channels = m.frames.row(f).transpose();
    fk.compute(channels.data(), &pose);
    for (int j = 0; j < J; ++j) {
      fig.points.block<1, 3>(f, 3 * j) = pose.position[j].transpose();
      if (end_point[j] >= 0) fig.points.block<1, 3>(f, 3 * end_point[j]) = pose.end_site[j].transpose();
    }
    if (fig.head >= 0) {
      const Eigen::Vector3d top = head_uses_end ? pose.end_site[head] : pose.position[head_child];
      fig.points.block<1, 3>(f, 3 * fig.head) = (0.5 * (pose.position[head] + top)).transpose();
      if (f == 0) head_length = (top - pose.position[head]).norm();
    }
  }
  fig.head_radius = 0.5 * head_length;
  if (fig.head >= 0 && !(fig.head_radius > 0)) fig.head = -1;
  return fig;
}

Figure figure_from_markers(const std::vector<std::string>& labels, const Eigen::MatrixXd& positions, double rate,
                           const std::string& up, const std::string& source) {
  const int F = static_cast<int>(positions.rows()), P = static_cast<int>(positions.cols() / 3);
  if (F == 0) throw DataError("'" + source + "': no frames to draw");
  if (P == 0) throw DataError("'" + source + "': no points to draw");
  if (!(rate > 0) || !std::isfinite(rate)) {
    throw DataError("'" + source + "': point rate " + std::to_string(rate) + " Hz, expected > 0");
  }
  if (up != "z" && up != "y") throw ConfigError("up axis: expected z or y, got '" + up + "'");
  Figure fig;
  fig.title = fs::path(source).stem().string();
  fig.fps = rate;
  fig.points.resize(F, 3 * P);
  bool any = false;
  for (int f = 0; f < F; ++f) {
    for (int p = 0; p < P; ++p) {
      const Eigen::Vector3d v = positions.block<1, 3>(f, 3 * p).transpose();
      for (int k = 0; k < 3; ++k) {
        if (std::isinf(v[k])) {
          throw DataError("'" + source + "': frame " + std::to_string(f) + ", point " + std::to_string(p) +
                          " is infinite, expected a finite value or NaN (invalid)");
        }
      }
      any = any || v.allFinite();
      // Z up (C3D): world (x, y, z) = (x, z, -y), a rotation that keeps the axes right-handed.
      const Eigen::Vector3d w = up == "z" ? Eigen::Vector3d(v.x(), v.z(), -v.y()) : v;
      fig.points.block<1, 3>(f, 3 * p) = w.transpose();
    }
  }
  if (!any) throw DataError("'" + source + "': no valid point in any frame");
  for (int p = 0; p < P; ++p) {
    fig.point_names.push_back(p < static_cast<int>(labels.size()) ? labels[p] : "point" + std::to_string(p));
    fig.sides.push_back(side_of(fig.point_names.back()));
  }
  return fig;
}

Figure load_figure(const std::string& path, const FigureLoadOptions& options) {
  options.validate();
  const std::string e = lower_extension(path);
  if (e == ".bvh") return figure_from_bvh(motion::read_bvh(path), path);
  if (e == ".c3d") {
    const motion::c3d::File f = motion::c3d::read_c3d(path);  // positions NaN where invalid
    return figure_from_markers(f.point_labels, f.points.positions, f.point_rate, options.c3d_up, path);
  }
  if (e == ".npy") return load_npy(path, options);
  throw DataError("'" + path + "': expected a .bvh, .c3d or .npy motion file");
}

}  // namespace gesturegru::render
