#include "gesturegru/train/run_state.h"

#include "gesturegru/util/error.h"

namespace gesturegru::train {

using nlohmann::json;

model::Checkpoint training_checkpoint(const config::Config& config, Task task, const TrainingData& data,
                               const nn::Seq2SeqConfig& model_config, nn::Seq2Seq<float>& model,
                               nn::Optimizer<float>& optimizer, const RunState& state, long long iteration,
                               double elapsed_seconds) {
  model::Checkpoint c;
  json model_section = model::model_section_json(model_config);
  model_section["parameter_count"] = model.parameter_count();
  c.header = {
      {"format", model::kCheckpointFormatName},
      {"task", to_string(task)},
      {"config", config::config_to_json(config)},
      {"model", model_section},
      {"representation", data.corpus->representation().to_json()},
      {"normalisation", data.normalisation},
      {"pose_range", data.pose_range ? data.pose_range->to_json() : json(nullptr)},
      {"iteration", iteration},
      {"optimizer",
       {{"kind", nn::to_string(config.optim.kind)},
        {"step_count", optimizer.step_count()},
        {"learning_rate", optimizer.learning_rate()},
        {"frozen", optimizer.frozen_modules()}}},
      {"rng", {{"train", state.train_rng.state()}, {"validation", state.validation_rng.state()}}},
      {"progress",
       {{"period", state.period},
        {"best_validation_mse", state.best_iteration > 0 ? json(state.best_mse) : json(nullptr)},
        {"best_iteration", state.best_iteration},
        {"elapsed_seconds", elapsed_seconds}}},
  };
  model::append_tensors(c, "param/", model.parameters());
  model::append_tensors(c, "optim/", optimizer.state());
  return c;
}

void restore_training(const model::TrainedModel& latest, Task task, const config::Config& config,
                      const nn::Seq2SeqConfig& model_config, nn::Seq2Seq<float>& model,
                      nn::Optimizer<float>& optimizer, RunState& state) {
  const std::string& from = latest.path;
  const json& h = latest.checkpoint.header;
  // Header fields the model loader does not check; one of an unexpected type (e.g. "task": 3)
  // makes nlohmann::json throw, reported as bad data below.
  try {
    if (h.value("task", "") != to_string(task)) {
      throw DataError("checkpoint '" + from + "' is from a " + h.value("task", std::string("?")) + " run, not " +
                      to_string(task));
    }
    if (!model::same_model(latest.model_config, model_config)) {
      throw DataError("checkpoint '" + from + "': its model " + h.at("model").dump() +
                      " differs from the one the config describes");
    }
    model::restore_tensors(latest.checkpoint, "param/", model.parameters(), from);
    const json& o = h.at("optimizer");
    if (o.value("kind", "") != nn::to_string(config.optim.kind)) {
      throw DataError("checkpoint '" + from + "': optimiser " + o.dump() + ", config key 'optim.kind' is " +
                      nn::to_string(config.optim.kind));
    }
    model::restore_tensors(latest.checkpoint, "optim/", optimizer.state(), from);
    optimizer.set_step_count(o.at("step_count").get<std::int64_t>());
    state.train_rng.set_state(h.at("rng").at("train").get<std::string>());
    state.validation_rng.set_state(h.at("rng").at("validation").get<std::string>());
    const json& p = h.at("progress");
    state.period = p.at("period").get<Period>();
    if (!p.at("best_validation_mse").is_null()) {
      state.best_mse = p.at("best_validation_mse").get<double>();
      state.best_iteration = p.at("best_iteration").get<long long>();
    }
    state.previous_seconds = p.at("elapsed_seconds").get<double>();
  } catch (const json::exception& e) {
    throw DataError("checkpoint '" + from + "': task, optimiser or progress fields: " + e.what());
  }
}

}  // namespace gesturegru::train
