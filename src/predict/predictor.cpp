// The Predictor: windows of speech features through the model, chained into whole takes, and the
// writing of one take (the batch layer over files is in predict_files.cpp).
#include "gesturegru/predict/predictor.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <condition_variable>
#include <exception>
#include <mutex>
#include <thread>

#include "gesturegru/audio/audio_file.h"
#include "gesturegru/motion/bvh.h"
#include "gesturegru/motion/expmap_representation.h"
#include "gesturegru/motion/resample.h"
#include "gesturegru/nn/tensor.h"
#include "gesturegru/util/error.h"
#include "gesturegru/util/npy.h"

namespace gesturegru::predict {

using Mat = nn::Matrix<float>;

Predictor::Predictor(model::TrainedModel model, const config::PredictOptions& options, const metrics::RealismOptions& realism,
                     const nn::NumericsOptions& numerics, int threads)
    : model_(std::move(model)), options_(options), numerics_(numerics), threads_(threads), realism_(realism) {
  const nn::Seq2SeqConfig& mc = model_.model_config;
  if (mc.arrangement == nn::Arrangement::kMotionPretrain) {
    throw DataError("model '" + model_.path +
                    "' is a motion pretraining model (motion -> motion); predict needs a speech-to-motion model "
                    "(a train-speech2motion run)");
  }
  options_.validate();
  hop_ = options_.hop > 0 ? options_.hop : mc.decoder_steps;
  if (hop_ > mc.decoder_steps) {
    throw ConfigError("config key 'predict.hop' is " + std::to_string(hop_) + " but the model predicts only " +
                      std::to_string(mc.decoder_steps) + " frames per window (frames in between would be missing)");
  }
  newest_join_ = options_.join == config::WindowJoin::kNewest;
  arithmetic_ = options_.arithmetic;
  // After the weights are loaded: the bfloat16 copies of the recurrent weights are taken now.
  try {
    model_.model->set_arithmetic(arithmetic_);
  } catch (const ConfigError& e) {  // e.g. a CPU without AVX512_BF16
    throw ConfigError("config key 'predict.arithmetic' is '" + nn::to_string(options_.arithmetic) + "': " + e.what());
  }
  join_blend_ = options_.join_blend < 0 ? hop_ : std::min(options_.join_blend, hop_);
  batch_ = config::predict_batch_rows(options_);
  encode_batch_ = options_.encode_batch > 0 ? options_.encode_batch : config::kDefaultEncodeBatch;
  const auto formats = model_.representation->formats();
  const bool stream_only = !config::is_motion_file_format(options_.format);  // checked by run()
  if (options_.format != "npy" && !stream_only &&
      std::find(formats.begin(), formats.end(), options_.format) == formats.end()) {
    std::string allowed = "npy";
    for (const auto& f : formats) allowed += ", " + f;
    throw ConfigError("config key 'predict.format' is '" + options_.format + "' but the model's " +
                      model_.representation->kind() + " representation writes " + allowed);
  }

  // The seed pose in normalised space: the training mean is 0 there.
  seed_pose_ = Mat::Zero(1, mc.motion_dim);
  if (options_.seed_pose != "mean") {
    const motion::FrameMatrix seed = model_.representation->load(options_.seed_pose, model_fps());
    if (seed.rows() == 0) throw DataError("config key 'predict.seed_pose': '" + options_.seed_pose + "' has no frames");
    seed_pose_ = model_.motion_normalizer.normalize(seed.bottomRows(1));
  }
  // Silence as the extractor computes it: every band at the log floor.
  corpus::Normalizer::Matrix floor_frame(1, model_.audio_normalizer.full_dim());
  floor_frame.setConstant(static_cast<float>(std::log(model_.config.audio.log_floor)));
  silence_ = model_.audio_normalizer.normalize(floor_frame);
  set_safeguards();
}

void Predictor::set_safeguards() {
  const nn::Seq2SeqConfig& mc = model_.model_config;
  // Clamp bounds from the training range stored with the statistics (a model trained before the
  // range was stored has none: no clamp).
  Eigen::VectorXf low, high;
  if (model_.audio_normalizer.has_range()) model_.audio_normalizer.model_range(0.0, &low, &high);
  if (options_.clamp_features && low.size() > 0) {
    feature_low_ = low.transpose();
    feature_high_ = high.transpose();
  }
  // The rest gate's floor: the mean of the bands' minima (the corpus mean is 0 in normalised units).
  const float floor_energy = low.size() > 0 ? low.mean() : 0.0f;
  if (options_.clamp_margin >= 0 && model_.motion_normalizer.has_range()) {
    Eigen::VectorXf motion_low, motion_high;
    model_.motion_normalizer.model_range(options_.clamp_margin, &motion_low, &motion_high);
    motion_low_ = motion_low.transpose();
    motion_high_ = motion_high.transpose();
  }
  if (options_.step_margin >= 0 && model_.motion_normalizer.has_step_range()) {
    Eigen::VectorXf step_low, step_high;
    model_.motion_normalizer.model_step_range(options_.step_margin, &step_low, &step_high);
    step_low_ = step_low.transpose();
    step_high_ = step_high.transpose();
  }
  bound_features(silence_);
  if (options_.pose_margin >= 0 && model_.pose_range) {
    // On only when the mean pose itself is in range, so that a blend can reach it.
    const Mat mean = Mat::Zero(1, mc.motion_dim);
    pose_guard_ = metrics::in_range_frames(metrics::root_relative_positions(model_.motion_normalizer.denormalize(mean),
                                                                          *model_.representation, model_fps()),
                                           *model_.pose_range, options_.pose_margin)[0] != 0;
  }
  if (options_.rest_seconds > 0 && low.size() > 0) {
    rest_frames_ = std::max(1, static_cast<int>(std::lround(options_.rest_seconds * model_.config.audio.fps)));
    quiet_energy_ = static_cast<float>((1.0 - options_.rest_threshold) * floor_energy);
    steady_frames_ = options_.rest_steadiness > 0 ? static_cast<int>(std::lround(options_.rest_steady_seconds * model_.config.audio.fps)) : 0;
    steady_spread_ = static_cast<float>(options_.rest_steadiness);
  }
}

void Predictor::keep_in_pose_range(Mat& frames) const {
  if (!pose_guard_ || frames.rows() == 0) return;
  const motion::MotionRepresentation& rep = *model_.representation;
  const double margin = options_.pose_margin;
  auto in_range = [&](const Mat& normalised) {
    return metrics::in_range_frames(
        metrics::root_relative_positions(model_.motion_normalizer.denormalize(normalised), rep, model_fps()),
        *model_.pose_range, margin);
  };
  const std::vector<unsigned char> inside = in_range(frames);
  Mat row(1, frames.cols());
  for (Eigen::Index r = 0; r < frames.rows(); ++r) {
    if (inside[static_cast<std::size_t>(r)]) continue;
    // Bisection on the blend towards the mean pose (0 in normalised units, in range: checked once).
    double keep = 0, out = 1;
    for (int step = 0; step < 8; ++step) {
      const double mid = 0.5 * (keep + out);
      row = static_cast<float>(mid) * frames.row(r);
      (in_range(row)[0] ? keep : out) = mid;
    }
    frames.row(r) *= static_cast<float>(keep);
  }
}

bool Predictor::window_rests(const Mat& rows, Eigen::Index end) const {
  if (rest_frames_ == 0) return false;
  if (end >= rest_frames_) {
    bool quiet = true;
    for (Eigen::Index r = end - rest_frames_; r < end && quiet; ++r) quiet = rows.row(r).mean() < quiet_energy_;
    if (quiet) return true;
  }
  if (steady_frames_ == 0 || end < steady_frames_) return false;
  double sum = 0, sum_squares = 0;
  for (Eigen::Index r = end - steady_frames_; r < end; ++r) {
    const double energy = rows.row(r).mean();
    sum += energy;
    sum_squares += energy * energy;
  }
  const double mean = sum / steady_frames_;
  return std::sqrt(std::max(0.0, sum_squares / steady_frames_ - mean * mean)) < steady_spread_;
}

void Predictor::bound_features(Mat& rows) const {
  if (feature_low_.size() == 0) return;
  for (Eigen::Index r = 0; r < rows.rows(); ++r) rows.row(r) = rows.row(r).cwiseMax(feature_low_).cwiseMin(feature_high_);
}

void Predictor::bound_steps(Mat& windows, const Mat& known) const {
  if (step_low_.size() == 0 || known.rows() == 0) return;
  const Eigen::Index To = windows.rows() / known.rows();
  for (Eigen::Index b = 0; b < known.rows(); ++b) {
    for (Eigen::Index t = 0; t < To; ++t) {
      const Eigen::Index r = b * To + t;
      for (Eigen::Index c = 0; c < windows.cols(); ++c) {
        // Only a change outside the bounds is rewritten: before + (p - before) need not be p in
        // float, and a clamp that does not bite must leave the frame as decoded.
        const float before = t == 0 ? known(b, c) : windows(r - 1, c);
        const float change = windows(r, c) - before;
        if (change < step_low_(c)) windows(r, c) = before + step_low_(c);
        else if (change > step_high_(c)) windows(r, c) = before + step_high_(c);
      }
    }
  }
}

void Predictor::bound_motion(Mat& frames) const {
  if (motion_low_.size() == 0) return;
  for (Eigen::Index r = 0; r < frames.rows(); ++r) {
    frames.row(r) = frames.row(r).cwiseMax(motion_low_).cwiseMin(motion_high_);
  }
}

audio::FeatureMatrix Predictor::features(const audio::AudioClip& clip) const {
  const audio::LogMelExtractor extractor(model_.config.audio, clip.sample_rate);
  return extractor.compute(clip.samples);
}

int Predictor::window_count(int frames) const {
  const int To = model_.model_config.decoder_steps;
  if (frames <= To) return 1;
  return (frames - To + hop_ - 1) / hop_ + 1;
}

float Predictor::window_weight(int j, bool has_previous, bool has_next) const {
  // Linear ramps over the overlaps (none for the first window's start and the last window's end),
  // 1 elsewhere.
  const int To = model_.model_config.decoder_steps, L = To - hop_;
  float w = 1.0f;
  if (has_previous && j < L) w *= static_cast<float>(j + 1) / static_cast<float>(L + 1);
  if (has_next && j >= To - L) w *= static_cast<float>(To - j) / static_cast<float>(L + 1);
  return w;
}

void Predictor::join_newest(const Mat& window, const Mat& known, int k, const Mat& previous, int count,
                            Mat& out) const {
  const int first = newest_offset(k), blend = k == 0 ? 0 : join_blend_;  // the first window joins nothing
  // The jump at the join: the frame written last against this window's own pose of that frame.
  const auto before = first > 0 ? window.row(first - 1) : known.row(0);
  for (int r = 0; r < count; ++r) {
    if (r < blend) {
      const float c = static_cast<float>(blend - r) / static_cast<float>(blend + 1);
      out.row(r) = window.row(first + r) + c * (previous.row(0) - before);
    } else {
      out.row(r) = window.row(first + r);
    }
  }
}

int Predictor::output_frame_count(int frames) const {
  if (frames <= 0) return 0;
  return motion::make_resample_grid(frames, model_fps(), output_fps()).frames_out;
}

// The clips of one predict() call, run together as batch rows.
struct Predictor::Batch {
  // Per clip i: audio normalised and padded with silence, so that padded row p is audio frame
  // p - (Te - To) and window k reads rows [k hop, k hop + Te) (rows x Din); overlap-add sums
  // (covered x Dm, normalised space) and weights (covered) over the covered frames; `known`, the
  // next window's step-0 pose (1 x Dm); the clip's frames and windows.
  std::vector<Mat> padded, sum, known;
  std::vector<Eigen::VectorXf> weight;
  std::vector<int> frames, windows;
  // The clips sorted by window count (longest first), so that the clips still running are a prefix
  // that only shrinks: window k runs for order[0 .. active[k]). Window-major numbering: entry
  // offset[k] + b is window k of clip order[b] (offset has max_windows + 1 entries).
  std::vector<std::size_t> order;
  std::vector<int> active, offset;
  int max_windows = 0, total_windows = 0;
};

Predictor::Batch Predictor::prepare_batch(const std::vector<const audio::FeatureMatrix*>& features,
                                          const std::vector<std::string>& names) const {
  const nn::Seq2SeqConfig& mc = model_.model_config;
  const int Te = mc.encoder_steps, To = mc.decoder_steps, Dm = mc.motion_dim;
  const std::size_t n = features.size();
  const int bands = model_.audio_normalizer.full_dim();
  Batch batch;
  batch.padded.resize(n);
  batch.sum.resize(n);
  batch.known.assign(n, seed_pose_);
  batch.weight.resize(n);
  batch.frames.resize(n);
  batch.windows.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    const audio::FeatureMatrix& f = *features[i];
    const std::string& name = i < names.size() ? names[i] : "clip " + std::to_string(i);
    if (f.cols() != bands) {
      throw DataError("'" + name + "': features have " + std::to_string(f.cols()) + " bands, the model reads " +
                      std::to_string(bands));
    }
    if (f.rows() == 0) throw DataError("'" + name + "': no audio frames (shorter than one frame)");
    batch.frames[i] = static_cast<int>(f.rows());
    batch.windows[i] = window_count(batch.frames[i]);
    const int rows = (batch.windows[i] - 1) * hop_ + Te;
    batch.padded[i] = silence_.replicate(rows, 1);  // rows x Din
    Mat normalised = model_.audio_normalizer.normalize(f);
    bound_features(normalised);
    batch.padded[i].middleRows(Te - To, batch.frames[i]) = normalised;
    const int covered = (batch.windows[i] - 1) * hop_ + To;
    batch.sum[i] = Mat::Zero(covered, Dm);
    batch.weight[i] = Eigen::VectorXf::Zero(covered);
  }
  batch.order.resize(n);
  for (std::size_t i = 0; i < n; ++i) batch.order[i] = i;
  std::stable_sort(batch.order.begin(), batch.order.end(),
                   [&](std::size_t a, std::size_t b) { return batch.windows[a] > batch.windows[b]; });
  batch.max_windows = n > 0 ? batch.windows[batch.order[0]] : 0;
  batch.active.resize(static_cast<std::size_t>(batch.max_windows));
  batch.offset.assign(static_cast<std::size_t>(batch.max_windows) + 1, 0);
  for (int k = 0, running = static_cast<int>(n); k < batch.max_windows; ++k) {
    while (running > 0 && batch.windows[batch.order[static_cast<std::size_t>(running - 1)]] <= k) --running;
    batch.active[static_cast<std::size_t>(k)] = running;
    batch.offset[static_cast<std::size_t>(k) + 1] = batch.offset[static_cast<std::size_t>(k)] + running;
  }
  batch.total_windows = batch.offset.back();
  return batch;
}

