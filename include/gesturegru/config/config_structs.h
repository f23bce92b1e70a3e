// The typed configuration of a run: every module's options struct, filled once from the config
// layers (config.h) and passed down by reference.
#pragma once

#include "gesturegru/audio/logmel.h"
#include "gesturegru/audio/onset.h"
#include "gesturegru/corpus/corpus.h"
#include "gesturegru/motion/representation.h"
#include "gesturegru/nn/float_mode.h"
#include "gesturegru/nn/optimizer.h"
#include "gesturegru/nn/seq2seq.h"
#include "gesturegru/metrics/gesture_metrics.h"
#include "gesturegru/metrics/realism.h"
#include "gesturegru/config/options.h"

namespace gesturegru::config {

struct Config {
  audio::LogMelOptions audio;            // "audio.*"
  motion::RepresentationOptions motion;  // "motion.*"
  corpus::CorpusOptions corpus;          // "corpus.*"
  // "model.*": arrangement, hidden, encoder_steps, decoder_steps; input_dim and motion_dim are
  // not keys, they follow from the data (feature bands, representation dims).
  nn::Seq2SeqConfig model;
  nn::OptimizerOptions optim;            // "optim.*"
  TrainOptions train;                    // "train.*"
  PredictOptions predict;                // "predict.*"
  nn::NumericsOptions numerics;          // "nn.*"
  // "evaluate.*": whole-take realism. Not evaluate's alone: predict --report, the trainer's
  // whole-take validation and evaluate all measure it, so it is here beside the others.
  metrics::RealismOptions realism;
  metrics::GestureMetricsOptions gesture_metrics;  // "evaluate.*": FGD, beats, diversity
  audio::OnsetOptions onset;             // "onset.*": speech onsets of beat consistency
};

}  // namespace gesturegru::config
