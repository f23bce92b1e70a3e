// Whole-take realism lives in metrics/realism.h; these names keep the predictor's spelling of them.
#pragma once

#include "gesturegru/metrics/realism.h"

namespace gesturegru::train {
using metrics::measure_realism;
using metrics::MotionTrace;
using metrics::PoseRange;
using metrics::realism_json;
using metrics::RealismOptions;
using metrics::speech_energy;
using metrics::trace_motion;
}  // namespace gesturegru::train
