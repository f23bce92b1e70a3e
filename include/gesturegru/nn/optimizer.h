// Optimisers over a model's named parameters: plain SGD (Martinez's default), SGD with momentum and
// Adam, all with optional global gradient-norm clipping and staircase learning-rate decay. Any
// module ("encoder", "middle", "decoder") can be frozen: its parameters are neither updated nor
// counted in the global norm (as TF excludes non-trainable variables). Deterministic: no randomness.
#pragma once

#include "gesturegru/nn/tensor.h"
#include "gesturegru/util/options.h"

#include <cstdint>
#include <string>
#include <vector>

namespace gesturegru::nn {

enum class OptimizerKind { kSgd, kMomentum, kAdam };
// "sgd", "momentum", "adam".
std::string to_string(OptimizerKind kind);
// Inverse of to_string; ConfigError naming the value.
OptimizerKind parse_optimizer_kind(const std::string& name);

struct OptimizerOptions {
  OptimizerKind kind = OptimizerKind::kSgd;  // Martinez: plain SGD
  double learning_rate = 0.005;              // Martinez's default
  double lr_decay = 0.95;                    // lr *= lr_decay every lr_decay_every steps (Martinez)
  std::int64_t lr_decay_every = 10000;       // staircase period in steps; 0 disables decay
  double clip_global_norm = 5.0;             // TF clip_by_global_norm: g *= c / max(|g|, c); <= 0 off
  double momentum = 0.9;                     // kMomentum: v = mu v + g; p -= lr v (PyTorch form)
  double beta1 = 0.9;                        // kAdam: PyTorch defaults, with bias correction
  double beta2 = 0.999;
  double epsilon = 1e-8;

  static constexpr const char* kSection = "optim";
  static void register_options(util::OptionRegistry<OptimizerOptions>& r);

  // ConfigError naming the key ("optim.learning_rate") for a value outside its registered range.
  void validate() const;
};

struct OptimizerStepStats {
  double grad_norm = 0;      // global L2 norm of the non-frozen gradients before clipping
  double clip_scale = 1;     // factor applied to the gradients (1 when not clipped)
  double learning_rate = 0;  // rate used for this step
};

template <class T>
class Optimizer {
 public:
  // Binds to the parameters and their gradients (same names and shapes, e.g. model.parameters() and
  // model.gradients()); ConfigError when they do not correspond. Allocates the state (zeros).
  Optimizer(const OptimizerOptions& options, std::vector<NamedTensor<T>> parameters,
            std::vector<NamedTensor<T>> gradients);

  // Modules whose parameters stay fixed; ConfigError naming an unknown module.
  void set_frozen_modules(const std::vector<std::string>& modules);
  const std::vector<std::string>& frozen_modules() const { return frozen_; }

  // One update from the current gradients (which it may scale in place when clipping); then
  // step_count() increases by one.
  OptimizerStepStats step();

  // lr * lr_decay^floor(step_count / lr_decay_every).
  double learning_rate() const;
  std::int64_t step_count() const { return step_count_; }
  void set_step_count(std::int64_t count);

  // State tensors for checkpoints (write into them to restore): "velocity.<param>" (momentum),
  // "adam_m.<param>" and "adam_v.<param>" (Adam), module = the parameter's module; empty for SGD.
  std::vector<NamedTensor<T>> state();

 private:
  bool is_frozen(const std::string& module) const;

  OptimizerOptions options_;
  std::vector<NamedTensor<T>> params_;
  std::vector<NamedTensor<T>> grads_;
  std::vector<std::string> frozen_;
  std::vector<Matrix<T>> slot1_;  // velocity or Adam m, one per parameter
  std::vector<Matrix<T>> slot2_;  // Adam v
  std::int64_t step_count_ = 0;
};

}  // namespace gesturegru::nn
