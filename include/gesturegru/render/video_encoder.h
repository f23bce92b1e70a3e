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

struct VideoSettings {
  OutputKind kind = OutputKind::kMp4;  // kMp4 or kGif
  int width = 640;
  int height = 480;
  double fps = 50.0;
  int frames = 0;                      // pictures that will be added (sets the sound's length)
  int threads = 0;                     // 0 = the encoder's choice
  int crf = 23;
  std::string preset = "veryfast";
  // Mono sound, exactly frames / fps seconds long (MP4 only; empty = no sound track).
  std::vector<float> audio;
  int audio_rate = 0;                  // Hz of `audio`
};

class VideoEncoder {
 public:
  // RuntimeFailure naming the file when it cannot be created or an encoder is missing.
  VideoEncoder(const std::string& path, const VideoSettings& settings);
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