// The encoders of one predict() call. A window's encoder reads only its own audio and starts from
// h0 = 0, so the windows of all clips are encoded in batches of encode_batch_ windows, whatever
// the chaining of the decoders. Window-major order (row offset[k] + b = window k of clip order[b])
// makes the initial states of decoder step k one contiguous block. The last batch is padded with
// copies of the last window so that every batch has the same size (a new size would reallocate
// the GRU's workspaces).
// With two or more threads, a second thread encodes batches on its own copy of the encoder while
// the calling thread decodes whatever windows are ready and, while the next window waits, encodes
// a batch itself. Both run their products on one thread each, with no synchronisation inside the
// time loops (a decoder split over two threads needs a barrier per step, docs/nn.md). The batches
// and so the results are the same either way. The destructor stops and joins the helper.
class Predictor::Encoders {
 public:
  Encoders(Predictor& predictor, const Batch& batch);
  ~Encoders();
  Encoders(const Encoders&) = delete;
  Encoders& operator=(const Encoders&) = delete;

  // Returns once the initial states of window k are all encoded, encoding batches meanwhile;
  // rethrows the helper's error.
  void wait_for(int k);

 private:
  // Encoder batch `index` with `model`, its input gathered into `input` (E*Te x Din).
  void encode(nn::Seq2Seq<float>& model, Mat& input, int index);
  void finish(int index);
  // Whether the initial states of window k are all encoded (mutex_ held).
  bool ready(int k) const;
  void start_helper();

