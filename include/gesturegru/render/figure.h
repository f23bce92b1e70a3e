// What the renderer draws of one motion file: a set of named points over time (joints, End Sites
// or markers) in a Y-up world, the bones between them, and which point is the head. Built from a
// BVH by forward kinematics or from C3D markers (figure_loader.h); positions at any time by linear
// interpolation between frames.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

namespace gesturegru::render {

// Side of the body, for colour (from the name: "left" / "right" anywhere in it, any case).
enum class Side { kCentre, kLeft, kRight };

struct Bone {
  int from = 0;        // point indices
  int to = 0;
  bool fine = false;   // below a hand (fingers): drawn thinner
};

struct Figure {
  std::string title;                     // caption; the file's stem unless set
  double fps = 50.0;                     // frames per second of `points`
  Eigen::MatrixXd points;                // F x 3P: x y z of point 0, 1, ...; Y up; NaN = not drawn
  std::vector<std::string> point_names;  // P
  std::vector<Side> sides;               // P
  std::vector<Bone> bones;
  int head = -1;                         // point drawn as the head's circle (-1: none)
  double head_radius = 0.0;              // world units

  int num_frames() const { return static_cast<int>(points.rows()); }
  int num_points() const { return static_cast<int>(points.cols() / 3); }
  // Seconds covered: frame f shows [f / fps, (f + 1) / fps).
  double duration() const { return num_frames() / fps; }

  // Positions at time t (seconds): linear interpolation between the neighbouring frames, held at
  // the first / last frame outside the take. `out` is 3 x P (resized when needed).
  void sample(double t, Eigen::Matrix3Xd* out) const;
};

// Side from a joint or marker name.
Side side_of(const std::string& name);

}  // namespace gesturegru::render
