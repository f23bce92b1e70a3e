#include "gesturegru/motion/expmap_representation.h"

#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <set>

#include "gesturegru/motion/resample.h"
#include "gesturegru/motion/rotation.h"
#include "gesturegru/util/error.h"
#include "gesturegru/util/text.h"

namespace gesturegru::motion {

ExpmapRepresentation::ExpmapRepresentation(const BvhMotion& reference, const RepresentationOptions& options,
                                           std::string source)
    : skeleton_(reference.skeleton),
      reference_frame_time_(reference.frame_time),
      options_(options),
      source_(std::move(source)),
      root_mode_(parse_root_position(options.root_position)) {
  if (skeleton_.joints.empty()) throw DataError("'" + source_ + "': reference skeleton has no joints");
  const int C = skeleton_.num_channels();
  reference_pose_ = reference.num_frames() > 0 ? Eigen::VectorXd(reference.frames.row(0).transpose())
                                               : Eigen::VectorXd(Eigen::VectorXd::Zero(C));
  if (reference_pose_.size() != C) {
    throw DataError("'" + source_ + "': reference pose has " + std::to_string(reference_pose_.size()) +
                    " values for " + std::to_string(C) + " channels");
  }
  // Names are column keys and the way files are matched: they must be unique.
  std::set<std::string> names;
  for (const Joint& j : skeleton_.joints) {
    if (!names.insert(j.name).second) {
      throw DataError("'" + source_ + "': joint name '" + j.name + "' appears twice in the reference skeleton");
    }
  }

  const Joint& root = skeleton_.joints[0];
  if (root_mode_ != RootPosition::kNone) {
    for (size_t k = 0; k < root.channels.size(); ++k) {
      if (!is_rotation(root.channels[k])) {
        root_position_channels_.push_back(root.first_channel + static_cast<int>(k));
        columns_.push_back(root.name + ":" + channel_name(root.channels[k]) +
                           (root_mode_ == RootPosition::kVelocity ? "_delta" : ""));
      }
    }
  }

  auto has_rotation = [](const Joint& j) {
    return std::any_of(j.channels.begin(), j.channels.end(), [](Channel c) { return is_rotation(c); });
  };
  std::vector<bool> chosen(skeleton_.joints.size(), false);
  if (options.joints.empty()) {
    for (size_t j = 0; j < skeleton_.joints.size(); ++j) chosen[j] = has_rotation(skeleton_.joints[j]);
  } else {
    for (const std::string& name : options.joints) {
      const int j = skeleton_.find(name);
      if (j < 0) {
        std::string known;
        for (size_t k = 0; k < skeleton_.joints.size() && k < 80; ++k) known += (k ? ", " : "") + skeleton_.joints[k].name;
        throw ConfigError("motion.joints: no joint '" + name + "' in reference '" + source_ + "' (joints: " + known + ")");
      }
      if (!has_rotation(skeleton_.joints[j])) {
        throw ConfigError("motion.joints: joint '" + name + "' of '" + source_ + "' has no rotation channels");
      }
      if (chosen[j]) throw ConfigError("motion.joints: joint '" + name + "' listed twice");
      chosen[j] = true;
    }
    chosen[0] = has_rotation(root);  // the root's rotation is always part of the representation
  }
  for (size_t j = 0; j < skeleton_.joints.size(); ++j) {
    if (!chosen[j]) continue;
    selected_.push_back(static_cast<int>(j));
    for (const char* axis : {"x", "y", "z"}) columns_.push_back(skeleton_.joints[j].name + ":expmap_" + axis);
  }
  if (columns_.empty()) {
    throw ConfigError("motion: the representation of '" + source_ + "' has no columns (no rotation channels and "
                      "no root position selected)");
  }
}

void ExpmapRepresentation::check_skeleton(const Skeleton& skeleton, const std::string& source) const {
  const std::string where = "'" + source + "': skeleton differs from the reference '" + source_ + "': ";
  const size_t n = std::min(skeleton.joints.size(), skeleton_.joints.size());
  for (size_t j = 0; j < n; ++j) {
    const Joint& a = skeleton.joints[j];
    const Joint& b = skeleton_.joints[j];
    if (a.name != b.name) {
      throw DataError(where + "joint " + std::to_string(j) + " is '" + a.name + "', expected '" + b.name + "'");
    }
    if (a.parent != b.parent) {
      throw DataError(where + "joint '" + a.name + "' has parent " +
                      (a.parent < 0 ? std::string("(none)") : "'" + skeleton.joints[a.parent].name + "'") +
                      ", expected " +
                      (b.parent < 0 ? std::string("(none)") : "'" + skeleton_.joints[b.parent].name + "'"));
    }
    if (a.channels != b.channels) {
      auto list = [](const Joint& j) {
        std::string s;
        for (Channel c : j.channels) s += std::string(s.empty() ? "" : " ") + channel_name(c);
        return s.empty() ? std::string("(none)") : s;
      };
      throw DataError(where + "joint '" + a.name + "' has channels " + list(a) + ", expected " + list(b));
    }
  }
  if (skeleton.joints.size() != skeleton_.joints.size()) {
    throw DataError(where + std::to_string(skeleton.joints.size()) + " joints, expected " +
                    std::to_string(skeleton_.joints.size()));
  }
}

FrameMatrix ExpmapRepresentation::encode(const BvhMotion& motion, double fps, const std::string& source) const {
  check_skeleton(motion.skeleton, source);
  const int F = motion.num_frames();
  if (F < 1) throw DataError("'" + source + "': no frames");
  const ResampleGrid grid = make_resample_grid(F, motion.fps(), fps);
  const int N = grid.frames_out;
  FrameMatrix out(N, dim());
  int col = 0;

  // Root position: linear interpolation, then per-frame displacement for "velocity".
  if (!root_position_channels_.empty()) {
    Eigen::MatrixXd pos(F, static_cast<Eigen::Index>(root_position_channels_.size()));
    for (size_t k = 0; k < root_position_channels_.size(); ++k) pos.col(k) = motion.frames.col(root_position_channels_[k]);
    const Eigen::MatrixXd p = resample_linear<double>(pos, grid);  // N x P
    for (Eigen::Index k = 0; k < p.cols(); ++k, ++col) {
      for (int n = 0; n < N; ++n) {
        const double v = root_mode_ == RootPosition::kVelocity ? (n == 0 ? 0.0 : p(n, k) - p(n - 1, k)) : p(n, k);
        out(n, col) = static_cast<float>(v);
      }
    }
  }

  // Rotations: Euler (file order) -> quaternion track -> slerp onto the grid -> exp map,
  // each frame's vector the equivalent one nearest the previous frame's.
  std::vector<Quaternion<double>> track(static_cast<size_t>(F));
  for (int j : selected_) {
    const Joint& joint = skeleton_.joints[j];
    const JointChannelLayout l = JointChannelLayout::of_joint(joint);
    for (int f = 0; f < F; ++f) {
      double a[3];
      for (int i = 0; i < l.order.size; ++i) a[i] = deg2rad(motion.frames(f, joint.first_channel + l.rotation_column[i]));
      track[f] = euler_to_quaternion(l.order, a);
    }
    const std::vector<Quaternion<double>> q = grid.identity ? track : resample_slerp(track, grid);
    Vector3<double> prev = Vector3<double>::Zero();
    for (int n = 0; n < N; ++n) {
      Vector3<double> r = quaternion_to_expmap(q[n]);
      if (n > 0) r = nearest_equivalent_expmap(r, prev);
      for (int i = 0; i < 3; ++i) out(n, col + i) = static_cast<float>(r[i]);
      prev = r;
    }
    col += 3;
  }
  return out;
}

ExpmapRepresentation::DecodeState ExpmapRepresentation::initial_decode_state() const {
  DecodeState state;
  for (int c : root_position_channels_) state.root.push_back(reference_pose_[c]);
  for (int j : selected_) {
    const Joint& joint = skeleton_.joints[j];
    const JointChannelLayout l = JointChannelLayout::of_joint(joint);
    std::array<double, 3> prev = {0, 0, 0};  // continuity starts from the reference pose's angles
    for (int i = 0; i < l.order.size; ++i) prev[i] = deg2rad(reference_pose_[joint.first_channel + l.rotation_column[i]]);
    state.angles.push_back(prev);
  }
  return state;
}

BvhMotion ExpmapRepresentation::decode(const FrameMatrix& frames, double fps) const {
  DecodeState state = initial_decode_state();
  return decode(frames, fps, state);
}

BvhMotion ExpmapRepresentation::decode(const FrameMatrix& frames, double fps, DecodeState& state) const {
  if (!(fps > 0) || !std::isfinite(fps)) throw ConfigError("expmap output: frame rate must be positive and finite");
  BvhMotion out;
  out.skeleton = skeleton_;
  out.frame_time = 1.0 / fps;
  decode_channels(frames, state, out.frames);
  return out;
}

void ExpmapRepresentation::decode_channels(const FrameMatrix& frames, DecodeState& state, Eigen::MatrixXd& channels) const {
  if (frames.cols() != dim()) {
    throw DataError("expmap output: frames have " + std::to_string(frames.cols()) + " columns, the representation " +
                    std::to_string(dim()));
  }
  const Eigen::Index N = frames.rows();
  for (Eigen::Index n = 0; n < N; ++n) {
    for (Eigen::Index c = 0; c < frames.cols(); ++c) {
      if (!std::isfinite(frames(n, c))) {
        throw DataError("expmap output: non-finite value at frame " + std::to_string(n) + ", column '" +
                        columns_[static_cast<size_t>(c)] + "'");
      }
    }
  }
  if (channels.rows() != N || channels.cols() != reference_pose_.size()) channels.resize(N, reference_pose_.size());
  channels.rowwise() = reference_pose_.transpose();
  int col = 0;
  for (size_t k = 0; k < root_position_channels_.size(); ++k, ++col) {
    const int c = root_position_channels_[k];
    double& p = state.root[k];
    for (Eigen::Index n = 0; n < N; ++n) {
      if (root_mode_ == RootPosition::kVelocity) {
        p += frames(n, col);  // integrate displacements from the reference position
        channels(n, c) = p;
      } else {
        channels(n, c) = frames(n, col);
      }
    }
  }
  for (size_t s = 0; s < selected_.size(); ++s) {
    const Joint& joint = skeleton_.joints[selected_[s]];
    const JointChannelLayout l = JointChannelLayout::of_joint(joint);
    double* prev = state.angles[s].data();  // continuity from the frame before
    for (Eigen::Index n = 0; n < N; ++n) {
      const Vector3<double> r(frames(n, col), frames(n, col + 1), frames(n, col + 2));
      double a[3];
      matrix_to_euler_unwrapped(l.order, expmap_to_matrix(r), prev, a);
      for (int i = 0; i < l.order.size; ++i) {
        channels(n, joint.first_channel + l.rotation_column[i]) = rad2deg(a[i]);
        prev[i] = a[i];
      }
    }
    col += 3;
  }
}

FrameMatrix ExpmapRepresentation::load(const std::string& path, double fps) const {
  return encode(read_bvh(path), fps, path);
}

void ExpmapRepresentation::save(const FrameMatrix& frames, double fps, const std::string& path,
                                const std::string& format) const {
  if (lowercase(format) != "bvh") {
    throw ConfigError("the expmap representation writes only 'bvh', not '" + format + "' (output " + path + ")");
  }
  write_bvh(path, decode(frames, fps));
}

nlohmann::json ExpmapRepresentation::to_json() const {
  nlohmann::json joints = nlohmann::json::array();
  for (const Joint& j : skeleton_.joints) {
    nlohmann::json channels = nlohmann::json::array();
    for (Channel c : j.channels) channels.push_back(channel_name(c));
    nlohmann::json jj = {{"name", j.name},
                         {"parent", j.parent},
                         {"offset", {j.offset.x(), j.offset.y(), j.offset.z()}},
                         {"channels", channels}};
    jj["end_site"] = j.has_end_site ? nlohmann::json{j.end_site.x(), j.end_site.y(), j.end_site.z()} : nlohmann::json();
    joints.push_back(jj);
  }
  return {{"kind", "expmap"},
          {"version", 1},
          {"reference", source_},
          {"reference_frame_time", reference_frame_time_},
          {"options", {{"root_position", options_.root_position}, {"joints", options_.joints}}},
          {"skeleton", joints},
          {"reference_pose", std::vector<double>(reference_pose_.data(), reference_pose_.data() + reference_pose_.size())},
          {"columns", columns_}};
}

namespace {

[[noreturn]] void bad_description(const std::string& what) {
  throw DataError("expmap representation description: " + what);
}

const nlohmann::json& member(const nlohmann::json& j, const char* key, const std::string& where) {
  if (!j.is_object() || !j.contains(key)) bad_description(where + ": missing \"" + key + "\"");
  return j[key];
}

double number_at(const nlohmann::json& j, const std::string& where) {
  if (!j.is_number()) bad_description(where + ": expected a number");
  const double v = j.get<double>();
  if (!std::isfinite(v)) bad_description(where + ": expected a finite number");
  return v;
}

Eigen::Vector3d vector_at(const nlohmann::json& j, const std::string& where) {
  if (!j.is_array() || j.size() != 3) bad_description(where + ": expected an array of 3 numbers");
  return {number_at(j[0], where), number_at(j[1], where), number_at(j[2], where)};
}

// skeleton[i] of a description; `cursor` is the joint's first channel and moves past its channels.
Joint joint_from_json(const nlohmann::json& jj, size_t i, int* cursor) {
  const std::string where = "skeleton[" + std::to_string(i) + "]";
  Joint joint;
  const nlohmann::json& name = member(jj, "name", where);
  if (!name.is_string() || name.get<std::string>().empty()) bad_description(where + ".name: expected a non-empty string");
  joint.name = name.get<std::string>();
  const nlohmann::json& parent = member(jj, "parent", where);
  if (!parent.is_number_integer()) bad_description(where + ".parent: expected an integer");
  joint.parent = parent.get<int>();
  if ((i == 0) != (joint.parent < 0) || joint.parent >= static_cast<int>(i) || joint.parent < -1) {
    bad_description(where + ".parent: expected -1 for the first joint and an earlier joint otherwise");
  }
  joint.offset = vector_at(member(jj, "offset", where), where + ".offset");
  const nlohmann::json& channels = member(jj, "channels", where);
  if (!channels.is_array() || channels.size() > 6) bad_description(where + ".channels: expected an array of up to 6 names");
  for (const auto& c : channels) {
    int k = 0;  // the channel's index in the Channel enum
    while (k < kChannelCount && !(c.is_string() && c.get<std::string>() == channel_name(static_cast<Channel>(k)))) {
      ++k;
    }
    if (k == kChannelCount) bad_description(where + ".channels: unknown channel " + c.dump());
    const Channel ch = static_cast<Channel>(k);
    if (std::find(joint.channels.begin(), joint.channels.end(), ch) != joint.channels.end()) {
      bad_description(where + ".channels: " + channel_name(ch) + " listed twice");
    }
    joint.channels.push_back(ch);
  }
  joint.first_channel = *cursor;
  *cursor += static_cast<int>(joint.channels.size());
  const nlohmann::json& end = member(jj, "end_site", where);
  if (!end.is_null()) {
    joint.has_end_site = true;
    joint.end_site = vector_at(end, where + ".end_site");
  }
  return joint;
}

// The reference motion of a description: its skeleton and the one reference pose.
BvhMotion reference_from_json(const nlohmann::json& d) {
  BvhMotion reference;
  const nlohmann::json& joints = member(d, "skeleton", "top level");
  if (!joints.is_array() || joints.empty()) bad_description("\"skeleton\": expected a non-empty array of joints");
  int cursor = 0;
  for (size_t i = 0; i < joints.size(); ++i) reference.skeleton.joints.push_back(joint_from_json(joints[i], i, &cursor));
  const nlohmann::json& pose = member(d, "reference_pose", "top level");
  if (!pose.is_array() || static_cast<int>(pose.size()) != cursor) {
    bad_description("\"reference_pose\": expected " + std::to_string(cursor) + " numbers (one per channel)");
  }
  reference.frames.resize(1, cursor);
  for (int c = 0; c < cursor; ++c) reference.frames(0, c) = number_at(pose[c], "reference_pose[" + std::to_string(c) + "]");
  reference.frame_time = number_at(member(d, "reference_frame_time", "top level"), "reference_frame_time");
  if (!(reference.frame_time > 0)) bad_description("reference_frame_time: expected a positive number");
  return reference;
}

RepresentationOptions options_from_json(const nlohmann::json& d) {
  const nlohmann::json& o = member(d, "options", "top level");
  RepresentationOptions options;
  const nlohmann::json& rp = member(o, "root_position", "options");
  if (!rp.is_string()) bad_description("options.root_position: expected a string");
  options.root_position = rp.get<std::string>();
  const nlohmann::json& sel = member(o, "joints", "options");
  if (!sel.is_array()) bad_description("options.joints: expected an array of joint names");
  for (const auto& s : sel) {
    if (!s.is_string()) bad_description("options.joints: expected strings");
    options.joints.push_back(s.get<std::string>());
  }
  return options;
}

}  // namespace

std::unique_ptr<ExpmapRepresentation> ExpmapRepresentation::from_json(const nlohmann::json& d) {
  if (!d.is_object() || d.value("kind", "") != "expmap") bad_description("expected an object with \"kind\": \"expmap\"");
  if (!member(d, "version", "top level").is_number_integer() || d["version"].get<int>() != 1) {
    bad_description("unsupported \"version\" (expected 1)");
  }
  const BvhMotion reference = reference_from_json(d);
  const RepresentationOptions options = options_from_json(d);
  std::string source = d.contains("reference") && d["reference"].is_string() ? d["reference"].get<std::string>()
                                                                              : "(description)";
  std::unique_ptr<ExpmapRepresentation> rep;
  try {
    rep = std::make_unique<ExpmapRepresentation>(reference, options, source);
  } catch (const ConfigError& e) {
    bad_description(e.what());
  }
  if (d.contains("columns")) {
    const nlohmann::json& cols = d["columns"];
    if (!cols.is_array() || cols.size() != rep->columns_.size()) {
      bad_description("\"columns\" do not match the rebuilt representation (" + std::to_string(rep->columns_.size()) +
                      " columns)");
    }
    for (size_t i = 0; i < cols.size(); ++i) {
      if (!cols[i].is_string() || cols[i].get<std::string>() != rep->columns_[i]) {
        bad_description("columns[" + std::to_string(i) + "] is " + cols[i].dump() + ", rebuilt '" + rep->columns_[i] + "'");
      }
    }
  }
  return rep;
}

std::unique_ptr<MotionRepresentation> make_expmap_representation(const std::string& reference_bvh,
                                                                 const RepresentationOptions& options) {
  return std::make_unique<ExpmapRepresentation>(read_bvh(reference_bvh), options, reference_bvh);
}

std::unique_ptr<MotionRepresentation> expmap_representation_from_json(const nlohmann::json& description) {
  return ExpmapRepresentation::from_json(description);
}

}  // namespace gesturegru::motion