  Predictor& p_;
  const Batch& batch_;
  int E_ = 0, batches_ = 0;
  bool share_ = false;
  std::mutex mutex_;
  std::condition_variable batch_done_;
  std::vector<char> encoded_;  // guarded by mutex_
  std::atomic<int> next_batch_{0};
  bool helper_failed_ = false;  // guarded by mutex_
  std::exception_ptr helper_error_;
  std::thread helper_;
};

Predictor::Encoders::Encoders(Predictor& predictor, const Batch& batch) : p_(predictor), batch_(batch) {
  const nn::Seq2SeqConfig& mc = p_.model_.model_config;
  p_.initial_states_.resize(batch_.total_windows, mc.hidden);  // W x H, W = windows of all clips
  E_ = std::min(p_.encode_batch_, batch_.total_windows);
  batches_ = E_ > 0 ? (batch_.total_windows + E_ - 1) / E_ : 0;
  const int threads = p_.threads();
  share_ = threads > 1 && batches_ > 1;
  encoded_.assign(static_cast<std::size_t>(batches_), 0);
  // Sharing, each of the two models runs its products on one thread.
  p_.model_.model->set_threads(share_ ? 1 : threads);
  if (share_) {
    start_helper();
    return;
  }
  for (int index = 0; index < batches_; ++index) encode(*p_.model_.model, p_.encoder_input_, index);
  std::fill(encoded_.begin(), encoded_.end(), 1);
  if (threads > 1) {  // the OpenMP workers that ran the encoders' products
    const std::vector<nn::FloatMode> team = nn::team_float_modes(threads);
    p_.thread_modes_.insert(p_.thread_modes_.end(), team.begin() + 1, team.end());
  }
}

