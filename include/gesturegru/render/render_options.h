// Options of a rendering: picture size, frame rate, time range, views, captions, sound and
// encoder settings, with their ranges (validate()). Flags of render-motion: docs/render.md.
#pragma once

#include <string>
#include <vector>

namespace gesturegru::render {

// Front: the camera looks along -Z (a character facing +Z is seen from the front, its left, +X,
// on the right of the picture). Side: the camera looks along -X (from the character's left).
enum class View { kFront, kSide };

struct RenderOptions {
  int width = 640;                  // pixels, even, 64 .. 7680 (yuv420p needs even sizes)
  int height = 480;                 // pixels, even, 64 .. 4320
  double fps = 0.0;                 // output frames per second, 0 = the first motion's rate (GIF: 25); 1 .. 240
  double from = 0.0;                // seconds into the motions
  double to = -1.0;                 // seconds; < 0 = the end of the longest motion
  std::string view = "front";       // front, side or both (front | side per motion)
  std::vector<std::string> titles;  // captions, one per motion (default: file stems)
  std::string audio;                // sound file muxed into the MP4 (AAC), cut/padded to the video
  int contact_sheet = 0;            // > 0: a PNG grid of this many evenly spaced frames (1 .. 400)
  int threads = 0;                  // encoder threads, 0 = the encoder's choice
  int crf = 23;                     // H.264 constant rate factor, 0 .. 51 (lower = better, larger)
  std::string preset = "veryfast";  // x264 preset: slower presets give smaller files, not better lines

  // ConfigError naming the flag and the accepted range.
  void validate() const;
  std::vector<View> views() const;  // from `view`
};

// Output kinds, from the extension of the output path.
enum class OutputKind { kMp4, kGif, kPng };
// ".mp4", ".gif" or ".png" (any case); ConfigError otherwise, and for .png without contact_sheet or
// contact_sheet with another extension.
OutputKind output_kind(const std::string& path, const RenderOptions& options);

}  // namespace gesturegru::render
