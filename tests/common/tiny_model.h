// The small synthetic corpus and the tiny models that the train, predict and stream suites train
// (16 GRU units, 30 audio frames -> the last 6 motion frames unless a suite overrides them); the
// predict and stream suites predict with the same model.
#pragma once

#include <atomic>
#include <sstream>
#include <string>

#include "gesturegru/corpus/synthetic.h"
#include "gesturegru/config/config.h"
#include "gesturegru/train/trainer.h"

namespace gesturegru::testing {

constexpr int kTinyCorpusRate = 16000;  // Hz, the corpus's speech

// 4 takes of `seconds` each (16 kHz speech), the last `validation_takes` held out.
inline void write_tiny_corpus(const std::string& folder, int seed = 5, double seconds = 12, int validation_takes = 1) {
  corpus::SyntheticCorpusOptions options;
  options.out_dir = folder;
  options.takes = 4;
  options.seconds = seconds;
  options.sample_rate = kTinyCorpusRate;
  options.validation_takes = validation_takes;
  options.seed = seed;
  corpus::write_synthetic_corpus(options);
}

// `overrides` ({"model.hidden": 12, ...}) replace the tiny defaults for a suite that needs others.
inline config::Config tiny_model_config(train::Task task, const std::string& corpus_folder, const std::string& out,
                                       int iterations, const nlohmann::json& overrides = nlohmann::json::object()) {
  config::ConfigLayers layers(train::task_defaults(task));
  layers.set("corpus.folder", corpus_folder, "test");
  layers.set("train.out", out, "test");
  layers.set("model.hidden", 16, "test");
  layers.set("model.encoder_steps", 30, "test");
  layers.set("model.decoder_steps", 6, "test");
  layers.set("train.iterations", iterations, "test");
  layers.set("train.batch_size", 8, "test");
  layers.set("train.eval_every", 40, "test");
  layers.set("train.eval_windows", 4, "test");
  layers.set("train.checkpoint_every", 0, "test");
  layers.set("train.threads", 1, "test");
  layers.set("train.quiet", true, "test");
  layers.set("optim.learning_rate", 0.05, "test");
  for (auto it = overrides.begin(); it != overrides.end(); ++it) layers.set(it.key(), it.value(), "test");
  return layers.resolve();
}

// Trains tiny_model_config(task, corpus_folder, out, iterations, overrides) into the run folder `out`.
inline void train_tiny_model(train::Task task, const std::string& corpus_folder, const std::string& out,
                             int iterations, const nlohmann::json& overrides = nlohmann::json::object()) {
  std::ostringstream log;
  std::atomic<bool> never{false};
  train::TrainHooks hooks;
  hooks.log = &log;
  hooks.interrupt = &never;
  train::run_training(tiny_model_config(task, corpus_folder, out, iterations, overrides), task, "", hooks);
}

}  // namespace gesturegru::testing
