// Seq2Seq arrangements. B batch, Te encoder steps, To decoder steps, Din encoder features, D motion
// features, H hidden units. Public sequences are batch-major (row b*T + t); the layers run
// time-major (row t*B + b), converted here once per call.
#include "gesturegru/nn/seq2seq.h"

#include "common.h"
#include "gesturegru/util/error.h"

#include <algorithm>
#include <iterator>
#include <map>

namespace gesturegru::nn {

using detail::shape;

namespace {

// Row o*inner + i of `from` -> row i*outer + o of `to`: batch-major (row b*T + t) -> time-major
// (row t*B + b) with (outer, inner) = (B, T), and back with (T, B).
template <class T>
void reorder_rows(const Matrix<T>& from, int outer, int inner, Matrix<T>& to) {
  to.resize(from.rows(), from.cols());
  for (Eigen::Index o = 0; o < outer; ++o) {
    for (Eigen::Index i = 0; i < inner; ++i) to.row(i * outer + o) = from.row(o * inner + i);
  }
}

constexpr const char* kArrangementNames[] = {"motion_pretrain", "speech_shallow", "speech_deep"};  // in enum order

}  // namespace

std::string to_string(Arrangement arrangement) { return kArrangementNames[static_cast<int>(arrangement)]; }

std::vector<std::string> arrangement_names() { return {std::begin(kArrangementNames), std::end(kArrangementNames)}; }

Arrangement parse_arrangement(const std::string& name) {
  std::string accepted;
  for (int i = 0; i < static_cast<int>(std::size(kArrangementNames)); ++i) {
    if (name == kArrangementNames[i]) return static_cast<Arrangement>(i);
    accepted += (accepted.empty() ? "" : ", ") + std::string(kArrangementNames[i]);
  }
  throw ConfigError("arrangement '" + name + "': expected one of " + accepted);
}

void Seq2SeqConfig::register_options(util::OptionRegistry<Seq2SeqConfig>& r) {
  using util::between;
  using S = Seq2SeqConfig;
  r.named_field(
      S::kArrangementKey, &S::arrangement,
      "network: motion pretraining, speech shallow or speech deep (set by the executable / --arch)",
      arrangement_names(), [](Arrangement a) { return to_string(a); },
      [](const std::string& s) { return parse_arrangement(s); });
  r.field(S::kHiddenKey, &S::hidden, "GRU units of encoder, middle and decoder (paper: 1024)", between(1, 16384));
  r.field(S::kEncoderStepsKey, &S::encoder_steps, "frames the encoder reads (paper: 200 audio or seed motion frames)",
          between(1, 100000));
  r.field(S::kDecoderStepsKey, &S::decoder_steps, "motion frames predicted per window (paper: 15 pretraining, 20 speech)",
          between(1, 100000));
}

void Seq2SeqConfig::validate() const {
  util::check_options(*this);
  auto positive = [](int v, const char* field) {
    if (v <= 0) throw ConfigError(std::string("model.") + field + " must be positive, got " + std::to_string(v));
  };
  positive(input_dim, "input_dim");
  positive(motion_dim, "motion_dim");
  if (arrangement == Arrangement::kMotionPretrain && input_dim != motion_dim) {
    throw ConfigError("model.input_dim (" + std::to_string(input_dim) + ") must equal model.motion_dim (" +
                      std::to_string(motion_dim) + ") for motion_pretrain: the encoder reads motion");
  }
}

Seq2SeqConfig Seq2SeqConfig::paper(Arrangement arrangement) {
  Seq2SeqConfig c;  // the defaults are the paper's speech-to-motion sizes
  c.arrangement = arrangement;
  if (arrangement == Arrangement::kMotionPretrain) {
    c.input_dim = 54;
    c.decoder_steps = 15;
  }
  return c;
}

namespace {
const Seq2SeqConfig& validated(const Seq2SeqConfig& c) {
  c.validate();
  return c;
}
}  // namespace

template <class T>
Seq2Seq<T>::Seq2Seq(const Seq2SeqConfig& config)
    : config_(validated(config)),
      encoder_(config.input_dim, config.hidden),
      decoder_(config.motion_dim, config.hidden) {
  if (config.arrangement == Arrangement::kSpeechDeep) {
    middle_ = std::make_unique<Gru<T>>(config.hidden, config.hidden);
  }
}

template <class T>
void Seq2Seq<T>::initialize(Rng& rng) {
  encoder_.initialize(rng);
  if (middle_) middle_->initialize(rng);
  decoder_.initialize(rng);
}

template <class T>
void Seq2Seq<T>::set_threads(int n) {
  encoder_.set_threads(n);
  if (middle_) middle_->set_threads(n);
  decoder_.set_threads(n);
}

template <class T>
void Seq2Seq<T>::set_arithmetic(GruArithmetic arithmetic) {
  encoder_.set_arithmetic(arithmetic);
  if (middle_) middle_->set_arithmetic(arithmetic);
  decoder_.gru().set_arithmetic(arithmetic);
}

template <class T>
void Seq2Seq<T>::check_encoder_input(const Matrix<T>& encoder_input, int batch) const {
  const int Te = config_.encoder_steps;
  if (batch <= 0 || encoder_input.rows() != static_cast<Eigen::Index>(batch) * Te ||
      encoder_input.cols() != config_.input_dim) {
    throw ConfigError("Seq2Seq: encoder_input is " + shape(encoder_input.rows(), encoder_input.cols()) +
                      ", expected (" + std::to_string(std::max(batch, 1)) + "*" + std::to_string(Te) + ") x " +
                      std::to_string(config_.input_dim));
  }
}

template <class T>
const Matrix<T>& Seq2Seq<T>::encode(const Matrix<T>& encoder_input) {
  const int Te = config_.encoder_steps, H = config_.hidden;
  const int B = static_cast<int>(encoder_input.rows() / Te);
  check_encoder_input(encoder_input, B);
  encoder_from_forward_ = false;  // the stored activations no longer belong to one forward
  if (zeros_h_.rows() != B) zeros_h_ = Matrix<T>::Zero(B, H);
  reorder_rows(encoder_input, B, Te, x_tm_);
  // Encoder from h0 = 0 over Te steps.
  encoder_.forward_sequence(x_tm_, zeros_h_, B);
  if (middle_) {
    // Deep: m = GRU_mid(e) over the encoder's state sequence, z_t = e_t + m_t; z_T starts the decoder.
    middle_->forward_sequence(encoder_.states(), zeros_h_, B);
    decoder_h0_ = encoder_.state(Te - 1) + middle_->state(Te - 1);
  } else {
    // Shallow: the encoder's final state starts the decoder.
    decoder_h0_ = encoder_.state(Te - 1);
  }
  return decoder_h0_;
}

template <class T>
const Matrix<T>& Seq2Seq<T>::decode(const Matrix<T>& initial_state, const Matrix<T>& known_pose,
                                    int decoder_steps) {
  const int B = static_cast<int>(known_pose.rows());
  const int To = decoder_steps > 0 ? decoder_steps : config_.decoder_steps;
  if (B <= 0 || known_pose.cols() != config_.motion_dim) {
    throw ConfigError("Seq2Seq: known_pose is " + shape(known_pose.rows(), known_pose.cols()) +
                      ", expected B x " + std::to_string(config_.motion_dim));
  }
  detail::check_shape("Seq2Seq decode: initial_state", initial_state, B, config_.hidden,
                      " (one row per known_pose row)");
  decoder_from_forward_ = false;
  decoder_.forward(initial_state, known_pose, To);
  reorder_rows(decoder_.prediction(), To, B, prediction_bm_);
  return prediction_bm_;
}

template <class T>
const Matrix<T>& Seq2Seq<T>::forward(const Matrix<T>& encoder_input, const Matrix<T>& known_pose,
                                     int decoder_steps) {
  const int B = static_cast<int>(known_pose.rows());
  if (B <= 0 || known_pose.cols() != config_.motion_dim) {
    throw ConfigError("Seq2Seq forward: known_pose is " + shape(known_pose.rows(), known_pose.cols()) +
                      ", expected B x " + std::to_string(config_.motion_dim));
  }
  check_encoder_input(encoder_input, B);
  decode(encode(encoder_input), known_pose, decoder_steps);
  encoder_from_forward_ = decoder_from_forward_ = true;
  batch_ = B;
  out_steps_ = decoder_steps > 0 ? decoder_steps : config_.decoder_steps;
  return prediction_bm_;
}

template <class T>
void Seq2Seq<T>::backward(const Matrix<T>& d_prediction,
                          const std::function<void(const std::string& module)>& module_done) {
  const int B = batch_, Te = config_.encoder_steps, To = out_steps_;
  if (B == 0 || !encoder_from_forward_ || !decoder_from_forward_) throw ConfigError("Seq2Seq backward: needs a forward() first (encode / decode alone keep no gradient path)");
  detail::check_shape("Seq2Seq backward: d_prediction", d_prediction, prediction_bm_.rows(), prediction_bm_.cols());
  reorder_rows(d_prediction, B, To, d_prediction_tm_);
  decoder_.backward(d_prediction_tm_, &d_h0_, &d_known_pose_);
  if (module_done) module_done("decoder");
  if (middle_) {
    // z_T = e_T + m_T:  dm_T = dz_T (only the final middle state is used) ...
    middle_->backward_from_final(d_h0_, &d_enc_states_, nullptr);
    if (module_done) module_done("middle");
    // ... and de_t = (gradient through the middle GRU's inputs) + dz_T at t = T (residual).
    d_enc_states_.bottomRows(B) += d_h0_;
    encoder_.backward_sequence(d_enc_states_, &d_encoder_input_tm_, nullptr);
  } else {
    encoder_.backward_from_final(d_h0_, &d_encoder_input_tm_, nullptr);
  }
  if (module_done) module_done("encoder");
  reorder_rows(d_encoder_input_tm_, Te, B, d_encoder_input_bm_);
}

template <class T>
void Seq2Seq<T>::zero_grad() {
  encoder_.zero_grad();
  if (middle_) middle_->zero_grad();
  decoder_.zero_grad();
}

template <class T>
std::vector<NamedTensor<T>> Seq2Seq<T>::parameters() {
  auto all = encoder_.params().named("encoder.gru.", "encoder");
  if (middle_) {
    for (auto& t : middle_->params().named("middle.gru.", "middle")) all.push_back(t);
  }
  for (auto& t : decoder_.named_parameters("decoder.", "decoder")) all.push_back(t);
  return all;
}

template <class T>
std::vector<NamedTensor<T>> Seq2Seq<T>::gradients() {
  auto all = encoder_.grads().named("encoder.gru.", "encoder");
  if (middle_) {
    for (auto& t : middle_->grads().named("middle.gru.", "middle")) all.push_back(t);
  }
  for (auto& t : decoder_.named_gradients("decoder.", "decoder")) all.push_back(t);
  return all;
}

template <class T>
std::vector<std::string> Seq2Seq<T>::modules() const {
  if (middle_) return {"encoder", "middle", "decoder"};
  return {"encoder", "decoder"};
}

template <class T>
std::int64_t Seq2Seq<T>::parameter_count() const {
  std::int64_t n = 0;
  for (const auto& t : const_cast<Seq2Seq<T>*>(this)->parameters()) n += t.size();
  return n;
}

template <class T>
void copy_module(const std::vector<NamedTensor<T>>& from, const std::vector<NamedTensor<T>>& to,
                 const std::string& module) {
  std::map<std::string, const NamedTensor<T>*> target;
  for (const auto& t : to) target[t.name] = &t;
  std::vector<std::pair<const NamedTensor<T>*, const NamedTensor<T>*>> pairs;
  for (const auto& src : from) {
    if (src.module != module) continue;
    auto it = target.find(src.name);
    if (it == target.end()) {
      throw ConfigError("copy of module '" + module + "': tensor '" + src.name + "' does not exist in the target model");
    }
    const NamedTensor<T>& dst = *it->second;
    if (dst.rows != src.rows || dst.cols != src.cols) {
      throw ConfigError("copy of module '" + module + "': tensor '" + src.name + "' is " +
                        shape(src.rows, src.cols) + " in the source but " + shape(dst.rows, dst.cols) +
                        " in the target");
    }
    pairs.emplace_back(&src, &dst);
  }
  if (pairs.empty()) throw ConfigError("copy of module '" + module + "': the source has no such tensors");
  for (const auto& [src, dst] : pairs) dst->map() = src->map();
}

template <class T>
void copy_module(Seq2Seq<T>& from, Seq2Seq<T>& to, const std::string& module) {
  copy_module<T>(from.parameters(), to.parameters(), module);
}

template class Seq2Seq<float>;
template class Seq2Seq<double>;
template void copy_module(Seq2Seq<float>&, Seq2Seq<float>&, const std::string&);
template void copy_module(Seq2Seq<double>&, Seq2Seq<double>&, const std::string&);
template void copy_module(const std::vector<NamedTensor<float>>&, const std::vector<NamedTensor<float>>&,
                          const std::string&);
template void copy_module(const std::vector<NamedTensor<double>>&, const std::vector<NamedTensor<double>>&,
                          const std::string&);

}  // namespace gesturegru::nn
