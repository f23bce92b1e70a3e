// render-motion's work: figures (figure_loader.h) side by side, time-aligned on one clock, to an
// MP4 with the speech, an animated GIF or a PNG contact sheet. See docs/render.md.
#pragma once

#include <ostream>
#include <string>
#include <vector>

#include "gesturegru/render/figure.h"
#include "gesturegru/render/render_options.h"

namespace gesturegru::render {

struct RenderResult {
  int frames = 0;           // pictures encoded (contact sheet: cells)
  double fps = 0.0;
  double seconds = 0.0;     // video duration
  int width = 0;            // of the file (contact sheet: the whole grid)
  int height = 0;
  int audio_rate = 0;       // sound track's rate, 0 = none
};

// GIF frame delays are whole centiseconds and browsers slow delays under 2 cs down, so a GIF
// without --fps is drawn at 25 fps (4 cs) rather than at the motion's rate (59.94 fps: 1.67 cs).
constexpr double kGifFps = 25.0;

// Renders to `out` (kind from its extension, see output_kind()); options.titles replace the
// figures' titles. ConfigError for bad options, DataError for unusable inputs, RuntimeFailure when
// writing fails; `out` is never left half-written.
RenderResult render(std::vector<Figure> figures, const RenderOptions& options, const std::string& out,
                    std::ostream& log);

}  // namespace gesturegru::render
