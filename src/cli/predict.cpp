// predict: speech to gesture motion with a trained speech-to-motion model. Each sound file (or
// every sound file of a folder) gives <out-dir>/<stem>.bvh (or .c3d / .npy) as long as the audio,
// on the training skeleton. Windows, the first window's context, chaining, batching and exit codes:
// docs/predict.md. Exit 0 when at least one file was written, 2 when none was.
#include <signal.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <iostream>
#include <optional>
#include <string>
#include <vector>

#include "gesturegru/render/figure_loader.h"
#include "gesturegru/render/renderer.h"

#include "gesturegru/audio/pcm_stream.h"
#include "gesturegru/config/cli.h"
#include "gesturegru/predict/motion_stream_writer.h"
#include "gesturegru/predict/predictor.h"
#include "gesturegru/predict/stream_predictor.h"
#include "gesturegru/util/error.h"
#include "gesturegru/util/stop_flag.h"
#include "gesturegru/nn/tensor.h"

namespace {

// --preview: <out-dir>/<stem>.mp4 of each predicted file with its input speech; a file that cannot
// be drawn is a warning (the prediction itself was written).
void write_previews(const gesturegru::predict::PredictReport& report, const std::string& out_dir, bool quiet) {
  namespace render = gesturegru::render;
  namespace fs = std::filesystem;
  for (const auto& file : report.files) {
    if (!file.ok) continue;
    const std::string out = (fs::path(out_dir) / (fs::path(file.output).stem().string() + ".mp4")).string();
    try {
      if (fs::path(file.output).extension() == ".npy") {
        throw gesturegru::ConfigError("an .npy prediction carries no skeleton; use --format bvh or c3d");
      }
      render::RenderOptions options;
      options.audio = file.input;
      options.titles = {fs::path(file.output).filename().string()};
      render::render({render::load_figure(file.output)}, options, out, std::cerr);
      if (!quiet) std::cerr << "predict: preview " << out << "\n";
    } catch (const std::exception& e) {
      std::cerr << "warning: preview of '" << file.output << "' not written: " << e.what() << "\n";
    }
  }
}

gesturegru::util::StopFlag stop_requested{false};
extern "C" void request_stop(int) { stop_requested.store(true); }

// SIGINT / SIGTERM end the stream after the window in progress: no SA_RESTART, so a read waiting
// for audio returns. SIGPIPE is ignored: a closed reader is a write error (exit 3), not a kill.
void install_stream_signals() {
  struct sigaction action {};
  action.sa_handler = request_stop;
  sigemptyset(&action.sa_mask);
  sigaction(SIGINT, &action, nullptr);
  sigaction(SIGTERM, &action, nullptr);
  signal(SIGPIPE, SIG_IGN);
}

struct StreamFlags {
  std::string raw;  // "" = WAV
  int rate = 0;
  int channels = 0;
  std::string out = "-";
  bool frames_unknown_ok = false;
};

// predict --stream: speech from standard input, motion to `out` as it is predicted.
int run_stream(const gesturegru::config::Config& config, const std::string& model, const StreamFlags& flags) {
  using namespace gesturegru;
  const std::string& format = config.predict.format;
  if (!config::is_motion_stream_format(format)) {
    throw ConfigError("--stream --format '" + format + "': a stream is written as " +
                      config::format_list(config::motion_stream_formats()));
  }
  if (format == "bvh" && !flags.frames_unknown_ok) {
    throw ConfigError(std::string("--stream --format bvh: the header's 'Frames:' count cannot be known while the "
                                  "speech arrives; it is written as ") +
                      predict::kBvhUnknownFrames + ". Add --frames-unknown-ok to accept that, or use --format jsonl");
  }
  std::optional<audio::PcmFormat> raw;
  if (!flags.raw.empty()) {
    raw = audio::PcmFormat{audio::parse_raw_encoding(flags.raw), flags.rate, flags.channels};
    if (flags.rate < 1) throw ConfigError("--raw needs --rate R (Hz, >= 1)");
    if (flags.channels < 1) throw ConfigError("--raw needs --channels C (>= 1)");
  } else if (flags.rate != 0 || flags.channels != 0) {
    throw ConfigError("--rate and --channels describe headerless input: give them with --raw s16le|f32le");
  }
  predict::Predictor predictor(model::load_trained_model(model), config.predict, config.realism, config.numerics);
  if (config.predict.fps != 0 && std::abs(config.predict.fps - predictor.model_fps()) > 1e-9) {
    throw ConfigError("--stream writes frames at the model's rate (" + std::to_string(predictor.model_fps()) +
                      " fps); --fps / predict.fps is not supported for streams");
  }
  std::ofstream file;
  std::ostream* out = &std::cout;
  if (flags.out != "-") {
    file.open(flags.out, std::ios::binary);  // a named pipe: waits for its reader
    if (!file) throw ConfigError("--out '" + flags.out + "': cannot open for writing");
    out = &file;
  }
  predict::MotionStreamWriter writer(*out, flags.out == "-" ? "standard output" : flags.out, format, predictor.model());
  audio::PcmStreamReader reader = raw ? audio::PcmStreamReader(STDIN_FILENO, "standard input", *raw)
                                      : audio::PcmStreamReader(STDIN_FILENO, "standard input");
  const predict::StreamSummary summary =
      predict::predict_stream(predictor, reader, writer, &stop_requested, std::cerr, config.train.quiet);
  return summary.interrupted ? static_cast<int>(ExitCode::kInterrupted) : 0;
}

// Every flag of predict, bound to `cli` (its config keys) or to these fields.
struct PredictFlags {
  std::string model, out_dir, shard;
  std::vector<std::string> inputs;
  bool quiet = false, preview = false, stream = false;
  StreamFlags stream_flags;
};

void add_flags(gesturegru::config::CommandLine& cli, PredictFlags& f) {
  CLI::App& app = cli.app();
  app.add_option("--model", f.model, "speech-to-motion run folder (its checkpoint-best.ckpt) or checkpoint file")
      ->type_name("RUN|CHECKPOINT");
  app.add_option("--out-dir", f.out_dir, "folder for the predicted files (created when missing)")->type_name("DIR");
  app.add_option("inputs", f.inputs, "sound files (WAV, FLAC, ...) or folders of them")->type_name("INPUT...");
  app.add_flag("--quiet", f.quiet, "no progress lines; warnings and errors are still printed (train.quiet)");
  app.add_flag("--preview", f.preview, "also write <out-dir>/<stem>.mp4: the predicted motion with its speech");
  cli.add_key_flag("--threads", "train.threads", "");
  // The flags' help is the keys' registered help (options.cpp), so a default or a model size
  // is stated once.
  for (const auto& [flag, key] : {std::pair{"--fps", "predict.fps"}, std::pair{"--format", "predict.format"},
                                  std::pair{"--hop", "predict.hop"}, std::pair{"--join", "predict.join"},
                                  std::pair{"--seed-pose", "predict.seed_pose"}, std::pair{"--batch", "predict.batch"},
                                  std::pair{"--encode-batch", "predict.encode_batch"},
                                  std::pair{"--arithmetic", "predict.arithmetic"}}) {
    cli.add_key_flag(flag, key, "");
  }
  app.add_option("--shard", f.shard,
                 "predict only the i-th of n shares of the inputs, whole groups of predict.batch files (array "
                 "jobs; under mpirun: the rank and size); --report R.json becomes R.shard-i-of-n.json")
      ->type_name("i/n");
  cli.add_key_flag("--report", "predict.report", "");
  app.add_flag("--stream", f.stream,
               "read speech from standard input (WAV of unknown length, or --raw PCM) and write motion as it "
               "is predicted to --out (docs/predict.md#streaming)");
  app.add_option("--raw", f.stream_flags.raw, "headerless input samples: s16le or f32le (with --rate, --channels)")
      ->type_name("ENCODING");
  app.add_option("--rate", f.stream_flags.rate, "sample rate of --raw input, Hz")->type_name("R");
  app.add_option("--channels", f.stream_flags.channels, "channels of --raw input (interleaved)")->type_name("C");
  app.add_option("--out", f.stream_flags.out, "stream output: - (standard output, default), a file or a named pipe")
      ->type_name("PATH");
  app.add_flag("--frames-unknown-ok", f.stream_flags.frames_unknown_ok,
               "accept a streamed BVH whose 'Frames:' line is the placeholder 2147483647");
  // One value per --set / --config, so that the inputs after them stay inputs.
  for (const char* name : {"--set", "--config"}) app.get_option(name)->allow_extra_args(false);
}

// predict INPUT...: this process's share of the inputs (--shard) into out_dir, the previews, the
// summary line; 0 when at least one file was written (or the share is empty), 2 otherwise.
int run_files(gesturegru::config::Config config, const PredictFlags& f) {
  using namespace gesturegru;
  if (f.out_dir.empty()) throw ConfigError("--out-dir: the output folder is required");
  if (f.inputs.empty()) throw ConfigError("no INPUT given: name sound files or folders of them");
  predict::InputShare share;
  try {
    share = predict::shard_inputs(f.inputs, f.shard, config::predict_batch_rows(config.predict), std::cerr);
  } catch (const ConfigError& e) {
    throw ConfigError(std::string("--") + e.what());  // the library's "shard '...'" is the flag --shard
  }
  const std::string& shard_label = share.label;
  const int shard_skipped = share.skipped;
  if (!shard_label.empty()) {
    if (!config.predict.report.empty()) {
      const std::filesystem::path r(config.predict.report);
      std::string tag = shard_label.substr(6);  // "i/n"
      tag.replace(tag.find('/'), 1, "-of-");
      config.predict.report = (r.parent_path() / (r.stem().string() + ".shard-" + tag + r.extension().string())).string();
    }
    if (share.inputs.empty()) {
      if (!config.train.quiet) std::cerr << "predict: " << shard_label << ": no input in this share\n";
      return shard_skipped > 0 ? static_cast<int>(ExitCode::kBadData) : 0;
    }
  }

  const predict::PredictReport report = predict::predict_files(config, f.model, f.out_dir, share.inputs, std::cerr);
  if (f.preview) {
    write_previews(report, f.out_dir, config.train.quiet);
  }
  const int ok = report.succeeded();
  if (!config.train.quiet || ok == 0) {
    std::cerr << "predict: " << (shard_label.empty() ? "" : shard_label + ": ") << ok << " of "
              << report.files.size() + static_cast<std::size_t>(shard_skipped) << " inputs written to " << f.out_dir;
    if (report.failed() + shard_skipped > 0) {
      std::cerr << " (" << report.failed() + shard_skipped << " skipped, see the warnings above)";
    }
    std::cerr << "\n";
  }
  return ok > 0 ? 0 : static_cast<int>(ExitCode::kBadData);
}

}  // namespace