void Predictor::Encoders::start_helper() {
  if (!p_.helper_model_) {
    p_.helper_model_ = std::make_unique<nn::Seq2Seq<float>>(p_.model_.model_config);
    p_.helper_model_->set_threads(1);
    for (const std::string& module : p_.model_.model->modules()) {
      if (module != "decoder") nn::copy_module(*p_.model_.model, *p_.helper_model_, module);
    }
    p_.helper_model_->set_arithmetic(p_.arithmetic_);
  }
  p_.thread_modes_.emplace_back();
  helper_ = std::thread([this, flush = p_.numerics_.flush_denormals, mode = &p_.thread_modes_.back()] {
    try {
      nn::set_float_mode({flush, flush});
      for (int index; (index = next_batch_.fetch_add(1)) < batches_;) {
        encode(*p_.helper_model_, p_.helper_input_, index);
        finish(index);
      }
      *mode = nn::float_mode();
    } catch (...) {
      std::lock_guard<std::mutex> lock(mutex_);
      helper_error_ = std::current_exception();
      helper_failed_ = true;
    }
    batch_done_.notify_all();
  });
}

Predictor::Encoders::~Encoders() {
  next_batch_.store(batches_);
  if (helper_.joinable()) helper_.join();
}

void Predictor::Encoders::encode(nn::Seq2Seq<float>& model, Mat& input, int index) {
  const nn::Seq2SeqConfig& mc = p_.model_.model_config;
  const int Te = mc.encoder_steps;
  const int start = index * E_, count = std::min(E_, batch_.total_windows - start);
  input.resize(static_cast<Eigen::Index>(E_) * Te, mc.input_dim);
  for (int e = 0; e < E_; ++e) {
    const int entry = start + std::min(e, count - 1);
    const int k = static_cast<int>(std::upper_bound(batch_.offset.begin(), batch_.offset.end(), entry) -
                                   batch_.offset.begin()) - 1;
    const int b = entry - batch_.offset[static_cast<std::size_t>(k)];
    input.middleRows(static_cast<Eigen::Index>(e) * Te, Te) =
        batch_.padded[batch_.order[static_cast<std::size_t>(b)]].middleRows(static_cast<Eigen::Index>(k) * p_.hop_, Te);
  }
  const Mat& states = model.encode(input);  // E x H
  p_.initial_states_.middleRows(start, count) = states.topRows(count);
}

