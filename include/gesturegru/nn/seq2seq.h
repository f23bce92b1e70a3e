// The sequence-to-sequence models of the paper, in three arrangements:
//   kMotionPretrain: motion encoder GRU over the seed frames -> residual motion decoder;
//   kSpeechShallow:  audio encoder GRU over the audio frames -> residual motion decoder;
//   kSpeechDeep:     audio encoder -> residual middle GRU z_t = e_t + GRU_mid(e_t) over the encoder's
//                    state sequence -> residual motion decoder.
// The encoder starts from h0 = 0; the decoder starts from the encoder's final state (deep: the final
// z_T). The middle GRU starts from 0. Encoder and decoder weights are untied.
// Parameter names ("encoder.gru.W_ih", ..., "decoder.out.b"; module = the first component):
// docs/nn.md, "Parameter names".
//
// Public sequence layout is BATCH-MAJOR: row b*T + t holds frame t of sequence b (B x T x D).
#pragma once

#include "gesturegru/nn/gru.h"
#include "gesturegru/nn/residual_decoder.h"
#include "gesturegru/nn/tensor.h"
#include "gesturegru/util/options.h"

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

namespace gesturegru::nn {

enum class Arrangement { kMotionPretrain, kSpeechShallow, kSpeechDeep };

// "motion_pretrain", "speech_shallow", "speech_deep".
std::string to_string(Arrangement arrangement);
// Inverse of to_string; ConfigError naming the value and the accepted names.
Arrangement parse_arrangement(const std::string& name);
// Every arrangement's name, in enum order.
std::vector<std::string> arrangement_names();

struct Seq2SeqConfig {
  Arrangement arrangement = Arrangement::kSpeechShallow;
  int input_dim = 27;       // encoder input features: 27 log-mel values (paper); = motion_dim when pretraining
  int motion_dim = 54;      // decoder input and output features (normalised motion vector)
  int hidden = 1024;        // paper: one GRU of 1024 units per encoder / middle / decoder
  int encoder_steps = 200;  // frames the encoder reads (paper: 200 audio or seed motion frames)
  int decoder_steps = 20;   // frames predicted (paper: 20 speech-to-motion, 15 pretraining)

  static constexpr const char* kSection = "model";
  // The registered fields' names: the keys "model.<name>" and the fields of a model section (a
  // checkpoint's header, an evaluation report's "model" block).
  static constexpr const char* kArrangementKey = "arrangement";
  static constexpr const char* kHiddenKey = "hidden";
  static constexpr const char* kEncoderStepsKey = "encoder_steps";
  static constexpr const char* kDecoderStepsKey = "decoder_steps";
  // Registers the keys "model.<field>" a config sets (input_dim and motion_dim come from the data).
  static void register_options(util::OptionRegistry<Seq2SeqConfig>& r);
  // ConfigError naming the field: the registered ranges, positive input_dim and motion_dim;
  // kMotionPretrain needs input_dim == motion_dim.
  void validate() const;
  // The paper's sizes for an arrangement (pretraining: input_dim = 54, 200 -> 15).
  static Seq2SeqConfig paper(Arrangement arrangement);
};

template <class T>
class Seq2Seq {
 public:
  explicit Seq2Seq(const Seq2SeqConfig& config);

  const Seq2SeqConfig& config() const { return config_; }
  // Encoder, middle (deep), decoder in that order, each as its layer's initialize().
  void initialize(Rng& rng);
  // Threads of every layer (Gru::set_threads; 0: nn::num_threads(), the process's default). A
  // model used from one thread while another model runs on another (predict's helper encoder)
  // gets 1 here, so the two do not start thread teams over the same cores.
  void set_threads(int n);
  // Every GRU's Gru::set_arithmetic (kBfloat16: inference only, the bfloat16 copies of the
  // recurrent weights taken now; backward() then throws ConfigError).
  void set_arithmetic(GruArithmetic arithmetic);

