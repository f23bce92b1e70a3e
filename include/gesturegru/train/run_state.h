// Checkpoint I/O of a training run: what the trainer writes at every evaluation, at the end and
// on interruption, and what --resume reads back (header fields: docs/training.md).
#pragma once

#include <limits>

#include <nlohmann/json.hpp>

#include "gesturegru/nn/optimizer.h"
#include "gesturegru/util/rng.h"
#include "gesturegru/nn/seq2seq.h"
#include "gesturegru/model/checkpoint.h"
#include "gesturegru/config/config.h"
#include "gesturegru/model/trained_model.h"
#include "gesturegru/train/trainer.h"
#include "gesturegru/train/training_data.h"

namespace gesturegru::train {

// Sums over one evaluation period (saved in checkpoints so a resumed period matches).
struct Period {
  double sum_mse = 0, sum_angle = 0, sum_grad_norm = 0;
  // train.adversarial_loss: the critic's mean scores of the recorded and the predicted windows.
  double sum_critic_recorded = 0, sum_critic_predicted = 0;
  long long steps = 0;
  // Absent fields (a checkpoint of a run without them) read as 0.
  NLOHMANN_DEFINE_TYPE_INTRUSIVE_WITH_DEFAULT(Period, sum_mse, sum_angle, sum_grad_norm, sum_critic_recorded,
                                              sum_critic_predicted, steps)
};

// What a run continues from besides the weights and the optimiser state (header "rng" and
// "progress"): the batch and validation streams, the current period and the best score so far.
struct RunState {
  nn::Rng train_rng, validation_rng;
  Period period;
  double best_mse = std::numeric_limits<double>::infinity();  // normalised validation MSE
  long long best_iteration = 0;                                // 0: no evaluation yet
  double previous_seconds = 0;                                 // elapsed before this process
};

// The checkpoint at `iteration` after `elapsed_seconds` of training.
model::Checkpoint training_checkpoint(const config::Config& config, Task task, const TrainingData& data,
                               const nn::Seq2SeqConfig& model_config, nn::Seq2Seq<float>& model,
                               nn::Optimizer<float>& optimizer, const RunState& state, long long iteration,
                               double elapsed_seconds);

// Weights, optimiser state and run state from the run's latest checkpoint. DataError naming it
// when its task, model or optimiser differ from the config, or a field is missing or mistyped.
void restore_training(const model::TrainedModel& latest, Task task, const config::Config& config,
                      const nn::Seq2SeqConfig& model_config, nn::Seq2Seq<float>& model,
                      nn::Optimizer<float>& optimizer, RunState& state);

}  // namespace gesturegru::train
