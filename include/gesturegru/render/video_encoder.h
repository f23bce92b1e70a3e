// Encodes pictures (B G R x rows, as FramePainter draws them) and optionally a mono sound track
// into an MP4 (H.264 yuv420p through libx264, sound as AAC) or an animated GIF (256 colours), with
// FFmpeg's libraries. Everything goes to "<path>.tmp-<pid>", renamed to `path` by finish(); a
// failure or destruction before finish() removes the temporary file.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "gesturegru/render/render_options.h"

namespace gesturegru::render {

class VideoEncoder {
 public:
  // `kind` kMp4 or kGif; the picture size, threads, crf and preset of `options`, options.fps the
  // resolved rate (> 0); `frames` pictures will be added (sets the sound's length). `audio`: mono
  // sound at `audio_rate` Hz, cut or padded to frames / fps seconds (MP4 only; empty: no sound
  // track). RuntimeFailure naming the file when it cannot be created or an encoder is missing.
  VideoEncoder(const std::string& path, OutputKind kind, const RenderOptions& options, int frames,
               const std::vector<float>& audio = {}, int audio_rate = 0);
  ~VideoEncoder();
  VideoEncoder(const VideoEncoder&) = delete;
  VideoEncoder& operator=(const VideoEncoder&) = delete;

  // One picture of width x height pixels, 4 bytes each (B G R x), rows `stride` bytes apart.
  void add_frame(const unsigned char* bgrx, int stride);
  // Flushes the encoders, writes the trailer and renames the file into place.
  void finish();

  // Sample rate the sound track is encoded at (the source's when AAC supports it, else 48 kHz).
  int audio_rate() const;

 private:
  struct State;
  std::unique_ptr<State> state_;
};

}  // namespace gesturegru::render
