// The model's view of motion: one float vector per frame at the model's frame rate, with a name
// per column, and the way back to a file on the reference skeleton (BVH) or marker set (C3D).
// A representation serialises to JSON so that a checkpoint carries everything predict needs.
#pragma once

#include <Eigen/Core>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "gesturegru/util/options.h"

namespace gesturegru::motion {

// Frames x dims, row f = frame f. Float: this is the model's input.
using FrameMatrix = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

class MotionRepresentation {
 public:
  virtual ~MotionRepresentation() = default;
  // "expmap" (BVH: root position + per-joint exponential maps) or "markers" (C3D).
  virtual std::string kind() const = 0;
  virtual int dim() const = 0;
  virtual const std::vector<std::string>& column_names() const = 0;

  // Reads a motion file (BVH or C3D as the kind allows), resampled to `fps`; DataError naming the
  // file and place on bad input (NaN, too few frames, wrong skeleton for this representation).
  virtual FrameMatrix load(const std::string& path, double fps) const = 0;

  // Writes frames (at `fps`) to `path` in `format` ("bvh", "c3d"); atomically. ConfigError when
  // this representation cannot be written in that format.
  virtual void save(const FrameMatrix& frames, double fps, const std::string& path,
                    const std::string& format) const = 0;
  virtual std::vector<std::string> formats() const = 0;

  // Everything needed to rebuild this object (options, reference skeleton or marker labels).
  virtual nlohmann::json to_json() const = 0;
};

// How a corpus's files become model vectors; config keys "motion.*".
struct RepresentationOptions {
  // "absolute" keeps the root's position channels, "velocity" stores per-frame root displacement
  // (integrated back on output), "none" drops them; rotations of the root are always kept.
  std::string root_position = "absolute";
  // BVH joints whose rotations the model sees (e.g. the upper body); empty means every joint with
  // rotation channels. Joints left out are held at the reference pose on output.
  std::vector<std::string> joints;
  // C3D markers the model sees; empty means all.
  std::vector<std::string> markers;
  // C3D: positions are taken relative to this marker (empty: relative to the centroid of all).
  std::string root_marker;

  static constexpr const char* kSection = "motion";
  // Registers every field's key "motion.<field>" with its choices and help (util/options.h).
  // Joint and marker names are checked against the reference file by create_representation.
  static void register_options(util::OptionRegistry<RepresentationOptions>& r);
};

// RepresentationOptions::root_position as a value: "absolute" / "velocity" / "none"; ConfigError
// naming motion.root_position otherwise.
enum class RootPosition { kAbsolute, kVelocity, kNone };
RootPosition parse_root_position(const std::string& text);
const char* to_string(RootPosition mode);

// Builds the representation from a reference file (its skeleton or marker set): BVH -> "expmap",
// C3D -> "markers". ConfigError naming the option for unknown joints/markers.
std::unique_ptr<MotionRepresentation> create_representation(const std::string& reference_path,
                                                            const RepresentationOptions& options);

// The two kinds (implemented in expmap_representation.cpp and c3d_markers.cpp).
std::unique_ptr<MotionRepresentation> make_expmap_representation(const std::string& reference_bvh,
                                                                 const RepresentationOptions& options);
std::unique_ptr<MotionRepresentation> make_marker_representation(const std::string& reference_c3d,
                                                                 const RepresentationOptions& options);
std::unique_ptr<MotionRepresentation> expmap_representation_from_json(const nlohmann::json& description);
std::unique_ptr<MotionRepresentation> marker_representation_from_json(const nlohmann::json& description);

// Rebuilds from to_json(); DataError on an unknown kind or malformed description.
std::unique_ptr<MotionRepresentation> representation_from_json(const nlohmann::json& description);

}  // namespace gesturegru::motion
