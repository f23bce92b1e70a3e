#include "gesturegru/predict/stream_predictor.h"

#include <algorithm>
#include <memory>
#include <ostream>

#include "gesturegru/audio/pcm_stream.h"
#include "gesturegru/nn/float_mode.h"
#include "gesturegru/util/error.h"

namespace gesturegru::predict {

namespace {
// FTZ + DAZ on the calling thread alone (the only one that runs the arithmetic here), restored on
// every way out. Not nn::ScopedFloatMode: that sets the mode on a whole OpenMP team, a parallel
// region per call, which stalls each piece on a loaded machine (docs/nn.md, "Threads").
struct ThisThreadFloatMode {
  nn::FloatMode previous = nn::float_mode();
  explicit ThisThreadFloatMode(bool flush) { nn::set_float_mode({flush, flush}); }
  ~ThisThreadFloatMode() { nn::set_float_mode(previous); }
};
}  // namespace

StreamPredictor::StreamPredictor(Predictor& predictor, int sample_rate)
    : predictor_(predictor), logmel_(predictor.model().config.audio, sample_rate) {
  const nn::Seq2SeqConfig& mc = predictor_.model().model_config;
  Te_ = mc.encoder_steps;
  To_ = mc.decoder_steps;
  hop_ = predictor_.hop();
  Din_ = mc.input_dim;
  Dm_ = mc.motion_dim;
  const int bands = predictor_.model().audio_normalizer.full_dim();
  if (logmel_.extractor().num_bands() != bands) {
    throw DataError("model '" + predictor_.model().path + "': " + std::to_string(bands) + " audio bands, the extractor gives " +
                    std::to_string(logmel_.extractor().num_bands()));
  }
  // Rows from the rest gate's lookback before the next window's end on (or its first row).
  lookback_ = std::max(0, predictor_.rest_lookback() - Te_);
  history_.resize(2 * Te_ + hop_ + lookback_, Din_);
  feature_row_.resize(1, bands);
  normalised_row_.resize(1, Din_);
  encoder_input_.resize(Te_, Din_);
  known_pose_ = predictor_.seed_pose();
  last_frame_ = Mat::Zero(1, Dm_);
  joined_.resize(To_, Dm_);
  blended_.resize(predictor_.newest_join() ? hop_ : 0, Dm_);
  recent_.assign(static_cast<std::size_t>((To_ + hop_ - 1) / hop_), Mat::Zero(To_, Dm_));
  // Audio before the start is silence (predict()'s padding): padded rows [0, Te - To).
  for (int p = 0; p < Te_ - To_; ++p) append_row(predictor_.silence_frame());
}

void StreamPredictor::append_row(const Mat& row) {
  const long long R = history_.rows();
  if (next_row_ - history_base_ == R) {
    // Keep the rows from the next window's first one on (it reads rows [k h, k h + Te)), and the
    // rest gate's lookback before them.
    const long long keep_from = std::max(history_base_, static_cast<long long>(next_window_) * hop_ - lookback_);
    const long long kept = next_row_ - keep_from;
    if (kept >= R) throw RuntimeFailure("stream predictor: audio history overflow");
    // Rows move towards the front, so a forward copy never overwrites a row still to be moved.
    for (long long r = 0; r < kept; ++r) history_.row(r) = history_.row(keep_from - history_base_ + r);
    history_base_ = keep_from;
  }
  history_.row(next_row_ - history_base_) = row.row(0);
  ++next_row_;
}

void StreamPredictor::push(const float* samples, std::size_t count, MotionSink& sink) {
  if (finished_) throw ConfigError("StreamPredictor::push after finish()");
  const ThisThreadFloatMode float_mode(predictor_.numerics().flush_denormals);
  logmel_.push(samples, count);
  drain_features(sink);
}

void StreamPredictor::drain_features(MotionSink& sink) {
  const corpus::Normalizer& normalizer = predictor_.model().audio_normalizer;
  while (logmel_.available() > 0) {
    logmel_.next(feature_row_.data());
    normalizer.normalize_into(feature_row_, normalised_row_);
    predictor_.bound_features(normalised_row_);
    append_row(normalised_row_);
    // Window k needs padded rows up to k h + Te - 1.
    while (next_row_ >= static_cast<long long>(next_window_) * hop_ + Te_) run_window(sink, false, 0);
  }
}

void StreamPredictor::finish(MotionSink& sink) {
  if (finished_) return;
  const ThisThreadFloatMode float_mode(predictor_.numerics().flush_denormals);
  logmel_.finish();
  // The frames of the end (zero padding after the last sample). A window whose audio completes
  // here runs as a middle window: if it is the last, its tail frames are written below.
  drain_features(sink);
  finished_ = true;
  const long long T = static_cast<long long>(logmel_.frames_taken());
  if (T == 0) throw DataError("the stream held no audio frame (shorter than one log-mel frame)");
  const int windows = predictor_.window_count(static_cast<int>(T));
  // The windows still to run read silence after the end.
  while (next_window_ < windows) {
    while (next_row_ < static_cast<long long>(next_window_) * hop_ + Te_) append_row(predictor_.silence_frame());
    const bool last = next_window_ + 1 == windows;
    run_window(sink, last, T);
  }
  // The last window ran before the end was known: its tail frames, without a ramp out (join
  // "newest" has written every frame of its windows already).
  if (frames_written_ < T) write_frames(sink, T, true);
}

void StreamPredictor::run_window(MotionSink& sink, bool last, long long end) {
  using Clock = std::chrono::steady_clock;
  const auto start = Clock::now();
  const int k = next_window_;
  const long long first_row = static_cast<long long>(k) * hop_;
  encoder_input_ = history_.middleRows(first_row - history_base_, Te_);  // Te x Din
  nn::Seq2Seq<float>& network = predictor_.network();
  // The stream's arithmetic runs on the calling thread alone (predict() sets its own count again).
  network.set_threads(1);
  decoder_state_ = network.encode(encoder_input_);                       // 1 x H
  Mat& slot = recent_[static_cast<std::size_t>(k) % recent_.size()];
  slot = network.decode(decoder_state_, known_pose_);  // To x Dm
  // The gate reads the rows before the window's end, [k h + Te - lookback, k h + Te) where they exist.
  predictor_.safeguard_windows(slot, known_pose_, [&](int) {
    return predictor_.window_rests(history_, static_cast<Eigen::Index>(first_row + Te_ - history_base_));
  });
  const Mat& prediction = slot;
  newest_ = k;
  const long long before = frames_written_;
  if (predictor_.newest_join()) {
    // Join "newest": this window's newest frames, [k h + newest_offset(k), k h + To) (up to the
    // end for the last window), are final now.
    const long long first = first_row + predictor_.newest_offset(k);
    const long long until = last ? std::min<long long>(end, first_row + To_) : first_row + To_;
    const int count = static_cast<int>(until - first);
    predictor_.join_newest(slot, known_pose_, k, last_frame_, count, joined_);
    if (blended_.rows() != count) blended_.resize(count, Dm_);
    blended_ = joined_.topRows(count);
    last_frame_.row(0) = blended_.row(count - 1);
    predictor_.model().motion_normalizer.denormalize_into(blended_, out_);
    sink.write(out_, first);
    frames_written_ = until;
  }
  // The next window starts from this window's own pose just before it.
  known_pose_.row(0) = prediction.row(hop_ - 1);
  ++next_window_;
  if (!predictor_.newest_join()) write_frames(sink, last ? end : first_row + hop_, last);
  if (on_window) {
    const auto written = Clock::now();
    on_window({k, logmel_.samples_received(), before, static_cast<int>(frames_written_ - before),
               std::chrono::duration<double>(written - start).count(), written});
  }
}

void StreamPredictor::write_frames(MotionSink& sink, long long until, bool last_is_final) {
  const long long from = frames_written_;
  if (until <= from) return;
  const int F = static_cast<int>(until - from);
  if (blended_.rows() != F) blended_.resize(F, Dm_);
  // Each frame as predict() sums it: the windows covering it in increasing order, then / weight.
  const int slots = static_cast<int>(recent_.size());
  for (int r = 0; r < F; ++r) {
    const long long f = from + r;
    const int newest_covering = static_cast<int>(std::min<long long>(newest_, f / hop_));
    int oldest = newest_covering;
    while (oldest > 0 && static_cast<long long>(oldest - 1) * hop_ + To_ > f && newest_ - (oldest - 1) < slots) --oldest;
    blended_.row(r).setZero();
    float weight = 0.0f;
    for (int j = oldest; j <= newest_covering; ++j) {
      const int offset = static_cast<int>(f - static_cast<long long>(j) * hop_);
      const bool has_next = j < newest_ || !last_is_final;
      const float w = predictor_.window_weight(offset, j > 0, has_next);
      blended_.row(r) += w * recent_[static_cast<std::size_t>(j % slots)].row(offset);
      weight += w;
    }
    blended_.row(r) /= weight;
  }
  predictor_.model().motion_normalizer.denormalize_into(blended_, out_);
  sink.write(out_, from);
  frames_written_ = until;
}

StreamSummary predict_stream(Predictor& predictor, audio::PcmStreamReader& reader, MotionSink& sink,
                             const util::StopFlag* stop, std::ostream& log, bool quiet) {
  StreamSummary summary;
  std::vector<float> block;
  block.reserve(4096);
  std::unique_ptr<StreamPredictor> stream;
  auto account = [&] {
    if (!stream) return;
    summary.audio_frames = stream->audio_frames();
    summary.frames = stream->frames_written();
    summary.windows = stream->windows_run();
  };
  try {
    while (!(stop && stop->load())) {
      block.clear();
      bool more = true;
      try {
        more = reader.read(block, 4096);
      } catch (const DataError&) {
        // A fault inside this block: its samples before the fault still make their frames.
        if (stream && !block.empty()) stream->push(block.data(), block.size(), sink);
        throw;
      }
      if (reader.header_read() && !stream) {
        summary.sample_rate = reader.format().sample_rate;
        summary.channels = reader.format().channels;
        stream = std::make_unique<StreamPredictor>(predictor, summary.sample_rate);
      }
      if (!block.empty()) stream->push(block.data(), block.size(), sink);
      summary.samples += static_cast<long long>(block.size());
      if (!more) break;
    }
    if (stop && stop->load()) {
      summary.interrupted = true;
    } else if (stream) {
      stream->finish(sink);
    }
  } catch (...) {
    account();
    throw;
  }
  account();
  if (!quiet) {
    log << "predict: stream of " << summary.samples << " samples at " << summary.sample_rate << " Hz ("
        << summary.channels << " channels): " << summary.frames << " frames from " << summary.windows << " windows"
        << (summary.interrupted ? ", interrupted" : "") << "\n";
  }
  return summary;
}

}  // namespace gesturegru::predict