  // encoder_input: B*Te x Din batch-major (Te = config().encoder_steps), known_pose: B x D (the pose
  // before the predicted window: step-0 decoder input). B = known_pose.rows(). Returns the prediction
  // B*To x D batch-major, To = decoder_steps if > 0 else config().decoder_steps; the reference stays
  // valid until the next forward. ConfigError on shape mismatch (naming the argument).
  const Matrix<T>& forward(const Matrix<T>& encoder_input, const Matrix<T>& known_pose,
                           int decoder_steps = 0);
  // Inference in two halves; forward() is encode() then decode(). Every encoder window starts from
  // h0 = 0 and reads only its own input, so many windows can be encoded as one batch while the
  // caller chains the known poses between decodes (predict). backward() needs forward(): after
  // encode() or decode() alone it throws ConfigError. encode() and decode() use disjoint layers
  // and workspaces: one thread may run encode() while another runs decode().
  // encode: encoder_input B*Te x Din batch-major (B = rows / Te). Returns the decoder's initial
  // states, B x H (shallow: e_T; deep: z_T = e_T + m_T), valid until the next encode / forward.
  const Matrix<T>& encode(const Matrix<T>& encoder_input);
  // decode: initial_state B x H (rows of encode()'s result, in any order), known_pose B x D.
  // Returns the prediction B*To x D batch-major as forward(), valid until the next decode / forward.
  const Matrix<T>& decode(const Matrix<T>& initial_state, const Matrix<T>& known_pose, int decoder_steps = 0);

  // d_prediction: shape of the last forward's prediction. Accumulates (+=) into gradients() and
  // fills d_encoder_input() (B*Te x Din) and d_known_pose() (B x D). `module_done`, when given, is
  // called with a module's name as soon as this backward has finished its gradients, in backward
  // order: "decoder" (before the encoder's backward runs), "middle" (deep), "encoder" (a caller
  // may start summing a module's gradients across processes while the rest runs).
  void backward(const Matrix<T>& d_prediction,
                const std::function<void(const std::string& module)>& module_done = nullptr);
  const Matrix<T>& d_encoder_input() const { return d_encoder_input_bm_; }
  const Matrix<T>& d_known_pose() const { return d_known_pose_; }

  void zero_grad();
  // Parameters and their gradients, in the same order with the same names and shapes.
  std::vector<NamedTensor<T>> parameters();
  std::vector<NamedTensor<T>> gradients();
  // Modules present: {"encoder", "decoder"} or {"encoder", "middle", "decoder"}.
  std::vector<std::string> modules() const;
  std::int64_t parameter_count() const;

  Gru<T>& encoder() { return encoder_; }
  Gru<T>* middle() { return middle_.get(); }  // null unless kSpeechDeep
  ResidualDecoder<T>& decoder() { return decoder_; }

 private:
  Seq2SeqConfig config_;
  Gru<T> encoder_;
  std::unique_ptr<Gru<T>> middle_;
  ResidualDecoder<T> decoder_;
  int batch_ = 0;      // B of the last forward (0: none yet)
  // Whether the encoder's / decoder's stored activations are the last forward's (false after an
  // encode / decode of its own). One flag per half: encode() and decode() touch disjoint members,
  // so one thread may encode while another decodes.
  bool encoder_from_forward_ = false;
  bool decoder_from_forward_ = false;
  int out_steps_ = 0;
  // Workspaces (TM = time-major, BM = batch-major), reallocated only when B or To changes.
  void check_encoder_input(const Matrix<T>& encoder_input, int batch) const;
  Matrix<T> x_tm_;                // Te*B x Din   encoder input, time-major
  Matrix<T> zeros_h_;             // B x H        zero initial state of the encoder (and middle GRU)
  Matrix<T> decoder_h0_;          // B x H        the decoder's initial state: e_T or z_T = e_T + m_T
  Matrix<T> prediction_bm_;       // B*To x D
  Matrix<T> d_prediction_tm_;     // To*B x D
  Matrix<T> d_h0_;                // B x H        gradient of the decoder's initial state
  Matrix<T> d_enc_states_;        // Te*B x H     gradient of every encoder state
  Matrix<T> d_mid_states_;        // Te*B x H     gradient of every middle-GRU state (deep)
  Matrix<T> d_encoder_input_tm_;  // Te*B x Din
  Matrix<T> d_encoder_input_bm_;  // B*Te x Din
  Matrix<T> d_known_pose_;        // B x D
};

// Copies every parameter of `module` (e.g. "decoder": the pretrained motion decoder into a speech
// model) from `from` to `to`. ConfigError naming the tensor when it is missing in `to` or its shape
// differs; nothing is copied then.
template <class T>
void copy_module(Seq2Seq<T>& from, Seq2Seq<T>& to, const std::string& module);
// The same on tensor lists (e.g. read from a checkpoint into views of a model).
template <class T>
void copy_module(const std::vector<NamedTensor<T>>& from, const std::vector<NamedTensor<T>>& to,
                 const std::string& module);

}  // namespace gesturegru::nn
