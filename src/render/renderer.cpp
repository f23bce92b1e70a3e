#include "gesturegru/render/renderer.h"

#include <algorithm>
#include <cmath>

#include "gesturegru/audio/audio_file.h"
#include "gesturegru/render/frame_painter.h"
#include "gesturegru/render/video_encoder.h"
#include "gesturegru/util/atomic_file.h"
#include "gesturegru/util/error.h"

namespace gesturegru::render {

namespace {

// Frame count of the clip: round((to - from) * fps), at least 1. `fps` and `to` resolved as in
// RenderOptions (0 fps = the first figure's rate, to < 0 = the longest figure's duration).
// ConfigError when from is not before to.
struct Timeline {
  double fps = 0.0;
  double from = 0.0;
  int frames = 0;
  double time(int frame) const { return from + frame / fps; }
  double seconds() const { return frames / fps; }
};

cairo_status_t append_png(void* closure, const unsigned char* data, unsigned int length) {
  static_cast<std::string*>(closure)->append(reinterpret_cast<const char*>(data), length);
  return CAIRO_STATUS_SUCCESS;
}

RenderResult write_contact_sheet(const std::vector<const Figure*>& figures, const RenderOptions& options,
                                 const Timeline& timeline, const std::string& out) {
  FramePainter painter(figures, options);
  const int n = options.contact_sheet;
  const int cols = static_cast<int>(std::ceil(std::sqrt(static_cast<double>(n))));
  const int rows = (n + cols - 1) / cols;
  const int W = cols * options.width, H = rows * options.height;
  if (W > 32767 || H > 32767) {  // Cairo's largest image surface
    throw ConfigError("--contact-sheet " + std::to_string(n) + " of " + std::to_string(options.width) + "x" +
                      std::to_string(options.height) + " cells makes a " + std::to_string(W) + "x" + std::to_string(H) +
                      " sheet; at most 32767 pixels a side: fewer frames or a smaller --size");
  }
  cairo_surface_t* sheet = cairo_image_surface_create(CAIRO_FORMAT_RGB24, W, H);
  cairo_t* cr = cairo_create(sheet);
  cairo_set_source_rgb(cr, 1, 1, 1);
  cairo_paint(cr);
  for (int i = 0; i < n; ++i) {
    // Evenly spaced from the first frame to the last.
    const int frame = n == 1 ? 0
                             : static_cast<int>(std::lround(static_cast<double>(i) * (timeline.frames - 1) / (n - 1)));
    painter.paint(timeline.time(frame), frame, timeline.frames);
    const double x = (i % cols) * options.width, y = (i / cols) * options.height;
    cairo_set_source_surface(cr, painter.surface(), x, y);
    cairo_paint(cr);
    cairo_set_source_rgb(cr, 0.6, 0.6, 0.6);
    cairo_set_line_width(cr, 1.0);
    cairo_rectangle(cr, x + 0.5, y + 0.5, options.width - 1.0, options.height - 1.0);
    cairo_stroke(cr);
  }
  cairo_destroy(cr);
  cairo_surface_flush(sheet);
  std::string png;
  const cairo_status_t status = cairo_surface_write_to_png_stream(sheet, append_png, &png);
  cairo_surface_destroy(sheet);
  if (status != CAIRO_STATUS_SUCCESS) {
    throw RuntimeFailure("writing '" + out + "': PNG encoding failed: " + cairo_status_to_string(status));
  }
  write_file_atomically(out, png);
  return {n, timeline.fps, timeline.seconds(), W, H};
}

Timeline make_timeline(const std::vector<Figure>& figures, const RenderOptions& options) {
  if (figures.empty()) throw ConfigError("no MOTION given: name one or more motion files");
  Timeline t;
  t.fps = options.fps > 0 ? options.fps : figures.front().fps;
  if (!(t.fps >= 1.0 && t.fps <= 240.0)) {
    throw ConfigError("--fps: the first motion's rate " + std::to_string(t.fps) + " is outside 1 .. 240; give --fps");
  }
  double end = 0;
  for (const Figure& f : figures) end = std::max(end, f.duration());
  const double to = options.to >= 0 ? options.to : end;
  if (!(to > options.from)) {
    throw ConfigError("--from " + std::to_string(options.from) + " s: the motions end at " + std::to_string(end) +
                      " s; expected a start before the end");
  }
  t.from = options.from;
  t.frames = std::max(1, static_cast<int>(std::lround((to - options.from) * t.fps)));
  return t;
}

// The sound of options.audio over [from, from + frames / fps): a longer file is cut, a shorter one
// padded with silence; both with a warning on `log` giving the two durations.
std::vector<float> clip_audio(const std::string& path, const Timeline& timeline, std::ostream& log, int* rate) {
  const audio::AudioClip clip = audio::read_audio(path);
  *rate = clip.sample_rate;
  const double seconds = timeline.seconds();
  const auto first = static_cast<std::int64_t>(std::llround(timeline.from * clip.sample_rate));
  const auto count = static_cast<std::int64_t>(std::llround(seconds * clip.sample_rate));
  const auto have = static_cast<std::int64_t>(clip.samples.size());
  std::vector<float> out(static_cast<std::size_t>(count), 0.0f);
  for (std::int64_t i = 0; i < count && first + i < have; ++i) out[static_cast<std::size_t>(i)] = clip.samples[first + i];
  const double available = std::max(0.0, clip.duration_seconds() - timeline.from);
  const double frame = 1.0 / timeline.fps;
  if (available < seconds - frame) {
    log << "warning: '" << path << "' has " << available << " s of sound from " << timeline.from << " s, the video "
        << seconds << " s: the rest is silent\n";
  } else if (timeline.from == 0 && available > seconds + frame) {
    log << "warning: '" << path << "' is " << available << " s long, the video " << seconds
        << " s: the sound is cut at the end of the motion\n";
  }
  return out;
}

}  // namespace

RenderResult render(std::vector<Figure> figures, const RenderOptions& requested, const std::string& out,
                    std::ostream& log) {
  requested.validate();
  const OutputKind kind = output_kind(out, requested);
  RenderOptions options = requested;
  if (kind == OutputKind::kGif && options.fps == 0) options.fps = kGifFps;
  if (!options.titles.empty() && options.titles.size() != figures.size()) {
    throw ConfigError("--title: " + std::to_string(options.titles.size()) + " captions for " +
                      std::to_string(figures.size()) + " motions");
  }
  for (std::size_t i = 0; i < options.titles.size(); ++i) figures[i].title = options.titles[i];
  const Timeline timeline = make_timeline(figures, options);
  std::vector<const Figure*> pointers;
  for (const Figure& f : figures) pointers.push_back(&f);
  if (kind == OutputKind::kPng) {
    if (!options.audio.empty()) log << "warning: a contact sheet has no sound; --audio ignored\n";
    return write_contact_sheet(pointers, options, timeline, out);
  }
  std::vector<float> sound;
  int sound_rate = 0;
  if (!options.audio.empty()) {
    if (kind == OutputKind::kGif) log << "warning: a GIF has no sound; --audio ignored\n";
    else sound = clip_audio(options.audio, timeline, log, &sound_rate);
  }
  options.fps = timeline.fps;
  FramePainter painter(pointers, options);
  VideoEncoder encoder(out, kind, options, timeline.frames, sound, sound_rate);
  for (int k = 0; k < timeline.frames; ++k) {
    painter.paint(timeline.time(k), k, timeline.frames);
    encoder.add_frame(painter.data(), painter.stride());
  }
  encoder.finish();
  return {timeline.frames, timeline.fps, timeline.seconds(), options.width, options.height, encoder.audio_rate()};
}

}  // namespace gesturegru::render
