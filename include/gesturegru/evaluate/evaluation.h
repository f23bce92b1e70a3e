// Evaluation of trained models on a corpus's held-out takes (the evaluate executable; definitions
// and JSON fields: docs/evaluation.md). The metrics themselves are in metrics/; this ties them to
// a checkpoint, a corpus and the Predictor: training-style losses and Martinez et al.'s Euler
// error on a fixed, seeded window set (metrics/window_metrics.h, with the zero-velocity and
// mean-pose baselines); on whole takes predicted as predict does, kinematics and statistics
// (metrics/statistics.h), realism and speech dependence (metrics/realism.h) and the field's gesture
// metrics (metrics/gesture_metrics.h). Every time quantity follows the model's frame rate
// (corpus.fps of its run). The report as Markdown: metrics/report.h.
#pragma once

#include <functional>
#include <iosfwd>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "gesturegru/audio/onset.h"
#include "gesturegru/corpus/corpus.h"
#include "gesturegru/metrics/gesture_metrics.h"
#include "gesturegru/metrics/realism.h"
#include "gesturegru/motion/bvh.h"
#include "gesturegru/nn/float_mode.h"

namespace gesturegru::evaluate {

struct EvaluationOptions {
  // Run folder (its checkpoint-best.ckpt) or checkpoint file.
  std::string model;
  // Corpus folder; empty: the one the model was trained on (its config's corpus.folder).
  std::string corpus;
  // Takes evaluated; empty: the corpus's validation takes (the model's split settings).
  std::vector<std::string> takes;
  // Windows in the fixed set; more than the paper's 8 so that small differences are not noise.
  int windows = 64;
  // Seeds the window set (nothing else is random).
  int seed = 1;
  // Martinez's horizons; those beyond the model's predicted frames are not reported.
  std::vector<double> horizons_ms = {80, 160, 320, 400};
  // Whole-take metrics (speech models only: they need audio); off makes evaluation quick.
  bool whole_takes = true;
  // Whole-take realism, speed histograms and the energy-speed lag search (config keys
  // "evaluate.*").
  metrics::RealismOptions realism;
  // The field's gesture metrics (FGD, beat consistency, diversity, CCA; config keys "evaluate.*")
  // and the speech onsets of beat consistency (config keys "onset.*").
  metrics::GestureMetricsOptions gesture;
  audio::OnsetOptions onset;
  // Learned-feature FGD: a motion-pretraining run or checkpoint whose encoder embeds clips
  // (train/feature_encoder.h); empty: raw-pose FGD only.
  std::string feature_encoder;
  // Speech dependence: each take also predicted from another take's audio and from silence.
  bool speech_dependence = true;
  // Window written by dump_window (index into the window set; -1: the window whose true motion
  // moves most over the predicted frames) and channels dumped.
  int dump_window_index = 0;
  int dump_channels = 4;
  // TSV with true and predicted joint angles over one window (empty: none).
  std::string dump_window;
  // Worker threads (0: every core).
  int threads = 0;
  // Float mode of every thread of the evaluation (FTZ + DAZ by default, nn/float_mode.h).
  nn::NumericsOptions numerics;
  // Called after each whole take is predicted, with the true and predicted takes decoded to BVH
  // at the model's rate (evaluate --preview draws them); empty: nothing.
  std::function<void(const corpus::Take& take, const motion::BvhMotion& truth, const motion::BvhMotion& prediction)>
      on_whole_take;

  // The config-key structs' own checks (realism, gesture, onset: their registered ranges) and
  // the window count; ConfigError naming the key or flag.
  void validate() const;
};

// Loads the model and the corpus, runs every part and returns the report (fields:
// docs/evaluation.md). Progress lines go to `log`. ConfigError / DataError as the model and corpus
// loaders throw them; DataError when a requested take is unknown or too short for one window.
nlohmann::json evaluate_model(const EvaluationOptions& options, std::ostream& log);

}  // namespace gesturegru::evaluate
