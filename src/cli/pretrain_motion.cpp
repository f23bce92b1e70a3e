// pretrain-motion: trains the motion model of Martinez et al. (encoder reads 200 seed frames,
// residual decoder predicts the next 15) on the motion of a corpus (BVH or C3D; audio not read).
// Its run folder's decoder can initialise train-speech2motion (--init-decoder).
#include <unistd.h>

#include <iostream>

#include "gesturegru/train/cli.h"
#include "gesturegru/train/trainer.h"
#include "gesturegru/util/error.h"

int main(int argc, char** argv) {
  using namespace gesturegru;
  try {
    train::CommandLine cli("pretrain-motion",
                           "Pretrains the motion-continuation model (seed frames -> next frames) on a corpus's "
                           "motion. Example:\n  pretrain-motion --config configs/pretrain-motion.json "
                           "--set corpus.folder=data/trinity --out runs/pretrain",
                           train::task_defaults(train::Task::kMotion));
    cli.add_key_flag("--corpus", "corpus.folder", "corpus folder (corpus.folder)");
    if (auto code = cli.parse(argc, argv)) return *code;

    train::install_interrupt_handlers();
    train::TrainHooks hooks;
    hooks.log = &std::cerr;
    hooks.terminal = ::isatty(STDERR_FILENO) != 0;
    const train::TrainResult result = train::run_training(cli.config(), train::Task::kMotion, cli.resume(), hooks);
    if (!cli.config().train.quiet) {
      std::cerr << "pretrain-motion: " << result.iterations << " iterations in " << result.run_dir
                << "; best validation MSE " << result.best_validation_mse << " at iteration "
                << result.best_iteration << "\n";
    }
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "pretrain-motion: error: " << e.what() << "\n";
    return exit_code(e);
  }
}