void Predictor::Encoders::finish(int index) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    encoded_[static_cast<std::size_t>(index)] = 1;
  }
  batch_done_.notify_all();
}

bool Predictor::Encoders::ready(int k) const {
  const int first = batch_.offset[static_cast<std::size_t>(k)] / E_;
  const int last = (batch_.offset[static_cast<std::size_t>(k) + 1] - 1) / E_;
  return std::all_of(encoded_.begin() + first, encoded_.begin() + last + 1, [](char done) { return done != 0; });
}

void Predictor::Encoders::wait_for(int k) {
  while (share_) {
    {
      std::unique_lock<std::mutex> lock(mutex_);
      if (helper_failed_) std::rethrow_exception(helper_error_);
      if (ready(k)) return;
    }
    const int index = next_batch_.fetch_add(1);
    if (index < batches_) {
      encode(*p_.model_.model, p_.encoder_input_, index);
      finish(index);
    } else {
      std::unique_lock<std::mutex> lock(mutex_);
      batch_done_.wait(lock, [&] { return helper_failed_ || ready(k); });
    }
  }
}

void Predictor::decode_window(int k, Batch& batch) {
  const nn::Seq2SeqConfig& mc = model_.model_config;
  const int Te = mc.encoder_steps, Dm = mc.motion_dim;
  const int B = batch.active[static_cast<std::size_t>(k)];
  decoder_state_ = initial_states_.middleRows(batch.offset[static_cast<std::size_t>(k)], B);  // B x H
  if (known_pose_.rows() != B) known_pose_.resize(B, Dm);                                   // B x Dm
  for (int b = 0; b < B; ++b) known_pose_.row(b) = batch.known[batch.order[static_cast<std::size_t>(b)]].row(0);
  bounded_ = model_.model->decode(decoder_state_, known_pose_);  // B*To x Dm
  // Window k's audio ends at padded row k hop + Te.
  safeguard_windows(bounded_, known_pose_, [&](int b) {
    return window_rests(batch.padded[batch.order[static_cast<std::size_t>(b)]], static_cast<Eigen::Index>(k) * hop_ + Te);
  });
  for (int b = 0; b < B; ++b) add_window(k, b, batch);
}

