// The learned feature space of FGD: a motion-pretraining model's encoder (pretrain-motion; the
// motion encoder GRU over Te seed frames), whose final state of a clip of Te frames is the clip's
// feature vector (H values). The report names the encoder's checkpoint and its FNV-1a 64 hash, so
// that two users' numbers are comparable only when the hashes agree. Definitions:
// docs/evaluation.md ("Learned-feature FGD").
#pragma once

#include <iosfwd>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "gesturegru/corpus/corpus.h"
#include "gesturegru/metrics/gesture_metrics.h"
#include "gesturegru/motion/representation.h"
#include "gesturegru/model/trained_model.h"

namespace gesturegru::evaluate {

class FeatureEncoder {
 public:
  // A motion-pretraining run folder (its checkpoint-best.ckpt) or checkpoint file, whose
  // representation must be `representation`'s kind and size and whose frame rate must be `fps`.
  // ConfigError otherwise (naming both).
  FeatureEncoder(const std::string& run_or_checkpoint, const motion::MotionRepresentation& representation, double fps);

  // N x H: the final encoder state of each clip of clip_frames() representation frames (not
  // normalised; the encoder's own normalisation is applied) starting every `stride` frames of
  // each take, at most `max_clips` (the stride grows). `hold`: each clip's first frame held over
  // the clip (the zero-velocity baseline).
  Eigen::MatrixXd features(const std::vector<const motion::FrameMatrix*>& takes, int stride, int max_clips,
                           bool hold = false);

  int clip_frames() const { return model_.model_config.encoder_steps; }
  int dims() const { return model_.model_config.hidden; }
  // "fnv1a64:<16 hex digits>" of the checkpoint file's bytes.
  const std::string& hash() const { return hash_; }
  const std::string& path() const { return model_.path; }

 private:
  model::TrainedModel model_;
  std::string hash_;
};

// evaluate's "learned_fgd" block: the evaluated takes' truth against the model's whole-take
// predictions (`predicted`, one per take), the model's mean pose held, zero velocity and the
// truth of `other` takes, in the encoder at `encoder_path` (empty: {"skipped": reason}); fields:
// docs/evaluation.md. Zero velocity holds each clip's first frame of the truth. A line to `log`.
nlohmann::json learned_fgd_report(const std::string& encoder_path, const std::vector<const corpus::Take*>& takes,
                                  const std::vector<const motion::FrameMatrix*>& other, const model::TrainedModel& model,
                                  const std::vector<motion::FrameMatrix>& predicted,
                                  const metrics::GestureMetricsOptions& options, std::ostream& log);

}  // namespace gesturegru::evaluate
