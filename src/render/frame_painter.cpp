#include "gesturegru/render/frame_painter.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "gesturegru/util/error.h"

namespace gesturegru::render {

namespace {

void set_colour(cairo_t* cr, const Eigen::Vector3d& c) { cairo_set_source_rgb(cr, c.x(), c.y(), c.z()); }

}  // namespace

Eigen::Vector3d FramePainter::colour(Side side) {
  switch (side) {
    case Side::kLeft: return {0.12, 0.35, 0.85};
    case Side::kRight: return {0.85, 0.18, 0.12};
    case Side::kCentre: break;
  }
  return {0.2, 0.2, 0.2};
}

FramePainter::FramePainter(const std::vector<const Figure*>& figures, const RenderOptions& options)
    : figures_(figures), width_(options.width), height_(options.height) {
  font_ = std::max(10.0, height_ / 32.0);
  const int header = static_cast<int>(std::lround(1.9 * font_));
  const int footer = static_cast<int>(std::lround(1.7 * font_));
  camera_ = std::make_unique<Camera>(figures_, options.views(), width_, height_, header, footer);
  surface_ = cairo_image_surface_create(CAIRO_FORMAT_RGB24, width_, height_);
  if (const cairo_status_t status = cairo_surface_status(surface_); status != CAIRO_STATUS_SUCCESS) {
    cairo_surface_destroy(surface_);
    throw RuntimeFailure("cannot allocate a " + std::to_string(width_) + "x" + std::to_string(height_) + " picture: " +
                         cairo_status_to_string(status));
  }
  cr_ = cairo_create(surface_);
  cairo_set_antialias(cr_, CAIRO_ANTIALIAS_GOOD);
  cairo_set_line_cap(cr_, CAIRO_LINE_CAP_ROUND);
  cairo_set_line_join(cr_, CAIRO_LINE_JOIN_ROUND);
  regular_ = cairo_toy_font_face_create("sans-serif", CAIRO_FONT_SLANT_NORMAL, CAIRO_FONT_WEIGHT_NORMAL);
  bold_ = cairo_toy_font_face_create("sans-serif", CAIRO_FONT_SLANT_NORMAL, CAIRO_FONT_WEIGHT_BOLD);
  poses_.resize(figures_.size());
  std::size_t most = 0;
  for (const Figure* f : figures_) most = std::max(most, static_cast<std::size_t>(f->num_points()));
  pixels_.resize(most);
}

FramePainter::~FramePainter() {
  cairo_font_face_destroy(regular_);
  cairo_font_face_destroy(bold_);
  cairo_destroy(cr_);
  cairo_surface_destroy(surface_);
}

void FramePainter::draw_text(const std::string& text, double x, double y, double size, bool centred) {
  cairo_set_font_size(cr_, size);
  cairo_text_extents_t ext;
  cairo_text_extents(cr_, text.c_str(), &ext);
  cairo_move_to(cr_, centred ? x - 0.5 * ext.x_advance : x, y);
  cairo_show_text(cr_, text.c_str());
}

void FramePainter::draw_figure(int panel, const Figure& figure, const Eigen::Matrix3Xd& pose) {
  const int P = figure.num_points();
  for (int p = 0; p < P; ++p) pixels_[p] = camera_->project(panel, pose.col(p));
  const double width = std::max(1.5, 0.22 * font_);
  for (const Bone& b : figure.bones) {
    if (!pose.col(b.from).allFinite() || !pose.col(b.to).allFinite()) continue;
    set_colour(cr_, colour(figure.sides[b.to]));
    cairo_set_line_width(cr_, b.fine ? 0.5 * width : width);
    cairo_move_to(cr_, pixels_[b.from].x(), pixels_[b.from].y());
    cairo_line_to(cr_, pixels_[b.to].x(), pixels_[b.to].y());
    cairo_stroke(cr_);
  }
  for (int p = 0; p < P; ++p) {
    if (p == figure.head || !pose.col(p).allFinite()) continue;
    set_colour(cr_, 0.6 * colour(figure.sides[p]));
    cairo_arc(cr_, pixels_[p].x(), pixels_[p].y(), figure.bones.empty() ? 1.2 * width : 0.9 * width, 0, 2 * M_PI);
    cairo_fill(cr_);
  }
  if (figure.head >= 0 && pose.col(figure.head).allFinite()) {
    const Eigen::Vector2d c = pixels_[figure.head];
    const double r = camera_->scale() * figure.head_radius;
    cairo_arc(cr_, c.x(), c.y(), r, 0, 2 * M_PI);
    cairo_set_source_rgb(cr_, 0.93, 0.93, 0.93);
    cairo_fill_preserve(cr_);
    set_colour(cr_, colour(Side::kCentre));
    cairo_set_line_width(cr_, width);
    cairo_stroke(cr_);
  }
}

void FramePainter::paint(double t, int frame, int frames) {
  cairo_set_source_rgb(cr_, 1, 1, 1);
  cairo_paint(cr_);
  const auto& panels = camera_->panels();
  const double top = camera_->header(), bottom = top + camera_->area_height();
  for (std::size_t f = 0; f < figures_.size(); ++f) figures_[f]->sample(t, &poses_[f]);
  const bool both = panels.size() > figures_.size();
  cairo_set_font_face(cr_, regular_);
  for (std::size_t i = 0; i < panels.size(); ++i) {
    const Panel& p = panels[i];
    // Ground line and, between figures, a separator.
    cairo_set_source_rgb(cr_, 0.7, 0.7, 0.7);
    cairo_set_line_width(cr_, 1.0);
    cairo_move_to(cr_, p.x0 + 0.05 * p.width, camera_->ground_y());
    cairo_line_to(cr_, p.x0 + 0.95 * p.width, camera_->ground_y());
    cairo_stroke(cr_);
    if (p.x0 > 0) {
      const bool new_figure = !both || p.view == View::kFront;
      cairo_set_source_rgb(cr_, new_figure ? 0.55 : 0.85, new_figure ? 0.55 : 0.85, new_figure ? 0.55 : 0.85);
      cairo_move_to(cr_, p.x0 + 0.5, top);
      cairo_line_to(cr_, p.x0 + 0.5, bottom);
      cairo_stroke(cr_);
    }
    draw_figure(static_cast<int>(i), *figures_[p.figure], poses_[p.figure]);
    if (both) {
      cairo_set_source_rgb(cr_, 0.45, 0.45, 0.45);
      draw_text(p.view == View::kFront ? "front" : "side", p.x0 + 0.5 * font_, top + 1.1 * font_, 0.8 * font_, false);
    }
  }
  // Captions centred over each figure's panels; the clock below.
  cairo_set_font_face(cr_, bold_);
  cairo_set_source_rgb(cr_, 0.1, 0.1, 0.1);
  const int per_figure = static_cast<int>(panels.size() / figures_.size());
  for (std::size_t f = 0; f < figures_.size(); ++f) {
    const Panel& first = panels[f * per_figure];
    const double centre = first.x0 + 0.5 * first.width * per_figure;
    draw_text(figures_[f]->title, centre, 1.35 * font_, font_, true);
  }
  cairo_set_font_face(cr_, regular_);
  char clock[96];
  std::snprintf(clock, sizeof clock, "%.2f s   frame %d / %d", t, frame + 1, frames);
  cairo_set_source_rgb(cr_, 0.25, 0.25, 0.25);
  draw_text(clock, 0.6 * font_, height_ - 0.55 * font_, 0.9 * font_, false);
  cairo_surface_flush(surface_);
}

}  // namespace gesturegru::render
