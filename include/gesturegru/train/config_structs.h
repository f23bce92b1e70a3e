// The typed configuration of a run: every module's options struct, filled once from the config
// layers (config.h) and passed down by reference.
#pragma once

#include "gesturegru/motion/representation.h"
#include "gesturegru/train/options.h"

namespace gesturegru::train {

struct Config {
  motion::RepresentationOptions motion;  // "motion.*"
  TrainOptions train;                    // "train.*"
  PredictOptions predict;                // "predict.*"
};

}  // namespace gesturegru::train
