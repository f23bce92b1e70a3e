// train-speech2motion: trains the paper's speech-to-gesture models: an audio encoder over 200
// log-mel frames (4 s) and a residual motion decoder predicting the last 20 motion frames (0.4 s);
// --arch deep adds the residual middle GRU. --init-decoder copies a pretrained motion decoder
// (pretrain-motion run); without it the decoder starts from random weights (the paper's
// no-pretraining baseline). --freeze decoder keeps the copied decoder fixed.
#include <unistd.h>

#include <iostream>

#include "gesturegru/config/cli.h"
#include "gesturegru/parallel/distributed.h"
#include "gesturegru/train/training_main.h"
#include "gesturegru/util/error.h"

#include "interrupt_signals.h"

int main(int argc, char** argv) {
  using namespace gesturegru;
  try {
    // MPI_Init under mpirun / srun (data-parallel training, docs/cluster.md); nothing otherwise.
    parallel::MpiRuntime mpi(&argc, &argv);
    config::CommandLine cli("train-speech2motion",
                           "Trains speech-to-motion (log-mel audio -> gesture motion). Example:\n"
                           "  train-speech2motion --config configs/speech-deep-pretrained.json "
                           "--set corpus.folder=data/trinity --init-decoder runs/pretrain --out runs/deep",
                           train::task_defaults(train::Task::kSpeech));
    cli.add_key_flag("--corpus", "corpus.folder", "corpus folder (corpus.folder)");
    cli.add_key_flag("--arch", "model.arrangement", "shallow or deep (model.arrangement)",
                     [](const std::string& arch) -> nlohmann::json {
                       if (arch == "shallow") return "speech_shallow";
                       if (arch == "deep") return "speech_deep";
                       throw ConfigError("--arch '" + arch + "': expected shallow or deep");
                     });
    cli.add_key_flag("--init-decoder", "train.init_decoder",
                     "pretrain-motion run folder or checkpoint whose decoder starts this model (train.init_decoder)");
    cli.add_key_flag("--freeze", "train.freeze", "modules kept fixed, e.g. decoder (train.freeze)");
    return train::run_training_main(train::Task::kSpeech, cli, argc, argv, std::cout, std::cerr,
                                   ::isatty(STDERR_FILENO) != 0, install_interrupt_handlers(), &mpi.world());
  } catch (const std::exception& e) {
    std::cerr << "train-speech2motion: error: " << e.what() << "\n";
    return exit_code(e);
  }
}