void Predictor::add_window(int k, int b, Batch& batch) {
  const int To = model_.model_config.decoder_steps;
  const std::size_t i = batch.order[static_cast<std::size_t>(b)];
  const Mat& prediction = bounded_;
  if (newest_join_) {
    // Window k's newest frames (those of the end, up to frames[i]), weight 1.
    window_ = prediction.middleRows(static_cast<Eigen::Index>(b) * To, To);  // To x Dm
    const int first = k * hop_ + newest_offset(k);
    const int count = std::min(To - newest_offset(k), batch.frames[i] - first);
    if (k > 0) previous_ = batch.sum[i].row(first - 1);
    join_newest(window_, batch.known[i], k, previous_, count, joined_);
    for (int r = 0; r < count; ++r) {
      batch.sum[i].row(first + r) = joined_.row(r);
      batch.weight[i][first + r] = 1.0f;
    }
    batch.known[i].row(0) = window_.row(hop_ - 1);
    return;
  }
  const auto y = prediction.middleRows(static_cast<Eigen::Index>(b) * To, To);
  for (int j = 0; j < To; ++j) {
    const float w = window_weight(j, k > 0, k + 1 < batch.windows[i]);
    batch.sum[i].row(k * hop_ + j) += w * y.row(j);
    batch.weight[i][k * hop_ + j] += w;
  }
  // The next window starts from this window's own pose just before it.
  batch.known[i].row(0) = y.row(hop_ - 1);
}

