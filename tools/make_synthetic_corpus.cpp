// make-synthetic-corpus: writes a small speech-and-gesture corpus (WAV + BVH per take and a
// manifest) whose gestures follow the speech, for end-to-end runs without the Trinity data.
#include <iostream>

#include "gesturegru/corpus/synthetic.h"
#include "gesturegru/config/cli.h"
#include "gesturegru/util/error.h"

int main(int argc, char** argv) {
  using namespace gesturegru;
  try {
    corpus::SyntheticCorpusOptions options;
    config::CommandLine cli("make-synthetic-corpus",
                           "Writes a deterministic synthetic speech/gesture corpus (take_000.wav/.bvh ... + "
                           "corpus.json). The config keys listed below are not used here.",
                           nlohmann::json::object(), /*training_flags=*/false);
    CLI::App& app = cli.app();
    app.add_option("--out", options.out_dir, "Output folder (created when missing)")->type_name("DIR");
    app.add_option("--takes", options.takes, "Number of takes")->capture_default_str();
    app.add_option("--seconds", options.seconds, "Length of each take in seconds")->capture_default_str();
    app.add_option("--seed", options.seed, "Random seed; same arguments give byte-identical files")
        ->capture_default_str();
    app.add_option("--validation-takes", options.validation_takes, "Last N takes marked as validation in the manifest")
        ->capture_default_str();
    app.add_option("--lag", options.lag_seconds, "Seconds by which motion follows the speech")->capture_default_str();
    app.add_flag("--varied-pauses", options.varied_pauses,
                 "Pauses as live speech has them: some of 2-6 s, each over its own background from digital silence "
                 "to -46 dBFS, the speaker at rest (default off: the corpus of the golden curves)");
    if (auto code = cli.parse(argc, argv, std::cout, std::cerr)) return *code;
    if (options.out_dir.empty()) throw ConfigError("--out: the output folder is required");
    const auto names = corpus::write_synthetic_corpus(options);
    std::cout << "wrote " << names.size() << " takes of " << options.seconds << " s to " << options.out_dir
              << " (manifest " << options.manifest_name << ")\n";
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "make-synthetic-corpus: error: " << e.what() << "\n";
    return exit_code(e);
  }
}
