// export-model: a trained model as an ONNX graph of one window plus a JSON sidecar that tells a
// host (Unity Sentis, Unreal NNE, onnxruntime) everything else: features, normalisation, window
// chaining, seed pose, safeguards, skeleton. docs/export.md. Exit 0, or 1 (command line, config),
// 2 (unreadable, truncated or foreign checkpoint: nothing written), 3 (a write failed).
#include <iostream>
#include <string>

#include "gesturegru/onnx/export.h"
#include "gesturegru/config/cli.h"
#include "gesturegru/util/error.h"

int main(int argc, char** argv) {
  using namespace gesturegru;
  std::string run, out;
  config::CommandLine cli("export-model",
                         "Export a trained model as ONNX plus a JSON sidecar (docs/export.md). Example:\n"
                         "  export-model runs/speech speech.onnx        # writes speech.onnx and speech.json\n"
                         "The predict.* keys (seed pose, safeguards) are those the sidecar describes.",
                         nlohmann::json::object(), /*training_flags=*/false);
  CLI::App& app = cli.app();
  app.add_option("RUN", run, "Run folder (its checkpoint-best.ckpt) or checkpoint file");
  app.add_option("OUT", out, "ONNX file to write; the sidecar goes beside it (OUT.onnx -> OUT.json)");
  try {
    if (auto code = cli.parse(argc, argv, std::cout, std::cerr)) return *code;  // --help, --dump-config, --version need no RUN
    if (run.empty() || out.empty()) throw ConfigError("RUN and OUT are required: export-model RUN OUT.onnx");
    onnx::export_model(run, out, cli.config().predict, std::cerr);
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "export-model: error: " << e.what() << "\n";
    return exit_code(e);
  }
}
