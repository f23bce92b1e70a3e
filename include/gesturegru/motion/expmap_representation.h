// The "expmap" motion representation (Martinez et al.): per frame, the root's position channels
// (absolute, per-frame displacement, or none) followed by a 3-vector exponential map for each
// selected joint, in skeleton order; the reference BVH fixes the skeleton and the reference pose
// (its first frame) that output holds unselected channels at. Columns, options and the decoding
// rules: docs/motion.md ("The expmap representation").
#pragma once

#include <array>
#include <memory>
#include <string>
#include <vector>

#include "gesturegru/motion/bvh.h"
#include "gesturegru/motion/representation.h"

namespace gesturegru::motion {

class ExpmapRepresentation : public MotionRepresentation {
 public:
  // `reference` supplies the skeleton and (its first frame) the reference pose; `source` names it
  // in messages. ConfigError naming motion.joints / motion.root_position for bad options.
  ExpmapRepresentation(const BvhMotion& reference, const RepresentationOptions& options, std::string source);

  std::string kind() const override { return "expmap"; }
  int dim() const override { return static_cast<int>(columns_.size()); }
  const std::vector<std::string>& column_names() const override { return columns_; }
  FrameMatrix load(const std::string& path, double fps) const override;
  void save(const FrameMatrix& frames, double fps, const std::string& path, const std::string& format) const override;
  std::vector<std::string> formats() const override { return {"bvh"}; }
  nlohmann::json to_json() const override;
  static std::unique_ptr<ExpmapRepresentation> from_json(const nlohmann::json& description);

  // In-memory forms of load and save. `motion` must have the reference skeleton (DataError naming
  // `source` otherwise); it is resampled from its own rate to `fps`.
  FrameMatrix encode(const BvhMotion& motion, double fps, const std::string& source) const;
  // Frames at `fps` back to a complete BVH take on the reference skeleton.
  BvhMotion decode(const FrameMatrix& frames, double fps) const;
  // What decoding carries from one frame to the next: the integrated root position ("velocity")
  // and each selected joint's previous Euler angles (radians; the unwrapping's continuity).
  struct DecodeState {
    std::vector<double> root;                  // root position channels, file order
    std::vector<std::array<double, 3>> angles;  // selected joints, skeleton order
  };
  DecodeState initial_decode_state() const;  // as before the first frame: the reference pose
  // decode() of a take in pieces: each piece continues from `state` and leaves it after its last
  // frame, so the pieces' frames are those of decode() of the whole take, bit for bit.
  BvhMotion decode(const FrameMatrix& frames, double fps, DecodeState& state) const;
  // The same into `channels` (frames x BVH channels, file order; resized only when its shape
  // differs), for a stream that decodes piece after piece into one buffer.
  void decode_channels(const FrameMatrix& frames, DecodeState& state, Eigen::MatrixXd& channels) const;
  // DataError naming `source` when `skeleton` differs from the reference (names, parents, channels).
  void check_skeleton(const Skeleton& skeleton, const std::string& source) const;

  const Skeleton& skeleton() const { return skeleton_; }
  const std::vector<int>& selected_joints() const { return selected_; }

 private:
  Skeleton skeleton_;
  Eigen::VectorXd reference_pose_;  // C: channel values of the reference pose
  double reference_frame_time_ = 1.0 / 50.0;
  RepresentationOptions options_;
  std::string source_;
  RootPosition root_mode_ = RootPosition::kAbsolute;
  std::vector<int> root_position_channels_;  // columns of the root's position channels, file order
  std::vector<int> selected_;                // joints with exp maps, skeleton order
  std::vector<std::string> columns_;
};

}  // namespace gesturegru::motion
