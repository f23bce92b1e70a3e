// evaluate: scores a trained model on a corpus's validation takes (training-style losses and
// Martinez's Euler-angle error on a fixed seeded window set, with zero-velocity and mean-pose
// baselines; speed, acceleration, jerk and speech-motion correlation on whole predicted takes),
// whole-take realism and speech dependence, as JSON and Markdown. With --summary it instead tabulates earlier JSON reports side by side.
// Definitions: docs/evaluation.md.
#include <CLI/CLI.hpp>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>

#include "gesturegru/metrics/report.h"
#include "gesturegru/render/figure_loader.h"
#include "gesturegru/render/renderer.h"
#include "gesturegru/config/cli.h"
#include "gesturegru/evaluate/evaluation.h"
#include "gesturegru/util/atomic_file.h"
#include "gesturegru/util/error.h"
#include "gesturegru/nn/tensor.h"

namespace {

std::vector<std::string> split_commas(const std::string& text) {
  std::vector<std::string> out;
  std::stringstream s(text);
  std::string item;
  while (std::getline(s, item, ',')) {
    if (!item.empty()) out.push_back(item);
  }
  return out;
}

nlohmann::json read_report(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw gesturegru::DataError("cannot read the report '" + path + "'");
  try {
    return nlohmann::json::parse(in);
  } catch (const nlohmann::json::exception& e) {
    throw gesturegru::DataError("report '" + path + "': not JSON: " + e.what());
  }
}

// --preview DIR: DIR/<take>.mp4 with truth | prediction | zero-velocity (the take's first true
// pose held) and the take's speech. A take that cannot be drawn is a warning (warnings are printed
// even when quiet).
void write_preview(const std::string& dir, const gesturegru::corpus::Take& take,
                   const gesturegru::motion::BvhMotion& truth, const gesturegru::motion::BvhMotion& prediction,
                   bool quiet, std::ostream& log) {
  namespace render = gesturegru::render;
  const std::string out = (std::filesystem::path(dir) / (take.name + ".mp4")).string();
  try {
    gesturegru::motion::BvhMotion still = truth;
    for (int f = 1; f < still.num_frames(); ++f) still.frames.row(f) = truth.frames.row(0);
    render::RenderOptions options;
    options.width = 960;
    options.titles = {"truth", "prediction", "zero-velocity"};
    options.audio = take.audio_path;
    render::render({render::figure_from_bvh(truth, take.name + " truth"),
                    render::figure_from_bvh(prediction, take.name + " prediction"),
                    render::figure_from_bvh(still, take.name + " zero-velocity")},
                   options, out, log);
    if (!quiet) log << "evaluate: preview " << out << "\n";
  } catch (const std::exception& e) {
    log << "warning: preview of take '" << take.name << "' not written: " << e.what() << "\n";
  }
}

// Every flag of evaluate: the EvaluationOptions it fills and the executable's own.
struct EvaluateFlags {
  gesturegru::evaluate::EvaluationOptions options;
  std::string takes, out_json, out_markdown, names, preview;
  std::vector<std::string> summary;
  bool no_whole_takes = false, quiet = false, no_speech_dependence = false;
};

void add_flags(gesturegru::config::CommandLine& cli, EvaluateFlags& f) {
  gesturegru::evaluate::EvaluationOptions& options = f.options;
  CLI::App& app = cli.app();
  app.add_option("--model", options.model, "Run folder (its checkpoint-best.ckpt) or checkpoint file");
  app.add_option("--corpus", options.corpus, "Corpus folder (default: the one the model was trained on)");
  app.add_option("--takes", f.takes, "Comma-separated takes to evaluate (default: the validation takes)");
  app.add_option("--windows", options.windows, "Windows in the fixed evaluation set")->capture_default_str();
  app.add_option("--seed", options.seed, "Seed of the window set")->capture_default_str();
  app.add_option("--out", f.out_json, "JSON report file (default: stdout)");
  app.add_option("--markdown", f.out_markdown, "Markdown report file");
  app.add_option("--dump-window", options.dump_window,
                 "TSV of true and predicted joint angles (degrees) over one window, for tools/plot_angles.sh");
  app.add_option("--dump-window-index", options.dump_window_index, "Which window of the set --dump-window writes (-1: the one moving most)")
      ->capture_default_str();
  app.add_option("--dump-channels", options.dump_channels, "Joint-angle channels dumped (the most moving ones)")
      ->capture_default_str();
  cli.add_key_flag("--histogram-bins", "evaluate.histogram_bins",
                   "speed histogram bins, plus one overflow bin (evaluate.histogram_bins)");
  cli.add_key_flag("--range-margin", "evaluate.range_margin",
                   "in range: every joint within its training range widened by this share (evaluate.range_margin)");
  cli.add_key_flag("--segment-seconds", "evaluate.segment_seconds",
                   "in-range rate per segment of this length (evaluate.segment_seconds)");
  app.add_option("--feature-encoder", options.feature_encoder,
                 "Motion-pretraining run or checkpoint whose encoder gives the learned-feature FGD (its hash is reported)");
  app.add_flag("--no-whole-takes", f.no_whole_takes, "Skip the whole-take metrics and realism (quicker)");
  app.add_flag("--no-speech-dependence", f.no_speech_dependence,
               "Skip predicting each take from other audio and silence");
  app.add_option("--threads", options.threads, "Worker threads (0: every core)")->capture_default_str();
  app.add_flag("--quiet", f.quiet, "No progress lines");
  app.add_option("--summary", f.summary, "Instead of evaluating: tabulate these JSON reports (with --markdown)");
  app.add_option("--names", f.names, "Comma-separated row labels for --summary");
  app.add_option("--preview", f.preview,
                 "Also write DIR/<take>.mp4: truth | prediction | zero-velocity with the speech (whole takes)");
}

// evaluate --summary: the reports side by side.
int run_summary(const EvaluateFlags& f) {
  std::vector<nlohmann::json> reports;
  for (const auto& path : f.summary) reports.push_back(read_report(path));
  const std::string md = gesturegru::metrics::summary_markdown(reports, split_commas(f.names));
  if (f.out_markdown.empty()) std::cout << md;
  else gesturegru::write_file_atomically(f.out_markdown, md);
  return 0;
}

int run_evaluation(const gesturegru::config::Config& config, EvaluateFlags& f) {
  using namespace gesturegru;
  evaluate::EvaluationOptions& options = f.options;
  if (options.model.empty()) throw ConfigError("evaluate: --model is required (or --summary REPORTS...)");
  options.takes = split_commas(f.takes);
  options.whole_takes = !f.no_whole_takes;
  options.speech_dependence = !f.no_speech_dependence;
  options.realism = config.realism;
  options.gesture = config.gesture_metrics;
  options.onset = config.onset;
  options.numerics = config.numerics;
  std::ostringstream discard;
  if (!f.preview.empty()) {
    if (f.no_whole_takes) throw ConfigError("--preview draws whole takes: leave out --no-whole-takes");
    std::filesystem::create_directories(f.preview);
    options.on_whole_take = [&](const corpus::Take& take, const motion::BvhMotion& truth,
                                const motion::BvhMotion& prediction) {
      write_preview(f.preview, take, truth, prediction, f.quiet, std::cerr);
    };
  }
  const nlohmann::json report = evaluate::evaluate_model(options, f.quiet ? discard : std::cerr);
  if (f.out_json.empty()) std::cout << report.dump(2) << "\n";
  else write_file_atomically(f.out_json, report.dump(2) + "\n");
  if (!f.out_markdown.empty()) write_file_atomically(f.out_markdown, metrics::report_markdown(report));
  if (!f.quiet && !f.out_json.empty()) std::cerr << "evaluate: wrote " << f.out_json << "\n";
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  using namespace gesturegru;
  config::CommandLine cli("evaluate",
                         "Evaluate a trained model on a corpus's validation takes (docs/evaluation.md). Example:\n"
                         "  evaluate --model runs/deep --corpus data/trinity --out deep.json --markdown deep.md\n"
                         "  evaluate --summary a.json b.json --names A,B --markdown summary.md\n"
                         "Only the evaluate.* keys matter here; everything else comes from the model's checkpoint.",
                         nlohmann::json::object(), /*training_flags=*/false);
  EvaluateFlags flags;
  add_flags(cli, flags);
  try {
    if (auto code = cli.parse(argc, argv, std::cout, std::cerr)) return *code;
    nn::set_num_threads(flags.options.threads);  // the process default, set once here
    if (!flags.summary.empty()) return run_summary(flags);
    return run_evaluation(cli.config(), flags);
  } catch (const std::exception& e) {
    std::cerr << "evaluate: error: " << e.what() << "\n";
    return exit_code(e);
  }
}
