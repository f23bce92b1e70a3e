// Draws one picture of the clip with Cairo (antialiased): white background, ground line per panel,
// bones (left side blue, right side red, centre dark grey; fingers thinner), joints as dots, the
// head as a circle, each figure's caption above its panels and the time and frame counter below.
#pragma once

#include <cairo.h>

#include <Eigen/Core>
#include <memory>
#include <string>
#include <vector>

#include "gesturegru/render/camera.h"
#include "gesturegru/render/figure.h"
#include "gesturegru/render/render_options.h"

namespace gesturegru::render {

class FramePainter {
 public:
  // Fits the camera to the figures (which must outlive the painter) and allocates the picture
  // (CAIRO_FORMAT_RGB24: 4 bytes per pixel, B G R x in memory) once.
  FramePainter(const std::vector<const Figure*>& figures, const RenderOptions& options);
  ~FramePainter();
  FramePainter(const FramePainter&) = delete;
  FramePainter& operator=(const FramePainter&) = delete;

  // Draws the figures at time t (seconds); the counter shows `frame` (0-based) of `frames`.
  void paint(double t, int frame, int frames);

  const unsigned char* data() const { return cairo_image_surface_get_data(surface_); }  // height rows of stride() bytes
  int stride() const { return cairo_image_surface_get_stride(surface_); }
  cairo_surface_t* surface() const { return surface_; }
  const Camera& camera() const { return *camera_; }

  // Colours (RGB in 0..1) by side, for tests and docs.
  static Eigen::Vector3d colour(Side side);

 private:
  void draw_figure(int panel, const Figure& figure, const Eigen::Matrix3Xd& pose);
  void draw_text(const std::string& text, double x, double y, double size, bool centred);

  std::vector<const Figure*> figures_;
  int width_ = 0;
  int height_ = 0;
  double font_ = 12.0;
  std::unique_ptr<Camera> camera_;
  cairo_surface_t* surface_ = nullptr;
  cairo_t* cr_ = nullptr;
  cairo_font_face_t* regular_ = nullptr;  // cairo's toy font API: "sans-serif" through fontconfig
  cairo_font_face_t* bold_ = nullptr;
  std::vector<Eigen::Matrix3Xd> poses_;  // per figure, 3 x P, reused
  std::vector<Eigen::Vector2d> pixels_;  // per point of the figure being drawn, reused
};

}  // namespace gesturegru::render
