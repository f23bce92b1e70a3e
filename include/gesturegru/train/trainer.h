// The training loop shared by motion pretraining and speech-to-motion training: random batches of
// windows from the corpus, one optimiser step each, an evaluation every train.eval_every steps
// (one record in <run>/train-log.jsonl), best/latest/periodic checkpoints, exact resume. The run
// folder (train.out) and its files: docs/training.md ("Run folder").
#pragma once

#include <functional>
#include <iosfwd>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "gesturegru/config/config.h"
#include "gesturegru/parallel/distributed.h"
#include "gesturegru/util/stop_flag.h"

namespace gesturegru::train {

// Motion pretraining (encoder reads seed motion, decoder continues it) or speech to motion.
enum class Task { kMotion, kSpeech };
// "motion" / "speech".
const char* to_string(Task task);
// Config layers each executable starts from (arrangement, window, corpus.audio).
nlohmann::json task_defaults(Task task);

struct TrainHooks {
  // Where log and progress lines go (nullptr: nowhere; the executables give stderr).
  std::ostream* log = nullptr;
  // Redraw the progress line with '\r' (stderr is a terminal) instead of printing periodically.
  bool terminal = false;
  // Set asynchronously (the executable's signal handler) to stop: the loop writes checkpoint-latest
  // and throws Interrupted. nullptr: the run is not interrupted.
  const util::StopFlag* interrupt = nullptr;
  // Called after every completed step with its 1-based iteration (tests use it to interrupt).
  std::function<void(long long iteration)> after_step;
  // Called with each record of train-log.jsonl once it is written (with its checkpoints), on the
  // rank that writes the run folder (the Python module's progress callback).
  std::function<void(const nlohmann::json& record)> on_record;
  // The ranks of a data-parallel job (nullptr: one process). Every rank loads the same corpus and
  // draws the same global batch of windows, computes the gradients of its share, and the summed
  // gradients make the same step on every rank; rank 0 alone writes the run folder and the log.
  // Errors every rank sees (a refused start, divergence, an interruption) are thrown on all as
  // AllRanksError; any other error is thrown on its rank alone (the caller aborts the job).
  parallel::Communicator* communicator = nullptr;
};

struct TrainResult {
  std::string run_dir;
  long long iterations = 0;              // completed steps
  double best_validation_mse = 0;        // normalised space
  long long best_iteration = 0;
  std::vector<nlohmann::json> records;   // train-log.jsonl, in order (resumed runs: all of them)
};

// Trains per `config` (task must match config.model.arrangement). With `resume_dir` non-empty
// the run continues from <resume_dir>/checkpoint-latest.ckpt and reproduces, step for step, the
// run that was not interrupted (same config apart from train.iterations).
// With hooks.communicator of N ranks the logged losses equal those of one process within float
// summation order; --resume works for any N. A rank whose config (apart from train.threads,
// train.quiet, train.progress_seconds) or corpus differs from rank 0's is refused at the start.
// Errors: ConfigError (bad or inconsistent config, unwritable train.out before any training),
// DataError (corpus, incompatible init-decoder / resume checkpoint), RuntimeFailure (non-finite
// loss or gradient, naming the iteration; checkpoints from before it are kept), Interrupted.
TrainResult run_training(const config::Config& config, Task task, const std::string& resume_dir = "",
                         const TrainHooks& hooks = {});

}  // namespace gesturegru::train
