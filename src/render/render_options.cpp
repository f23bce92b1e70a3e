#include "gesturegru/render/render_options.h"

#include <algorithm>
#include <cmath>

#include "gesturegru/util/error.h"
#include "gesturegru/util/text.h"

namespace gesturegru::render {

namespace {

void check_size(const char* what, int value, int max) {
  if (value < 64 || value > max || value % 2 != 0) {
    throw ConfigError(std::string("--size: ") + what + " " + std::to_string(value) + ", expected an even number 64 .. " +
                      std::to_string(max));
  }
}

}  // namespace

void RenderOptions::validate() const {
  check_size("width", width, 7680);
  check_size("height", height, 4320);
  if (!(fps == 0.0 || (fps >= 1.0 && fps <= 240.0))) {
    throw ConfigError("--fps: expected 1 .. 240 (or 0 for the motion's rate), got " + std::to_string(fps));
  }
  if (!(from >= 0.0) || !std::isfinite(from)) throw ConfigError("--from: expected seconds >= 0, got " + std::to_string(from));
  if (!std::isfinite(to) || (to >= 0.0 && !(to > from))) {
    throw ConfigError("--to: expected seconds after --from (" + std::to_string(from) + "), got " + std::to_string(to));
  }
  if (view != "front" && view != "side" && view != "both") {
    throw ConfigError("--view: expected front, side or both, got '" + view + "'");
  }
  if (contact_sheet < 0 || contact_sheet > 400) {
    throw ConfigError("--contact-sheet: expected 1 .. 400 frames, got " + std::to_string(contact_sheet));
  }
  if (threads < 0 || threads > 64) throw ConfigError("--threads: expected 0 .. 64, got " + std::to_string(threads));
  if (crf < 0 || crf > 51) throw ConfigError("--crf: expected 0 .. 51, got " + std::to_string(crf));
  static const char* presets[] = {"ultrafast", "superfast", "veryfast", "faster", "fast",
                                  "medium",    "slow",      "slower",   "veryslow"};
  if (std::find(std::begin(presets), std::end(presets), preset) == std::end(presets)) {
    throw ConfigError("--preset: expected an x264 preset (ultrafast .. veryslow), got '" + preset + "'");
  }
}

std::vector<View> RenderOptions::views() const {
  if (view == "side") return {View::kSide};
  if (view == "both") return {View::kFront, View::kSide};
  return {View::kFront};
}

OutputKind output_kind(const std::string& path, const RenderOptions& options) {
  const std::string e = lower_extension(path);
  OutputKind kind;
  if (e == ".mp4") kind = OutputKind::kMp4;
  else if (e == ".gif") kind = OutputKind::kGif;
  else if (e == ".png") kind = OutputKind::kPng;
  else throw ConfigError("--out: '" + path + "': expected a .mp4, .gif or .png (with --contact-sheet N) file name");
  if (kind == OutputKind::kPng && options.contact_sheet == 0) {
    throw ConfigError("--out: '" + path + "' is a PNG: give --contact-sheet N (frames in the grid)");
  }
  if (kind != OutputKind::kPng && options.contact_sheet > 0) {
    throw ConfigError("--contact-sheet: writes a PNG, but --out '" + path + "' does not end in .png");
  }
  return kind;
}

}  // namespace gesturegru::render
