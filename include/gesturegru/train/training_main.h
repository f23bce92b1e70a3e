// The main() of the training executables (pretrain-motion, train-speech2motion) once their flags
// are added: the command line, the thread count, the trainer and the exit code.
#pragma once

#include <iosfwd>

#include "gesturegru/config/cli.h"
#include "gesturegru/parallel/distributed.h"
#include "gesturegru/train/trainer.h"

namespace gesturegru::train {

// What pretrain-motion and train-speech2motion do once their flags are added: parses argv, trains
// `task` (`interrupt`, set by the executable's SIGINT / SIGTERM handler, stops it after a
// checkpoint: TrainHooks::interrupt), prints the summary unless quiet. Returns the
// exit code: 0, that of --help / --dump-config / a bad command line, or exit_code() of an error,
// printed as "<name>: error: ..." to `log`. The executable gives the streams: `out` for --help and
// --dump-config (std::cout), `log` for progress, the summary and errors (std::cerr), and whether
// `log` is a terminal (the progress line is then redrawn in place).
// Under mpirun (`ranks` of more than one: MpiRuntime::world() of main) every rank trains its share;
// an error all ranks agree on is printed by rank 0 and ends every rank with its code, any other
// is printed by its rank and aborts the job with its code.
int run_training_main(Task task, config::CommandLine& cli, int argc, const char* const* argv, std::ostream& out,
                      std::ostream& log, bool log_is_terminal, const util::StopFlag* interrupt,
                      parallel::Communicator* ranks = nullptr);

}  // namespace gesturegru::train
