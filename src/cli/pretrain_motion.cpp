// pretrain-motion: trains the motion model of Martinez et al. (encoder reads 200 seed frames,
// residual decoder predicts the next 15) on the motion of a corpus (BVH or C3D; audio not read).
// Its run folder's decoder can initialise train-speech2motion (--init-decoder).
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
    config::CommandLine cli("pretrain-motion",
                           "Pretrains the motion-continuation model (seed frames -> next frames) on a corpus's "
                           "motion. Example:\n  pretrain-motion --config configs/pretrain-motion.json "
                           "--set corpus.folder=data/trinity --out runs/pretrain",
                           train::task_defaults(train::Task::kMotion));
    cli.add_key_flag("--corpus", "corpus.folder", "corpus folder (corpus.folder)");
    return train::run_training_main(train::Task::kMotion, cli, argc, argv, std::cout, std::cerr,
                                   ::isatty(STDERR_FILENO) != 0, install_interrupt_handlers(), &mpi.world());
  } catch (const std::exception& e) {
    std::cerr << "pretrain-motion: error: " << e.what() << "\n";
    return exit_code(e);
  }
}
