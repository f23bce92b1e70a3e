// Options of the training loop (config keys "train.*") and of prediction ("predict.*"). The
// defaults reproduce Martinez et al.'s training schedule used by the paper; the learning rate, its
// decay and gradient clipping are the optimiser's ("optim.*", nn/optimizer.h).
#pragma once

#include <string>
#include <vector>

namespace gesturegru::train {

struct TrainOptions {
  // Run folder (config.json, train-log.jsonl, checkpoints); required by the executables.
  std::string out;
  // Training steps; the paper trains every model for 100k.
  int iterations = 100000;
  // Windows per step (Martinez: 16).
  int batch_size = 16;
  // Steps between evaluations (one train-log.jsonl record each); Martinez: 1000.
  int eval_every = 1000;
  // Validation windows drawn per evaluation (paper: 8).
  int eval_windows = 8;
  // Steps between kept checkpoint-<iteration> files; 0 keeps only best and latest.
  int checkpoint_every = 10000;
  // Seeds weight initialisation, batch sampling and validation sampling (separate streams).
  int seed = 1;
  // Worker threads for Eigen/OpenMP; 0 uses every core.
  int threads = 0;
  // Parameter groups kept fixed: any of "encoder", "middle", "decoder" (paper: frozen decoder).
  std::vector<std::string> freeze;
  // Run folder or checkpoint whose motion decoder initialises this model (speech training).
  std::string init_decoder;
  // No progress line on stderr (the log records and errors are still written).
  bool quiet = false;
  // Seconds between progress lines when stderr is not a terminal.
  double progress_seconds = 30.0;
};

struct PredictOptions {
  // Motion frames advanced between successive windows; the paper predicts 20 per 4 s context.
  int hop = 20;
  // Output file format: "bvh" or "c3d" (as the representation allows).
  std::string format = "bvh";
};

}  // namespace gesturegru::train
