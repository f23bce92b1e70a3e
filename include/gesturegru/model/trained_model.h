// A trained model rebuilt from one checkpoint alone: network with its weights, motion
// representation (reference skeleton or marker set), normalisation statistics and the run's
// config (log-mel options, frame rate, window sizes). What predict and --init-decoder need.
// The header fields the trainer writes (training_checkpoint, run_state.h) and the tensor names:
// docs/training.md ("Checkpoint format").
#pragma once

#include <memory>
#include <optional>
#include <string>

#include <nlohmann/json.hpp>

#include "gesturegru/corpus/normalizer.h"
#include "gesturegru/metrics/realism.h"
#include "gesturegru/motion/representation.h"
#include "gesturegru/nn/seq2seq.h"
#include "gesturegru/model/checkpoint.h"
#include "gesturegru/config/config.h"

namespace gesturegru::model {

inline constexpr const char* kCheckpointFormatName = "gesturegru-checkpoint";

// The model's config keys (nn::Seq2SeqConfig::register_options: arrangement, hidden,
// encoder_steps, decoder_steps) by their names in the section: {"hidden": 1024, ...}.
nlohmann::json model_keys_json(const nn::Seq2SeqConfig& config);
// The checkpoint's "model" section: the keys above plus "input_dim" and "motion_dim" (not keys:
// they follow from the data). Bench reports the same fields.
nlohmann::json model_section_json(const nn::Seq2SeqConfig& config);
// Read back and validated; DataError naming the checkpoint `path` and the field.
nn::Seq2SeqConfig model_section_from_json(const nlohmann::json& model, const std::string& path);
// Every field of the model section equal: the same network shape, so weights carry over.
bool same_model(const nn::Seq2SeqConfig& a, const nn::Seq2SeqConfig& b);

struct TrainedModel {
  std::string path;                 // the checkpoint file read
  Checkpoint checkpoint;            // header and every tensor (optimiser state included)
  config::Config config;                    // the run's config
  nn::Seq2SeqConfig model_config;   // with input_dim and motion_dim of the data
  std::shared_ptr<const motion::MotionRepresentation> representation;
  corpus::Normalizer motion_normalizer;
  corpus::Normalizer audio_normalizer;  // full_dim() == 0 for motion pretraining
  std::unique_ptr<nn::Seq2Seq<float>> model;  // parameters loaded from the checkpoint
  long long iteration = 0;
  // The training takes' pose range (metrics/realism.h); empty when the checkpoint has none (older
  // checkpoints, C3D marker models): realism then reports in-range rates as unavailable.
  std::optional<metrics::PoseRange> pose_range;
};

// Reads a checkpoint (a run folder means its checkpoint-best.ckpt) and rebuilds everything.
// DataError naming the file for an unreadable, corrupted, or inconsistent checkpoint.
TrainedModel load_trained_model(const std::string& run_or_checkpoint, const char* preferred = kBestCheckpoint);

}  // namespace gesturegru::model
