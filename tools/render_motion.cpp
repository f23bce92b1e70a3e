// render-motion: stick-figure pictures of motion files (BVH, C3D, the .npy + sidecar of
// gesture-data and predict), several side by side on one clock and one scale, as an MP4 with the
// speech, an animated GIF or a PNG contact sheet. Thin over the render module; docs/render.md.
#include <cstdio>
#include <iostream>
#include <string>
#include <vector>

#include "gesturegru/render/figure_loader.h"
#include "gesturegru/render/renderer.h"
#include "gesturegru/config/cli.h"
#include "gesturegru/util/error.h"

int main(int argc, char** argv) {
  using namespace gesturegru;
  try {
    config::CommandLine cli("render-motion",
                           "Draws motion files as stick figures, side by side, to MP4 (with speech), GIF or a PNG "
                           "contact sheet. Example:\n"
                           "  render-motion --out take.mp4 --audio take.wav --title truth,prediction "
                           "take.bvh predicted/take.bvh\n"
                           "The config keys listed below are not used here.",
                           nlohmann::json::object(), /*training_flags=*/false);
    render::RenderOptions options;
    render::FigureLoadOptions load;
    std::string out, size = "640x480";
    std::vector<std::string> inputs;
    bool quiet = false;
    CLI::App& app = cli.app();
    app.add_option("--out", out, "output: .mp4 (H.264 + AAC), .gif, or .png with --contact-sheet")->type_name("FILE");
    app.add_option("--audio", options.audio, "speech muxed into the MP4 (cut or padded with silence to the motion)")
        ->type_name("WAV");
    app.add_option("--title", options.titles, "captions, one per MOTION (default: file stems)")
        ->delimiter(',')
        ->allow_extra_args(false)
        ->type_name("A,B,...");
    app.add_option("--view", options.view, "front, side, or both (front | side per motion)")->capture_default_str();
    app.add_option("--size", size, "picture size, even numbers")->type_name("WxH")->capture_default_str();
    app.add_option("--fps", options.fps, "output frame rate, 1 .. 240 (default: the first motion's)");
    app.add_option("--from", options.from, "start, seconds into the motions")->capture_default_str();
    app.add_option("--to", options.to, "end, seconds (default: the end of the longest motion)");
    app.add_option("--contact-sheet", options.contact_sheet, "a PNG grid of N evenly spaced frames instead of a video")
        ->type_name("N");
    app.add_option("--skeleton", load.skeleton, "reference BVH of an exponential-map .npy (default: its sidecar's source)")
        ->type_name("BVH");
    app.add_option("--c3d-up", load.c3d_up, "up axis of C3D files and point .npy arrays: z or y")->capture_default_str();
    app.add_option("--threads", options.threads, "H.264 encoder threads, 0 = the encoder's choice")->capture_default_str();
    app.add_option("--crf", options.crf, "H.264 quality, 0 .. 51 (lower = better, larger)")->capture_default_str();
    app.add_option("--preset", options.preset, "x264 preset (ultrafast .. veryslow)")->capture_default_str();
    app.add_flag("--quiet", quiet, "no summary line; warnings and errors are still printed");
    app.add_option("motions", inputs, "motion files: .bvh, .c3d, .npy (+ .json sidecar)")->type_name("MOTION...");
    for (const char* name : {"--set", "--config"}) app.get_option(name)->allow_extra_args(false);
    if (auto code = cli.parse(argc, argv, std::cout, std::cerr)) return *code;

    if (out.empty()) throw ConfigError("--out: the output file is required (.mp4, .gif or .png)");
    if (inputs.empty()) throw ConfigError("no MOTION given: name one or more motion files");
    char tail = 0;  // "640x480" and nothing after it
    if (std::sscanf(size.c_str(), "%dx%d%c", &options.width, &options.height, &tail) != 2) {
      throw ConfigError("--size: expected WIDTHxHEIGHT (e.g. 640x480), got '" + size + "'");
    }
    options.validate();
    load.validate();
    render::output_kind(out, options);  // a wrong extension fails before the inputs are read

    std::vector<render::Figure> figures;
    for (const auto& path : inputs) figures.push_back(render::load_figure(path, load));
    const render::RenderResult r = render::render(std::move(figures), options, out, std::cerr);
    if (!quiet) {
      std::cerr << "render-motion: " << out << ": " << r.frames << (options.contact_sheet > 0 ? " frames in a " : " frames, ")
                << r.width << "x" << r.height;
      if (options.contact_sheet == 0) std::cerr << " at " << r.fps << " fps, " << r.seconds << " s";
      if (r.audio_rate > 0) std::cerr << ", sound " << r.audio_rate << " Hz AAC";
      std::cerr << "\n";
    }
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "render-motion: error: " << e.what() << "\n";
    return exit_code(e);
  }
}
