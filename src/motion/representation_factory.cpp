#include "gesturegru/motion/representation.h"
#include "gesturegru/util/error.h"
#include "gesturegru/util/text.h"

#include <iterator>

namespace gesturegru::motion {

namespace {
constexpr const char* kRootPositionNames[] = {"absolute", "velocity", "none"};  // in enum order
}  // namespace

void RepresentationOptions::register_options(util::OptionRegistry<RepresentationOptions>& r) {
  using M = RepresentationOptions;
  r.field("root_position", &M::root_position, "root translation as the model sees it",
          util::one_of({std::begin(kRootPositionNames), std::end(kRootPositionNames)}));
  r.field("joints", &M::joints, "BVH joints the model sees (empty: all rotating joints)");
  r.field("markers", &M::markers, "C3D markers the model sees (empty: all)");
  r.field("root_marker", &M::root_marker, "C3D marker positions are relative to (empty: centroid)");
}

RootPosition parse_root_position(const std::string& text) {
  for (int i = 0; i < static_cast<int>(std::size(kRootPositionNames)); ++i) {
    if (text == kRootPositionNames[i]) return static_cast<RootPosition>(i);
  }
  throw ConfigError("motion.root_position: unknown value '" + text + "' (expected absolute, velocity or none)");
}

const char* to_string(RootPosition mode) { return kRootPositionNames[static_cast<int>(mode)]; }

std::unique_ptr<MotionRepresentation> create_representation(const std::string& reference_path,
                                                            const RepresentationOptions& options) {
  const std::string ext = lower_extension(reference_path);
  if (ext == ".bvh") return make_expmap_representation(reference_path, options);
  if (ext == ".c3d") return make_marker_representation(reference_path, options);
  throw DataError("'" + reference_path + "': unknown motion file type (expected .bvh or .c3d)");
}

std::unique_ptr<MotionRepresentation> representation_from_json(const nlohmann::json& description) {
  if (!description.is_object() || !description.contains("kind") || !description["kind"].is_string()) {
    throw DataError("motion representation description: expected an object with a string \"kind\"");
  }
  const std::string kind = description["kind"];
  if (kind == "expmap") return expmap_representation_from_json(description);
  if (kind == "markers") return marker_representation_from_json(description);
  throw DataError("motion representation description: unknown kind \"" + kind +
                  "\" (expected \"expmap\" or \"markers\")");
}

}  // namespace gesturegru::motion
