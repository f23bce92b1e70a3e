// BVH motion files: the skeleton (HIERARCHY) and the raw channel values (MOTION), exactly as in
// the file. Rotation conversion lives in rotation.h, the model's view of a take in representation.h.
#pragma once

#include <Eigen/Core>
#include <string>
#include <string_view>
#include <vector>

namespace gesturegru::motion {

enum class Channel { kXposition, kYposition, kZposition, kXrotation, kYrotation, kZrotation };
// Channel's values (0 .. kChannelCount-1): X, Y, Z positions, then X, Y, Z rotations.
constexpr int kChannelCount = static_cast<int>(Channel::kZrotation) + 1;

// "Xposition" ... "Zrotation".
const char* channel_name(Channel c);
bool is_rotation(Channel c);

struct Joint {
  std::string name;               // any non-space characters ("mixamorig:Hips")
  int parent = -1;                // index into Skeleton::joints, -1 for the root
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();
  std::vector<Channel> channels;  // any subset and order of the six, as listed in the file
  int first_channel = 0;          // column of channels[0] in BvhMotion::frames
  bool has_end_site = false;
  Eigen::Vector3d end_site = Eigen::Vector3d::Zero();
};

// Joints in depth-first file order (parents before children).
struct Skeleton {
  std::vector<Joint> joints;
  int num_channels() const;
  int find(std::string_view name) const;  // -1 when absent
  std::vector<int> children(int joint) const;
};

struct BvhMotion {
  Skeleton skeleton;
  double frame_time = 1.0 / 50.0;  // seconds
  Eigen::MatrixXd frames;          // F x C: channel values in file order; degrees, file units
  long long declared_frames = -1;  // "Frames:" as read (-1: not read from a file)
  double fps() const { return 1.0 / frame_time; }
  int num_frames() const { return static_cast<int>(frames.rows()); }
};

// How strictly the MOTION header is taken.
struct BvhReadOptions {
  // Read as many frame lines as the file holds whatever "Frames:" says (a header that lies, as
  // BEAT caches written at a lower rate than declared have); the declared count is then kept in
  // BvhMotion::declared_frames for the caller to report. false: a count that does not match the
  // lines is a DataError.
  bool frames_as_found = false;
};

// Parse errors are DataError naming `source` (the path), the line and what was expected.
BvhMotion parse_bvh(std::string_view text, const std::string& source, const BvhReadOptions& options = {});
BvhMotion read_bvh(const std::string& path, const BvhReadOptions& options = {});

// Writes with enough digits for an exact read -> write -> read round trip; atomically.
std::string format_bvh(const BvhMotion& motion);
void write_bvh(const std::string& path, const BvhMotion& motion);
// The two parts of format_bvh, for a file written as its frames become known: everything up to
// and including the "Frame Time:" line (with `frames_text` after "Frames: "), then frame lines
// (F x C channel values, file order) appended to `out`.
std::string format_bvh_header(const Skeleton& skeleton, double frame_time, const std::string& frames_text);
void append_bvh_frames(std::string& out, const Eigen::MatrixXd& frames);

}  // namespace gesturegru::motion
