#include "gesturegru/train/predictor.h"

#include <algorithm>
#include <cctype>
#include <chrono>
#include <atomic>
#include <cmath>
#include <condition_variable>
#include <exception>
#include <filesystem>
#include <iomanip>
#include <map>
#include <mutex>
#include <ostream>
#include <set>
#include <sstream>
#include <thread>

#include "gesturegru/audio/audio_file.h"
#include "gesturegru/motion/bvh.h"
#include "gesturegru/motion/expmap_representation.h"
#include "gesturegru/motion/resample.h"
#include "gesturegru/nn/tensor.h"
#include "gesturegru/util/atomic_file.h"
#include "gesturegru/util/error.h"
#include "gesturegru/util/npy.h"
#include "gesturegru/util/text.h"

namespace gesturegru::train {

namespace fs = std::filesystem;
using Mat = nn::Matrix<float>;

namespace {

constexpr int kDefaultBatch = 8;
constexpr int kDefaultEncodeBatch = 32;

bool is_sound_file(const fs::path& path) {
  static const std::set<std::string> extensions = {".wav", ".flac", ".ogg", ".oga", ".aif",
                                                   ".aiff", ".au", ".caf", ".w64"};
  return extensions.count(lowercase(path.extension().string())) > 0;
}

// One input in flight: its features and the overlap-add accumulators of its windows.
struct Job {
  std::size_t report_index = 0;  // into PredictReport::files
  audio::FeatureMatrix features;
};

}  // namespace

int PredictReport::succeeded() const {
  return static_cast<int>(std::count_if(files.begin(), files.end(), [](const PredictedFile& f) { return f.ok; }));
}
int PredictReport::failed() const { return static_cast<int>(files.size()) - succeeded(); }

std::vector<std::string> expand_inputs(const std::vector<std::string>& inputs, std::vector<std::string>& problems) {
  std::vector<std::string> files;
  for (const std::string& input : inputs) {
    std::error_code ec;
    if (fs::is_directory(input, ec)) {
      std::vector<std::string> found;
      for (const auto& entry : fs::directory_iterator(input, ec)) {
        if (entry.is_regular_file(ec) && is_sound_file(entry.path())) found.push_back(entry.path().string());
      }
      if (ec) problems.push_back("'" + input + "': cannot list the folder: " + ec.message());
      std::sort(found.begin(), found.end());
      if (found.empty() && !ec) {
        problems.push_back("'" + input + "': folder holds no sound file (.wav, .flac, .ogg, .aiff, ...)");
      }
      files.insert(files.end(), found.begin(), found.end());
    } else if (fs::exists(input, ec)) {
      files.push_back(input);
    } else {
      problems.push_back("'" + input + "': no such file or folder");
    }
  }
  return files;
}

Predictor::Predictor(TrainedModel model, const PredictOptions& options, const RealismOptions& realism,
                     const nn::NumericsOptions& numerics, int threads)
    : model_(std::move(model)), options_(options), numerics_(numerics), threads_(threads), realism_(realism) {
  const nn::Seq2SeqConfig& mc = model_.model_config;
  if (mc.arrangement == nn::Arrangement::kMotionPretrain) {
    throw DataError("model '" + model_.path +
                    "' is a motion pretraining model (motion -> motion); predict needs a speech-to-motion model "
                    "(a train-speech2motion run)");
  }
  if (std::abs(model_.config.audio.fps - model_.config.corpus.fps) > 1e-9) {
    throw DataError("model '" + model_.path + "': audio features at " + std::to_string(model_.config.audio.fps) +
                    " fps but motion at " + std::to_string(model_.config.corpus.fps) + " fps");
  }
  options_.validate();
  hop_ = options_.hop > 0 ? options_.hop : mc.decoder_steps;
  if (hop_ > mc.decoder_steps) {
    throw ConfigError("config key 'predict.hop' is " + std::to_string(hop_) + " but the model predicts only " +
                      std::to_string(mc.decoder_steps) + " frames per window (frames in between would be missing)");
  }
  if (options_.join != "crossfade" && options_.join != "newest") {
    throw ConfigError("config key 'predict.join' is '" + options_.join + "': expected crossfade or newest");
  }
  newest_join_ = options_.join == "newest";
  if (options_.join_blend < -1) {
    throw ConfigError("config key 'predict.join_blend': expected -1 (the hop) or 0 or more frames, got " +
                      std::to_string(options_.join_blend));
  }
  join_blend_ = options_.join_blend < 0 ? hop_ : std::min(options_.join_blend, hop_);
  batch_ = options_.batch > 0 ? options_.batch : kDefaultBatch;
  encode_batch_ = options_.encode_batch > 0 ? options_.encode_batch : kDefaultEncodeBatch;
  const auto formats = model_.representation->formats();
  const bool stream_only = options_.format == "jsonl" || options_.format == "raw-f32";  // checked by run()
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
    const corpus::Normalizer::Matrix last = seed.bottomRows(1);
    seed_pose_ = model_.motion_normalizer.normalize(last);
  }
  // Silence as the extractor computes it: every band at the log floor.
  corpus::Normalizer::Matrix floor_frame(1, model_.audio_normalizer.full_dim());
  floor_frame.setConstant(static_cast<float>(std::log(model_.config.audio.log_floor)));
  silence_ = model_.audio_normalizer.normalize(floor_frame);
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
  const int first = newest_offset(k);
  if (k == 0 || join_blend_ == 0) {
    for (int r = 0; r < count; ++r) out.row(r) = window.row(first + r);
    return;
  }
  // The jump at the join: the frame written last against this window's own pose of that frame.
  const auto before = first > 0 ? window.row(first - 1) : known.row(0);
  for (int r = 0; r < count; ++r) {
    if (r < join_blend_) {
      const float c = static_cast<float>(join_blend_ - r) / static_cast<float>(join_blend_ + 1);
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

std::vector<motion::FrameMatrix> Predictor::predict(const std::vector<const audio::FeatureMatrix*>& features,
                                                    const std::vector<std::string>& names) {
  const nn::Seq2SeqConfig& mc = model_.model_config;
  const int Te = mc.encoder_steps, To = mc.decoder_steps, Din = mc.input_dim, Dm = mc.motion_dim;
  const std::size_t n = features.size();
  const int bands = model_.audio_normalizer.full_dim();
  // FTZ + DAZ on this thread and the OpenMP workers until predict() returns; the helper thread
  // sets its own.
  const nn::ScopedFloatMode float_mode(numerics_.flush_denormals, threads());
  thread_modes_.assign(1, nn::float_mode());

  // Per clip: audio normalised and padded with silence, so that padded row p is audio frame
  // p - (Te - To) and window k reads rows [k hop, k hop + Te).
  std::vector<Mat> padded(n);
  std::vector<int> frames(n), windows(n);
  for (std::size_t i = 0; i < n; ++i) {
    const audio::FeatureMatrix& f = *features[i];
    const std::string& name = i < names.size() ? names[i] : "clip " + std::to_string(i);
    if (f.cols() != bands) {
      throw DataError("'" + name + "': features have " + std::to_string(f.cols()) + " bands, the model reads " +
                      std::to_string(bands));
    }
    if (f.rows() == 0) throw DataError("'" + name + "': no audio frames (shorter than one frame)");
    frames[i] = static_cast<int>(f.rows());
    windows[i] = window_count(frames[i]);
    const int rows = (windows[i] - 1) * hop_ + Te;
    padded[i] = silence_.replicate(rows, 1);  // rows x Din
    padded[i].middleRows(Te - To, frames[i]) = model_.audio_normalizer.normalize(f);
  }

  // Rows in flight sorted by window count (longest first), so the active rows are a prefix and
  // the batch only shrinks.
  std::vector<std::size_t> order(n);
  for (std::size_t i = 0; i < n; ++i) order[i] = i;
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return windows[a] > windows[b]; });

  // Overlap-add accumulators (normalised space) over the covered frames, and the weight sums.
  std::vector<Mat> sum(n);
  std::vector<Eigen::VectorXf> weight(n);
  std::vector<Mat> known(n);  // 1 x Dm: next window's step-0 input
  for (std::size_t i = 0; i < n; ++i) {
    const int covered = (windows[i] - 1) * hop_ + To;
    sum[i] = Mat::Zero(covered, Dm);
    weight[i] = Eigen::VectorXf::Zero(covered);
    known[i] = seed_pose_;
  }
  if (newest_join_) {  // join "newest" workspaces
    window_.resize(To, Dm);
    joined_.resize(To, Dm);
    previous_.resize(1, Dm);
  }

  // Window k runs for the clips order[0 .. active[k]) (sorted by window count, so the running
  // clips are a prefix that only shrinks).
  const int max_windows = n > 0 ? windows[order[0]] : 0;
  std::vector<int> active(static_cast<std::size_t>(max_windows)), offset(static_cast<std::size_t>(max_windows) + 1, 0);
  for (int k = 0, running = static_cast<int>(n); k < max_windows; ++k) {
    while (running > 0 && windows[order[static_cast<std::size_t>(running - 1)]] <= k) --running;
    active[static_cast<std::size_t>(k)] = running;
    offset[static_cast<std::size_t>(k) + 1] = offset[static_cast<std::size_t>(k)] + running;
  }
  const int total_windows = offset.back();

  // The encoders: a window's encoder reads only its own audio and starts from h0 = 0, so the
  // windows of all clips are encoded in batches of encode_batch_ windows, whatever the chaining of
  // the decoders. Window-major order (row offset[k] + b = window k of clip order[b]) makes the
  // initial states of decoder step k one contiguous block. The last batch is padded with copies
  // of the last window so that every batch has the same size (a new size would reallocate the
  // GRU's workspaces).
  const int H = mc.hidden;
  initial_states_.resize(total_windows, H);  // W x H, W = windows of all clips
  const int E = std::min(encode_batch_, total_windows);
  const int batches = E > 0 ? (total_windows + E - 1) / E : 0;
  // Encoder batch `index` with `model`, its input gathered into `input` (E*Te x Din).
  auto encode_batch = [&](nn::Seq2Seq<float>& model, Mat& input, int index) {
    const int start = index * E, count = std::min(E, total_windows - start);
    input.resize(static_cast<Eigen::Index>(E) * Te, Din);
    for (int e = 0; e < E; ++e) {
      const int entry = start + std::min(e, count - 1);
      const int k = static_cast<int>(std::upper_bound(offset.begin(), offset.end(), entry) - offset.begin()) - 1;
      const int b = entry - offset[static_cast<std::size_t>(k)];
      input.middleRows(static_cast<Eigen::Index>(e) * Te, Te) =
          padded[order[static_cast<std::size_t>(b)]].middleRows(static_cast<Eigen::Index>(k) * hop_, Te);
    }
    const Mat& states = model.encode(input);  // E x H
    initial_states_.middleRows(start, count) = states.topRows(count);
  };

  // With two or more threads, a second thread encodes batches on its own copy of the encoder
  // while this one decodes whatever windows are ready and, while the next window waits, encodes
  // a batch itself. Both run their products on one thread each, with no synchronisation inside
  // the time loops (a decoder split over two threads needs a barrier per step, docs/nn.md). The
  // batches and so the results are the same either way.
  const int threads = this->threads();
  const bool share = threads > 1 && batches > 1;
  std::mutex mutex;
  std::condition_variable batch_done;
  std::vector<char> encoded(static_cast<std::size_t>(batches), 0);  // guarded by mutex
  std::atomic<int> next_batch{0};
  bool helper_failed = false;  // guarded by mutex
  std::exception_ptr helper_error;
  auto finish_batch = [&](int index) {
    {
      std::lock_guard<std::mutex> lock(mutex);
      encoded[static_cast<std::size_t>(index)] = 1;
    }
    batch_done.notify_all();
  };
  std::thread helper;
  struct JoinHelper {  // stops and joins the helper on every way out
    std::thread& helper;
    std::atomic<int>& next_batch;
    int batches;
    ~JoinHelper() {
      next_batch.store(batches);
      if (helper.joinable()) helper.join();
    }
  } join_helper{helper, next_batch, batches};
  // Sharing, each of the two models runs its products on one thread.
  model_.model->set_threads(share ? 1 : threads);
  if (share) {
    if (!helper_model_) {
      helper_model_ = std::make_unique<nn::Seq2Seq<float>>(mc);
      helper_model_->set_threads(1);
      for (const std::string& module : model_.model->modules()) {
        if (module != "decoder") nn::copy_module(*model_.model, *helper_model_, module);
      }
    }
    thread_modes_.emplace_back();
    helper = std::thread([&, flush = numerics_.flush_denormals, mode = &thread_modes_.back()] {
      try {
        nn::set_float_mode({flush, flush});
        for (int index; (index = next_batch.fetch_add(1)) < batches;) {
          encode_batch(*helper_model_, helper_input_, index);
          finish_batch(index);
        }
        *mode = nn::float_mode();
      } catch (...) {
        std::lock_guard<std::mutex> lock(mutex);
        helper_error = std::current_exception();
        helper_failed = true;
      }
      batch_done.notify_all();
    });
  } else {
    for (int index = 0; index < batches; ++index) encode_batch(*model_.model, encoder_input_, index);
    std::fill(encoded.begin(), encoded.end(), 1);
    if (threads > 1) {  // the OpenMP workers that ran the encoders' products
      const std::vector<nn::FloatMode> team = nn::team_float_modes(threads);
      thread_modes_.insert(thread_modes_.end(), team.begin() + 1, team.end());
    }
  }
  // Whether the initial states of window k are all encoded (mutex held).
  auto ready = [&](int k) {
    const int first = offset[static_cast<std::size_t>(k)] / E, last = (offset[static_cast<std::size_t>(k) + 1] - 1) / E;
    for (int index = first; index <= last; ++index) {
      if (!encoded[static_cast<std::size_t>(index)]) return false;
    }
    return true;
  };

  // The decoders, window after window: window k of every clip still running is one row of the
  // batch, its known pose the clip's own prediction of the frame before the window.
  for (int k = 0; k < max_windows; ++k) {
    while (share) {
      {
        std::unique_lock<std::mutex> lock(mutex);
        if (helper_failed) std::rethrow_exception(helper_error);
        if (ready(k)) break;
      }
      const int index = next_batch.fetch_add(1);
      if (index < batches) {
        encode_batch(*model_.model, encoder_input_, index);
        finish_batch(index);
      } else {
        std::unique_lock<std::mutex> lock(mutex);
        batch_done.wait(lock, [&] { return helper_failed || ready(k); });
      }
    }
    const int B = active[static_cast<std::size_t>(k)];
    decoder_state_ = initial_states_.middleRows(offset[static_cast<std::size_t>(k)], B);  // B x H
    if (known_pose_.rows() != B) known_pose_.resize(B, Dm);                             // B x Dm
    for (int b = 0; b < B; ++b) known_pose_.row(b) = known[order[static_cast<std::size_t>(b)]].row(0);
    const Mat& prediction = model_.model->decode(decoder_state_, known_pose_);  // B*To x Dm
    for (int b = 0; b < B; ++b) {
      const std::size_t i = order[static_cast<std::size_t>(b)];
      if (newest_join_) {
        // Window k's newest frames (those of the end, up to frames[i]), weight 1.
        window_ = prediction.middleRows(static_cast<Eigen::Index>(b) * To, To);  // To x Dm
        const int first = k * hop_ + newest_offset(k);
        const int count = std::min(To - newest_offset(k), frames[i] - first);
        if (k > 0) previous_ = sum[i].row(first - 1);
        join_newest(window_, known[i], k, previous_, count, joined_);
        for (int r = 0; r < count; ++r) {
          sum[i].row(first + r) = joined_.row(r);
          weight[i][first + r] = 1.0f;
        }
        known[i].row(0) = window_.row(hop_ - 1);
        continue;
      }
      const auto y = prediction.middleRows(static_cast<Eigen::Index>(b) * To, To);
      for (int j = 0; j < To; ++j) {
        const float w = window_weight(j, k > 0, k + 1 < windows[i]);
        sum[i].row(k * hop_ + j) += w * y.row(j);
        weight[i][k * hop_ + j] += w;
      }
      // The next window starts from this window's own pose just before it.
      known[i].row(0) = y.row(hop_ - 1);
    }
  }

  std::vector<motion::FrameMatrix> out(n);
  for (std::size_t i = 0; i < n; ++i) {
    corpus::Normalizer::Matrix blended(frames[i], Dm);
    for (int f = 0; f < frames[i]; ++f) blended.row(f) = sum[i].row(f) / weight[i][f];
    out[i] = model_.motion_normalizer.denormalize(blended);
  }
  return out;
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

PredictReport Predictor::run(const std::vector<std::string>& inputs, const std::string& out_dir, std::ostream& log,
                             bool quiet) {
  using Clock = std::chrono::steady_clock;
  if (options_.format == "jsonl" || options_.format == "raw-f32") {
    throw ConfigError("config key 'predict.format' is '" + options_.format +
                      "': a format for a motion stream (predict --stream); files are bvh, c3d or npy");
  }
  PredictReport report;
  std::vector<std::string> problems;
  const std::vector<std::string> files = expand_inputs(inputs, problems);
  for (const std::string& p : problems) {
    PredictedFile bad;
    bad.error = p;
    report.files.push_back(bad);
    log << "warning: skipping " << p << "\n";
  }
  std::error_code ec;
  fs::create_directories(out_dir, ec);
  if (ec || !fs::is_directory(out_dir)) {
    throw ConfigError("--out-dir '" + out_dir + "': cannot create the folder" + (ec ? ": " + ec.message() : ""));
  }

  // Output names, first come first served; a second input with the same stem is refused rather
  // than silently overwriting the first one's output.
  std::map<std::string, std::string> claimed;
  std::vector<std::size_t> pending;
  for (const std::string& file : files) {
    PredictedFile entry;
    entry.input = file;
    const std::string output = (fs::path(out_dir) / (fs::path(file).stem().string() + "." + options_.format)).string();
    auto [it, fresh] = claimed.emplace(output, file);
    if (!fresh) {
      entry.error = "'" + file + "': its output '" + output + "' is already written for '" + it->second + "'";
      log << "warning: skipping " << entry.error << "\n";
    } else {
      entry.output = output;
      pending.push_back(report.files.size());
    }
    report.files.push_back(entry);
  }

  // Groups of similar length (by the header's frame count) so that batch rows finish together.
  std::vector<std::pair<long long, std::size_t>> by_length;
  for (std::size_t index : pending) {
    PredictedFile& entry = report.files[index];
    try {
      const audio::AudioInfo info = audio::probe_audio(entry.input);
      by_length.push_back({info.sample_rate > 0 ? info.frames * 1000 / info.sample_rate : 0, index});
    } catch (const std::exception& e) {
      entry.error = e.what();
      entry.output.clear();
      log << "warning: skipping '" << entry.input << "': " << entry.error << "\n";
    }
  }
  std::stable_sort(by_length.begin(), by_length.end(), [](const auto& a, const auto& b) { return a.first > b.first; });

  for (std::size_t start = 0; start < by_length.size(); start += static_cast<std::size_t>(batch_)) {
    const std::size_t end = std::min(by_length.size(), start + static_cast<std::size_t>(batch_));
    const auto group_start = Clock::now();
    std::vector<Job> jobs(end - start);
    std::vector<std::string> errors(jobs.size());
    // Reading and feature extraction are independent per file.
#pragma omp parallel for schedule(dynamic) num_threads(threads())
    for (long g = 0; g < static_cast<long>(jobs.size()); ++g) {
      Job& job = jobs[static_cast<std::size_t>(g)];
      job.report_index = by_length[start + static_cast<std::size_t>(g)].second;
      try {
        job.features = features(audio::read_audio(report.files[job.report_index].input));
        if (job.features.rows() == 0) throw DataError("no audio frames (shorter than one 20 ms frame)");
      } catch (const std::exception& e) {
        errors[static_cast<std::size_t>(g)] = e.what();
      }
    }
    std::vector<const audio::FeatureMatrix*> batch;
    std::vector<std::string> names;
    std::vector<std::size_t> batch_entries;
    for (std::size_t g = 0; g < jobs.size(); ++g) {
      PredictedFile& entry = report.files[jobs[g].report_index];
      if (!errors[g].empty()) {
        entry.error = errors[g];
        entry.output.clear();
        log << "warning: skipping '" << entry.input << "': " << entry.error << "\n";
        continue;
      }
      batch.push_back(&jobs[g].features);
      names.push_back(entry.input);
      batch_entries.push_back(jobs[g].report_index);
    }
    if (batch.empty()) continue;
    const std::vector<motion::FrameMatrix> motion = predict(batch, names);
    const double seconds = std::chrono::duration<double>(Clock::now() - group_start).count();
    for (std::size_t r = 0; r < batch.size(); ++r) {
      PredictedFile& entry = report.files[batch_entries[r]];
      entry.model_frames = static_cast<int>(batch[r]->rows());
      entry.windows = window_count(entry.model_frames);
      try {
        entry.output_frames = write(motion[r], entry.output, entry.input);
        entry.ok = true;
      } catch (const std::exception& e) {
        entry.error = "'" + entry.input + "': writing '" + entry.output + "' failed: " + e.what();
        entry.output.clear();
        log << "warning: skipping " << entry.error << "\n";
        continue;
      }
      if (!quiet) {
        std::ostringstream line;
        line << std::setprecision(4) << "predict: " << entry.input << " -> " << entry.output << " ("
             << entry.output_frames << " frames at " << output_fps() << " fps, " << entry.windows << " windows; "
             << std::setprecision(3) << seconds << " s for a batch of " << batch.size() << ")";
        log << line.str() << "\n";
      }
      if (!options_.report.empty()) file_realism(entry, motion[r], *batch[r], log, quiet);
    }
  }
  if (!options_.report.empty()) {
    write_file_atomically(options_.report, predict_report_json(report, model_, realism_).dump(2) + "\n");
    if (!quiet) log << "predict: realism report written to " << options_.report << "\n";
  }
  return report;
}

void Predictor::file_realism(PredictedFile& entry, const motion::FrameMatrix& frames,
                             const audio::FeatureMatrix& features, std::ostream& log, bool quiet) const {
  try {
    const PoseRange* range = model_.pose_range ? &*model_.pose_range : nullptr;
    const MotionTrace trace = trace_motion(frames, *model_.representation, model_fps(), range, realism_);
    const Eigen::VectorXd energy = speech_energy(features);
    entry.realism = realism_json(measure_realism(trace, realism_, &energy), realism_);
    for (const char* key : {"speed_ratio", "speed_hellinger", "envelope_correlation"}) entry.realism.erase(key);  // need the truth
  } catch (const std::exception& e) {
    entry.realism = nullptr;
    entry.realism_error = e.what();
    log << "warning: no realism numbers for '" << entry.input << "': " << entry.realism_error << "\n";
    return;
  }
  if (quiet) return;
  const nlohmann::json& r = entry.realism;
  std::ostringstream line;
  line << std::setprecision(3) << "predict: realism of " << entry.output << ": in range ";
  if (r["in_range_rate"].is_number()) {
    line << 100 * r["in_range_rate"].get<double>() << " % (worst " << realism_.segment_seconds << " s segment "
         << 100 * r["worst_segment"]["in_range_rate"].get<double>() << " % from "
         << r["worst_segment"]["start_seconds"].get<double>() << " s)";
  } else {
    line << "unavailable (the model holds no pose range)";
  }
  line << ", mean speed " << r["mean_speed"].get<double>() << " units/s, best-lag energy-speed r ";
  if (r["best_lag_correlation"].is_number()) line << r["best_lag_correlation"].get<double>();
  else line << "undefined";
  log << line.str() << "\n";
}

nlohmann::json predict_report_json(const PredictReport& report, const TrainedModel& model,
                                   const RealismOptions& realism) {
  nlohmann::json files = nlohmann::json::array();
  for (const PredictedFile& f : report.files) {
    files.push_back({{"input", f.input},
                     {"output", f.output},
                     {"ok", f.ok},
                     {"error", f.error.empty() ? nlohmann::json(nullptr) : nlohmann::json(f.error)},
                     {"realism", f.realism},
                     {"realism_error", f.realism_error.empty() ? nlohmann::json(nullptr) : nlohmann::json(f.realism_error)}});
  }
  const bool ranged = model.pose_range.has_value();
  return {{"format", "gesturegru-predict-report"},
          {"version", 1},
          {"model", model.path},
          {"iteration", model.iteration},
          {"fps", model.config.corpus.fps},
          {"pose_range", ranged ? nlohmann::json{{"joints", model.pose_range->num_joints()}, {"frames", model.pose_range->frames}}
                                : nlohmann::json(nullptr)},
          {"note", ranged ? nlohmann::json(nullptr)
                          : nlohmann::json("the checkpoint holds no pose range (written before pose ranges were stored, or "
                                           "a model without a skeleton): in-range rates are unavailable")},
          {"options",
           {{"range_margin", realism.range_margin},
            {"segment_seconds", realism.segment_seconds},
            {"max_lag_seconds", realism.max_lag_seconds}}},
          {"files", files}};
}

PredictReport predict_files(const Config& config, const std::string& model, const std::string& out_dir,
                            const std::vector<std::string>& inputs, std::ostream& log) {
  Predictor predictor(load_trained_model(model), config.predict, config.evaluate, config.numerics,
                      config.train.threads);
  return predictor.run(inputs, out_dir, log, config.train.quiet);
}

}  // namespace gesturegru::train
