// Orthographic cameras fitted once to a whole clip: the picture is split into one panel per
// (figure, view), left to right (figure 0 front, figure 0 side, figure 1 front, ...), between a
// caption band at the top and a time band at the bottom. All panels share one scale, the largest
// at which the bounding box over every frame of every figure (grown by the head's radius) fits in
// every panel with a margin; each view is centred on that box horizontally, and its lowest point
// (the ground line) is one margin above the time band; u = x (front) or -z (side). The formulas:
// docs/render.md.
#pragma once

#include <Eigen/Core>
#include <vector>

#include "gesturegru/render/figure.h"
#include "gesturegru/render/render_options.h"

namespace gesturegru::render {

struct Panel {
  int figure = 0;
  View view = View::kFront;
  int x0 = 0;      // left column
  int width = 0;   // columns
};

class Camera {
 public:
  // DataError when no figure has a single finite point.
  Camera(const std::vector<const Figure*>& figures, const std::vector<View>& views, int width, int height, int header,
         int footer);

  // Picture coordinates (pixels, y down) of a world point seen in panel `panel`.
  Eigen::Vector2d project(int panel, const Eigen::Vector3d& world) const;
  const std::vector<Panel>& panels() const { return panels_; }
  double scale() const { return scale_; }  // pixels per world unit
  // Picture row of the ground line: the lowest point of the clip (header + ah - m).
  double ground_y() const { return ground_y_; }
  int header() const { return header_; }
  int area_height() const { return area_height_; }

  // Horizontal world coordinate of a view.
  static double horizontal(View view, const Eigen::Vector3d& world) { return view == View::kFront ? world.x() : -world.z(); }

 private:
  std::vector<Panel> panels_;
  int header_ = 0;
  int area_height_ = 0;
  double scale_ = 1.0;
  double ymin_ = 0.0;
  double centre_u_[2] = {0.0, 0.0};  // per view
  double ground_y_ = 0.0;
};

}  // namespace gesturegru::render