std::vector<motion::FrameMatrix> Predictor::blend(const Batch& batch) const {
  const int Dm = model_.model_config.motion_dim;
  std::vector<motion::FrameMatrix> out(batch.frames.size());
  for (std::size_t i = 0; i < out.size(); ++i) {
    corpus::Normalizer::Matrix blended(batch.frames[i], Dm);
    for (int f = 0; f < batch.frames[i]; ++f) blended.row(f) = batch.sum[i].row(f) / batch.weight[i][f];
    out[i] = model_.motion_normalizer.denormalize(blended);
  }
  return out;
}

std::vector<motion::FrameMatrix> Predictor::predict(const std::vector<const audio::FeatureMatrix*>& features,
                                                    const std::vector<std::string>& names) {
  const int To = model_.model_config.decoder_steps, Dm = model_.model_config.motion_dim;
  // FTZ + DAZ on this thread and the OpenMP workers until predict() returns; the helper thread
  // sets its own.
  const nn::ScopedFloatMode float_mode(numerics_.flush_denormals, threads());
  thread_modes_.assign(1, nn::float_mode());
  Batch batch = prepare_batch(features, names);
  if (newest_join_) {  // join "newest" workspaces
    window_.resize(To, Dm);
    joined_.resize(To, Dm);
    previous_.resize(1, Dm);
  }
  Encoders encoders(*this, batch);
  // The decoders, window after window: window k of every clip still running is one row of the
  // batch, its known pose the clip's own prediction of the frame before the window.
  for (int k = 0; k < batch.max_windows; ++k) {
    encoders.wait_for(k);
    decode_window(k, batch);
  }
  return blend(batch);
}

motion::FrameMatrix Predictor::predict(const audio::FeatureMatrix& features, const std::string& name) {
  return predict(std::vector<const audio::FeatureMatrix*>{&features}, std::vector<std::string>{name}).front();
}

int Predictor::write(const motion::FrameMatrix& frames, const std::string& path, const std::string& source) const {
  const double fin = model_fps(), fout = output_fps();
  const motion::MotionRepresentation& rep = *model_.representation;
  const auto* expmap = dynamic_cast<const motion::ExpmapRepresentation*>(&rep);
  const motion::ResampleGrid grid = motion::make_resample_grid(static_cast<int>(frames.rows()), fin, fout);
  if (expmap && options_.format == "bvh") {
    // Decode first and slerp the joint rotations (exact for every root_position mode).
    motion::BvhMotion motion = expmap->decode(frames, fin);
    if (!grid.identity) motion = motion::resample_bvh(motion, fout);
    motion::write_bvh(path, motion);
    return static_cast<int>(motion.frames.rows());
  }
  motion::FrameMatrix resampled;
  if (grid.identity) {
    resampled = frames;
  } else if (expmap) {
    resampled = expmap->encode(expmap->decode(frames, fin), fout, path);
  } else {
    const Eigen::MatrixXd in = frames.cast<double>();
    resampled = motion::resample_linear<double>(in, grid).cast<float>();
  }
  if (options_.format == "npy") {
    nlohmann::json meta = {{"columns", rep.column_names()},
                           {"fps", fout},
                           {"frames", resampled.rows()},
                           {"representation", rep.kind()},
                           {"model", model_.path},
                           {"iteration", model_.iteration}};
    if (!source.empty()) meta["source"] = source;
    if (expmap) meta["units"] = "positions in the BVH's length unit, exponential maps in radians";
    // Sidecar first: an .npy that exists always has its description beside it.
    write_npy_sidecar(path, meta);
    write_npy(path, resampled.data(), {static_cast<std::int64_t>(resampled.rows()),
                                       static_cast<std::int64_t>(resampled.cols())});
  } else {
    rep.save(resampled, fout, path, options_.format);
  }
  return static_cast<int>(resampled.rows());
}

}  // namespace gesturegru::predict
