#include "gesturegru/nn/optimizer.h"

#include "gesturegru/util/error.h"

#include <algorithm>
#include <cmath>
#include <iterator>

namespace gesturegru::nn {

namespace {
constexpr const char* kKindNames[] = {"sgd", "momentum", "adam"};  // in enum order
}  // namespace

std::string to_string(OptimizerKind kind) { return kKindNames[static_cast<int>(kind)]; }

OptimizerKind parse_optimizer_kind(const std::string& name) {
  for (int i = 0; i < static_cast<int>(std::size(kKindNames)); ++i) {
    if (name == kKindNames[i]) return static_cast<OptimizerKind>(i);
  }
  throw ConfigError("optimizer '" + name + "': expected sgd, momentum or adam");
}

void OptimizerOptions::register_options(util::OptionRegistry<OptimizerOptions>& r) {
  using util::above;
  using util::above_to;
  using util::at_least;
  using util::from_below;
  using O = OptimizerOptions;
  r.named_field(
      "kind", &O::kind, "optimiser (Martinez: plain SGD)", {std::begin(kKindNames), std::end(kKindNames)},
      [](OptimizerKind k) { return to_string(k); }, [](const std::string& s) { return parse_optimizer_kind(s); });
  r.field("learning_rate", &O::learning_rate, "initial learning rate (Martinez: 0.005)", above(0));
  r.field("lr_decay", &O::lr_decay, "learning-rate factor every lr_decay_every steps", above_to(0, 1));
  r.field("lr_decay_every", &O::lr_decay_every, "steps between learning-rate decays (0: no decay)", at_least(0));
  r.field("clip_global_norm", &O::clip_global_norm, "global gradient-norm clipping threshold (0: off)", at_least(0));
  r.field("momentum", &O::momentum, "momentum factor (optim.kind momentum)", from_below(0, 1));
  r.field("beta1", &O::beta1, "Adam first-moment decay", from_below(0, 1));
  r.field("beta2", &O::beta2, "Adam second-moment decay", from_below(0, 1));
  r.field("epsilon", &O::epsilon, "Adam denominator epsilon", above_to(0, 1));
}

void OptimizerOptions::validate() const { util::check_options(*this); }

template <class T>
Optimizer<T>::Optimizer(const OptimizerOptions& options, std::vector<NamedTensor<T>> parameters,
                        std::vector<NamedTensor<T>> gradients)
    : options_(options), params_(std::move(parameters)), grads_(std::move(gradients)) {
  options_.validate();
  if (params_.size() != grads_.size()) {
    throw ConfigError("optimizer: " + std::to_string(params_.size()) + " parameters but " +
                      std::to_string(grads_.size()) + " gradients");
  }
  for (size_t i = 0; i < params_.size(); ++i) {
    if (params_[i].name != grads_[i].name || params_[i].rows != grads_[i].rows || params_[i].cols != grads_[i].cols) {
      throw ConfigError("optimizer: parameter '" + params_[i].name + "' does not match gradient '" +
                        grads_[i].name + "'");
    }
  }
  for (const auto& p : params_) {
    if (options_.kind != OptimizerKind::kSgd) slot1_.push_back(Matrix<T>::Zero(p.rows, p.cols));
    if (options_.kind == OptimizerKind::kAdam) slot2_.push_back(Matrix<T>::Zero(p.rows, p.cols));
  }
}

template <class T>
void Optimizer<T>::set_frozen_modules(const std::vector<std::string>& modules) {
  for (const auto& m : modules) {
    const bool known = std::any_of(params_.begin(), params_.end(), [&](const auto& p) { return p.module == m; });
    if (!known) {
      std::string have;
      for (const auto& p : params_) {
        if (have.find(p.module) == std::string::npos) have += (have.empty() ? "" : ", ") + p.module;
      }
      throw ConfigError("freeze: unknown module '" + m + "' (the model has: " + have + ")");
    }
  }
  frozen_ = modules;
}

template <class T>
bool Optimizer<T>::is_frozen(const std::string& module) const {
  return std::find(frozen_.begin(), frozen_.end(), module) != frozen_.end();
}

template <class T>
double Optimizer<T>::learning_rate() const {
  if (options_.lr_decay_every <= 0) return options_.learning_rate;
  const double periods = static_cast<double>(step_count_ / options_.lr_decay_every);
  return options_.learning_rate * std::pow(options_.lr_decay, periods);
}

template <class T>
void Optimizer<T>::set_step_count(std::int64_t count) {
  if (count < 0) throw ConfigError("optimizer: step count must be >= 0, got " + std::to_string(count));
  step_count_ = count;
}

template <class T>
OptimizerStepStats Optimizer<T>::step() {
  OptimizerStepStats stats;
  stats.learning_rate = learning_rate();
  // Global norm over the trainable gradients, accumulated in double.
  double sq = 0;
  for (size_t i = 0; i < grads_.size(); ++i) {
    if (is_frozen(grads_[i].module)) continue;
    sq += grads_[i].map().template cast<double>().squaredNorm();
  }
  stats.grad_norm = std::sqrt(sq);
  if (!std::isfinite(stats.grad_norm)) {
    throw RuntimeFailure("optimizer step " + std::to_string(step_count_) + ": gradient norm is not finite");
  }
  const double clip = options_.clip_global_norm;
  if (clip > 0 && stats.grad_norm > clip) stats.clip_scale = clip / stats.grad_norm;
  const T lr = static_cast<T>(stats.learning_rate);
  const T scale = static_cast<T>(stats.clip_scale);
  const std::int64_t t = step_count_ + 1;  // Adam's bias-correction step
  for (size_t i = 0; i < params_.size(); ++i) {
    if (is_frozen(params_[i].module)) continue;
    auto p = params_[i].map();
    auto g = grads_[i].map();
    if (stats.clip_scale != 1) g *= scale;
    switch (options_.kind) {
      case OptimizerKind::kSgd:
        p.noalias() -= lr * g;
        break;
      case OptimizerKind::kMomentum: {
        auto& v = slot1_[i];
        v = static_cast<T>(options_.momentum) * v + g;
        p.noalias() -= lr * v;
        break;
      }
      case OptimizerKind::kAdam: {
        auto& m = slot1_[i];
        auto& v = slot2_[i];
        const T b1 = static_cast<T>(options_.beta1), b2 = static_cast<T>(options_.beta2);
        m = b1 * m + (T(1) - b1) * g;
        v.array() = b2 * v.array() + (T(1) - b2) * g.array().square();
        const T c1 = static_cast<T>(1.0 - std::pow(options_.beta1, static_cast<double>(t)));
        const T c2 = static_cast<T>(1.0 - std::pow(options_.beta2, static_cast<double>(t)));
        // PyTorch: p -= lr * m_hat / (sqrt(v_hat) + eps)
        p.array() -= lr * (m.array() / c1) / ((v.array() / c2).sqrt() + static_cast<T>(options_.epsilon));
        break;
      }
    }
  }
  ++step_count_;
  return stats;
}

template <class T>
std::vector<NamedTensor<T>> Optimizer<T>::state() {
  std::vector<NamedTensor<T>> out;
  auto add = [&](const std::string& prefix, std::vector<Matrix<T>>& slots) {
    for (size_t i = 0; i < slots.size(); ++i) {
      out.push_back(NamedTensor<T>{prefix + params_[i].name, params_[i].module, static_cast<int>(slots[i].rows()),
                                   static_cast<int>(slots[i].cols()), slots[i].data()});
    }
  };
  if (options_.kind == OptimizerKind::kMomentum) add("velocity.", slot1_);
  if (options_.kind == OptimizerKind::kAdam) {
    add("adam_m.", slot1_);
    add("adam_v.", slot2_);
  }
  return out;
}

template class Optimizer<float>;
template class Optimizer<double>;

}  // namespace gesturegru::nn
