#include "gesturegru/train/training_main.h"

#include <ostream>
#include <optional>

#include "gesturegru/nn/tensor.h"
#include "gesturegru/util/error.h"

namespace gesturegru::train {

int run_training_main(Task task, config::CommandLine& cli, int argc, const char* const* argv, std::ostream& out,
                      std::ostream& log, bool log_is_terminal, const util::StopFlag* interrupt,
                      parallel::Communicator* ranks) {
  const std::string name = cli.app().get_name();
  parallel::SingleProcess single;
  parallel::Communicator& comm = ranks ? *ranks : single;
  try {
    std::optional<int> code;
    parallel::run_together(comm, [&] { code = cli.parse(argc, argv, out, log); });
    if (code) return *code;
    nn::set_num_threads(cli.config().train.threads);  // the process default, set once here
    TrainHooks hooks;
    hooks.log = &log;
    hooks.terminal = log_is_terminal;
    hooks.communicator = &comm;
    hooks.interrupt = interrupt;
    const TrainResult result = run_training(cli.config(), task, cli.resume(), hooks);
    if (!cli.config().train.quiet && comm.rank() == 0) {
      log << name << ": " << result.iterations << " iterations in " << result.run_dir
                << "; best validation MSE " << result.best_validation_mse << " at iteration " << result.best_iteration
                << (comm.size() > 1 ? " (" + std::to_string(comm.size()) + " ranks)" : std::string()) << "\n";
    }
    return 0;
  } catch (const std::exception& e) {
    const int code = exit_code(e);
    const bool everywhere = dynamic_cast<const parallel::AllRanks*>(&e) != nullptr;
    if (!everywhere || comm.rank() == 0) {
      log << name << ": error: " << (everywhere || comm.size() == 1 ? "" : comm.name() + ": ") << e.what()
                << "\n";
    }
    // A rank alone in its error: the others would wait for it at the next sum.
    if (comm.size() > 1 && !everywhere) comm.abort(code);
    return code;
  }
}

}  // namespace gesturegru::train
