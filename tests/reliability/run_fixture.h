// A tiny corpus (make-synthetic-corpus) and a small motion-pretraining config for running the
// real pretrain-motion executable from tests in a few seconds.
#pragma once

#include <gtest/gtest.h>

#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

#include "hostile_files.h"
#include "common/process.h"

namespace gesturegru::testing {

struct MiniRun {
  std::string root;
  std::string corpus;
  std::string config;
  std::string out;
  int calls = 0;

  // `iterations` and `eval_every` go into the config (flags can override them).
  explicit MiniRun(const std::filesystem::path& dir, int iterations = 20, int eval_every = 5)
      : root(dir.string()), corpus(root + "/corpus"), config(root + "/mini.json"), out(root + "/run") {
    const ProcessResult made = run_process({"make-synthetic-corpus", "--out", corpus, "--takes", "3", "--seconds", "4",
                                            "--validation-takes", "1"},
                                           root + "/make-corpus.log");
    if (made.exit_code != 0) throw std::runtime_error("make-synthetic-corpus failed: " + made.output);
    hostile::write_bytes(config,
                         "{\"model\": {\"hidden\": 16, \"encoder_steps\": 20, \"decoder_steps\": 5},\n"
                         " \"corpus\": {\"folder\": \"" + corpus + "\", \"fps\": 50, \"num_validation_takes\": 1,"
                         " \"audio\": false},\n"
                         " \"optim\": {\"kind\": \"sgd\", \"learning_rate\": 0.05, \"clip_global_norm\": 5},\n"
                         " \"train\": {\"iterations\": " + std::to_string(iterations) +
                             ", \"batch_size\": 4, \"eval_every\": " + std::to_string(eval_every) +
                             ", \"eval_windows\": 4, \"checkpoint_every\": 0, \"seed\": 3, \"threads\": 1}}\n");
  }

  std::vector<std::string> pretrain_argv(const std::vector<std::string>& args) const {
    std::vector<std::string> argv = {"pretrain-motion", "--config", config};
    argv.insert(argv.end(), args.begin(), args.end());
    return argv;
  }

  ProcessResult pretrain(const std::vector<std::string>& args) {
    return run_process(pretrain_argv(args), root + "/pretrain-" + std::to_string(calls++) + ".log");
  }
};

}  // namespace gesturegru::testing
