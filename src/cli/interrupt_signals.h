// The training executables' SIGINT / SIGTERM (pretrain-motion, train-speech2motion): the first sets
// the flag the trainer polls (TrainHooks::interrupt: it saves checkpoint-latest and exits 130), a
// second terminates as usual (e.g. when saving hangs on a dead disk). The flag is the process's, so
// it lives here in the executable, not in the library.
#pragma once

#include <csignal>

#include "gesturegru/util/stop_flag.h"

namespace {

gesturegru::util::StopFlag interrupt_requested{false};

extern "C" {
static void on_interrupt_signal(int signal_number) {
  interrupt_requested.store(true);
  std::signal(signal_number, SIG_DFL);
}
}

// Installs the handlers; returns the flag they set.
const gesturegru::util::StopFlag* install_interrupt_handlers() {
  std::signal(SIGINT, on_interrupt_signal);
  std::signal(SIGTERM, on_interrupt_signal);
  return &interrupt_requested;
}

}  // namespace