int main(int argc, char** argv) {
  using namespace gesturegru;
  try {
    config::CommandLine cli("predict",
                           "Predicts gesture motion from speech audio. Example:\n"
                           "  predict --model runs/deep --out-dir out/ speech.wav more-speech/\n"
                           "Only the predict.* keys, train.threads and train.quiet matter here; audio "
                           "features, frame rate and skeleton come from the model's checkpoint.",
                           nlohmann::json::object(), /*training_flags=*/false);
    PredictFlags flags;
    add_flags(cli, flags);
    if (auto code = cli.parse(argc, argv, std::cout, std::cerr)) return *code;
    nn::set_num_threads(cli.config().train.threads);  // the process default, set once here

    if (flags.model.empty()) throw ConfigError("--model: the speech-to-motion run folder or checkpoint is required");
    config::Config config = cli.config();
    config.train.quiet = config.train.quiet || flags.quiet;
    const StreamFlags& stream_flags = flags.stream_flags;
    if (flags.stream) {
      if (!flags.out_dir.empty() || !flags.inputs.empty() || flags.preview || !flags.shard.empty()) {
        throw ConfigError("--stream reads standard input and writes --out: no --out-dir, INPUT, --preview or --shard");
      }
      install_stream_signals();
      return run_stream(config, flags.model, stream_flags);
    }
    if (!stream_flags.raw.empty() || stream_flags.rate || stream_flags.channels || stream_flags.out != "-" ||
        stream_flags.frames_unknown_ok) {
      throw ConfigError("--raw, --rate, --channels, --out and --frames-unknown-ok go with --stream");
    }
    return run_files(config, flags);
  } catch (const std::exception& e) {
    std::cerr << "predict: error: " << e.what() << "\n";
    return exit_code(e);
  }
}
