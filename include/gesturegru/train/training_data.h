// The data of a training run, prepared once before the first step: the corpus, the normalisation
// (fitted on the training takes, or taken over from the checkpoint that is resumed or whose
// decoder is pretrained), the normalised takes, the window samplers and the angle loss.
#pragma once

#include <iosfwd>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "gesturegru/audio/logmel.h"
#include "gesturegru/corpus/corpus.h"
#include "gesturegru/corpus/normalizer.h"
#include "gesturegru/corpus/windows.h"
#include "gesturegru/metrics/realism.h"
#include "gesturegru/metrics/window_metrics.h"
#include "gesturegru/config/config.h"
#include "gesturegru/model/trained_model.h"
#include "gesturegru/train/trainer.h"

namespace gesturegru::train {

struct TrainingData {
  std::unique_ptr<model::TrainedModel> source_model;  // resume checkpoint or pretrained decoder; may be null
  std::unique_ptr<corpus::Corpus> corpus;
  corpus::Normalizer motion_norm, audio_norm;  // audio_norm empty for motion pretraining
  nlohmann::json normalisation;                // {"motion": ..., "audio": ... or null}
  std::optional<metrics::PoseRange> pose_range;  // of the training takes (checkpoint header)
  corpus::WindowShape shape;                   // one window: Te context, To predicted frames
  std::vector<metrics::NormalisedTake> train, validation;
  // Training samples chains of train.chain_windows windows; validation single windows.
  std::unique_ptr<corpus::WindowSampler> train_sampler, validation_sampler;
  metrics::AngleLoss angle_loss;  // in the representation's units (radians for exponential maps)
  // train.rest_windows: stretches of silence and noise as normalised (and range-clamped) audio
  // features, each at least Te + 100 frames (empty when the key is 0 or for motion pretraining).
  std::vector<metrics::Mat> rest_audio;
};

// The rest windows' audio (train.rest_windows): digital zeros, 1-LSB dither, white noise at -70 to
// -30 dBFS and pink noise at -60 to -30 dBFS, `frames` audio frames each, through the corpus's
// log-mel options at 16 kHz, normalised by `audio_norm` and clamped to its training range (as
// predict.clamp_features does) when it has one.
std::vector<metrics::Mat> rest_audio_pool(const audio::LogMelOptions& options, const corpus::Normalizer& audio_norm,
                                          int frames);

// Loads the corpus (the motion side from <resume_dir>/checkpoint-latest when resuming, from the
// train.init_decoder checkpoint when pretrained, so that columns and statistics match the
// weights) and writes the statistics to `normalisation_file` (unless empty: ranks other than 0). ConfigError for a corpus without
// validation takes or a pretrained decoder of other motion vectors; DataError as the loaders.
TrainingData prepare_training_data(const config::Config& config, Task task, const std::string& resume_dir,
                                   const std::string& normalisation_file, std::ostream& log);

}  // namespace gesturegru::train
