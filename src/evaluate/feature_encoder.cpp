#include "gesturegru/evaluate/feature_encoder.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <iterator>
#include <ostream>

#include "gesturegru/util/hash.h"
#include "gesturegru/metrics/gesture_statistics.h"
#include "gesturegru/metrics/keys.h"
#include "gesturegru/metrics/report.h"
#include "gesturegru/metrics/statistics.h"
#include "gesturegru/metrics/window_metrics.h"
#include "gesturegru/util/error.h"

namespace gesturegru::evaluate {

using nlohmann::json;
namespace key = metrics::key;

FeatureEncoder::FeatureEncoder(const std::string& run_or_checkpoint, const motion::MotionRepresentation& representation,
                               double fps)
    : model_(model::load_trained_model(run_or_checkpoint)) {
  if (model_.config.corpus.fps != fps) {
    throw ConfigError("feature encoder '" + model_.path + "': trained at " + std::to_string(model_.config.corpus.fps) +
                      " fps, the evaluated model runs at " + std::to_string(fps) + " fps");
  }
  if (model_.model_config.arrangement != nn::Arrangement::kMotionPretrain) {
    throw ConfigError("feature encoder '" + model_.path + "': expected a motion-pretraining model, got " +
                      nn::to_string(model_.model_config.arrangement));
  }
  if (model_.representation->kind() != representation.kind() || model_.representation->dim() != representation.dim()) {
    throw ConfigError("feature encoder '" + model_.path + "': its motion is " + model_.representation->kind() + " of " +
                      std::to_string(model_.representation->dim()) + " values, the evaluated model's " +
                      representation.kind() + " of " + std::to_string(representation.dim()));
  }
  std::ifstream in(model_.path, std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (!in.good() && !in.eof()) throw DataError("feature encoder '" + model_.path + "': cannot be read");
  hash_ = "fnv1a64:" + hex64(fnv1a64(bytes.data(), bytes.size()));
}

Eigen::MatrixXd FeatureEncoder::features(const std::vector<const motion::FrameMatrix*>& takes, int stride,
                                         int max_clips, bool hold) {
  const int Te = clip_frames(), H = dims(), Dm = model_.model_config.motion_dim;
  long long available = 0;
  for (const auto* t : takes) available += std::max<long long>(0, t->rows() - Te + 1);
  if (available > 0) stride = static_cast<int>(std::max<long long>(stride, (available + max_clips - 1) / max_clips));
  std::vector<std::pair<const motion::FrameMatrix*, Eigen::Index>> starts;  // (take, first frame)
  for (const auto* t : takes) {
    for (Eigen::Index s = 0; s + Te <= t->rows(); s += stride) starts.emplace_back(t, s);
  }
  constexpr int kBatch = 64;
  metrics::Mat input(static_cast<Eigen::Index>(kBatch) * Te, Dm);  // B*Te x Dm, batch-major
  Eigen::MatrixXd out(static_cast<Eigen::Index>(starts.size()), H);  // clips x H
  for (std::size_t first = 0; first < starts.size(); first += kBatch) {
    const int B = static_cast<int>(std::min<std::size_t>(kBatch, starts.size() - first));
    if (input.rows() != static_cast<Eigen::Index>(B) * Te) input.resize(static_cast<Eigen::Index>(B) * Te, Dm);
    for (int b = 0; b < B; ++b) {
      const auto& [take, start] = starts[first + static_cast<std::size_t>(b)];
      const corpus::Normalizer::Matrix clip =
          model_.motion_normalizer.normalize(hold ? corpus::Normalizer::Matrix(take->row(start).replicate(Te, 1))
                                                  : corpus::Normalizer::Matrix(take->middleRows(start, Te)));
      input.middleRows(static_cast<Eigen::Index>(b) * Te, Te) = clip;
    }
    const auto& state = model_.model->encode(input);  // B x H
    out.middleRows(static_cast<Eigen::Index>(first), B) = state.cast<double>();
  }
  return out;
}

json learned_fgd_report(const std::string& encoder_path, const std::vector<const corpus::Take*>& takes,
                        const std::vector<const motion::FrameMatrix*>& other, const model::TrainedModel& model,
                        const std::vector<motion::FrameMatrix>& predicted, const metrics::GestureMetricsOptions& options,
                        std::ostream& log) {
  if (encoder_path.empty()) return {{key::kSkipped, "no feature encoder given (--feature-encoder RUN of pretrain-motion)"}};
  FeatureEncoder encoder(encoder_path, *model.representation, model.config.corpus.fps);
  const motion::FrameMatrix mean =
      model.motion_normalizer.denormalize(corpus::Normalizer::Matrix::Zero(1, model.motion_normalizer.model_dim()));
  std::vector<motion::FrameMatrix> held;
  for (const auto* t : takes) held.push_back(mean.replicate(t->num_frames(), 1));
  std::vector<const motion::FrameMatrix*> truth, own, mean_pose;
  for (std::size_t i = 0; i < takes.size(); ++i) {
    truth.push_back(&takes[i]->motion);
    own.push_back(&predicted[i]);
    mean_pose.push_back(&held[i]);
  }
  const int stride = std::max(1, static_cast<int>(std::lround(options.clip_stride_share * encoder.clip_frames())));
  const Eigen::MatrixXd t = encoder.features(truth, stride, options.max_clips);
  auto fgd = [&](const Eigen::MatrixXd& f) {
    return t.rows() >= 2 && f.rows() >= 2 ? metrics::json_number(metrics::frechet_distance_of_samples(t, f))
                                          : json(nullptr);
  };
  json s = json::object();
  s[key::kModelSource] = fgd(encoder.features(own, stride, options.max_clips));
  s[key::kMeanPose] = fgd(encoder.features(mean_pose, stride, options.max_clips));
  s[key::kMismatched] = fgd(encoder.features(other, stride, options.max_clips));
  s[key::kZeroVelocity] = fgd(encoder.features(truth, stride, options.max_clips, true));
  using metrics::format_number;
  log << "evaluate: learned-feature FGD (encoder " << encoder.hash() << "): model " << format_number(s[key::kModelSource], 3)
      << ", mismatched " << format_number(s[key::kMismatched], 3) << ", zero velocity "
      << format_number(s[key::kZeroVelocity], 3) << ", mean pose " << format_number(s[key::kMeanPose], 3) << "\n";
  return {{key::kSkipped, nullptr},
          {key::kEncoder, encoder.path()},
          {key::kEncoderHash, encoder.hash()},
          {key::kClipFrames, encoder.clip_frames()},
          {key::kFeatures, encoder.dims()},
          {"clips", t.rows()},
          {key::kSources, s}};
}

}  // namespace gesturegru::evaluate
