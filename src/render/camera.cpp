#include "gesturegru/render/camera.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "gesturegru/util/error.h"

namespace gesturegru::render {

Camera::Camera(const std::vector<const Figure*>& figures, const std::vector<View>& views, int width, int height,
               int header, int footer)
    : header_(header), area_height_(height - header - footer) {
  const int V = static_cast<int>(views.size()), P = static_cast<int>(figures.size()) * V;
  if (P == 0) throw ConfigError("nothing to draw: no figure or no view");
  const int pw = width / P;
  if (pw < 8 || area_height_ < 8) {
    throw ConfigError("--size: " + std::to_string(width) + "x" + std::to_string(height) + " leaves panels of " +
                      std::to_string(pw) + "x" + std::to_string(area_height_) + " pixels for " + std::to_string(P) +
                      " panels; give a larger size");
  }
  for (int i = 0; i < P; ++i) panels_.push_back({i / V, views[i % V], i * pw, pw});  // figure by figure
  // Bounding box over every frame of every figure: y, and u per view (front, side).
  const double inf = std::numeric_limits<double>::infinity();
  double ymin = inf, ymax = -inf, umin[2] = {inf, inf}, umax[2] = {-inf, -inf};
  for (const Figure* fig : figures) {
    for (int f = 0; f < fig->num_frames(); ++f) {
      for (int p = 0; p < fig->num_points(); ++p) {
        const Eigen::Vector3d w = fig->points.block<1, 3>(f, 3 * p).transpose();
        if (!w.allFinite()) continue;
        const double r = p == fig->head ? fig->head_radius : 0.0;
        ymin = std::min(ymin, w.y() - r);
        ymax = std::max(ymax, w.y() + r);
        for (int v = 0; v < 2; ++v) {
          const double u = horizontal(v == 0 ? View::kFront : View::kSide, w);
          umin[v] = std::min(umin[v], u - r);
          umax[v] = std::max(umax[v], u + r);
        }
      }
    }
  }
  if (!(ymin <= ymax)) throw DataError("nothing to draw: no figure has a finite point");
  const int margin = std::max(4, static_cast<int>(std::lround(0.05 * std::min(pw, area_height_))));
  // A flat extent (a single point, a planar pose) counts as one world unit.
  auto extent = [](double lo, double hi) { return hi - lo > 1e-9 ? hi - lo : 1.0; };
  scale_ = (area_height_ - 2.0 * margin) / extent(ymin, ymax);
  for (View view : views) {
    const int v = view == View::kFront ? 0 : 1;
    scale_ = std::min(scale_, (pw - 2.0 * margin) / extent(umin[v], umax[v]));
    centre_u_[v] = 0.5 * (umin[v] + umax[v]);
  }
  ymin_ = ymin;
  ground_y_ = header_ + area_height_ - margin;
}

Eigen::Vector2d Camera::project(int panel, const Eigen::Vector3d& world) const {
  const Panel& p = panels_[panel];
  const int v = p.view == View::kFront ? 0 : 1;
  return {p.x0 + 0.5 * p.width + scale_ * (horizontal(p.view, world) - centre_u_[v]),
          ground_y_ - scale_ * (world.y() - ymin_)};
}

}  // namespace gesturegru::render
