// Speech to motion while the speech is still arriving: the windows, chaining and cross-fades of
// Predictor::predict (predictor.h), each window run as soon as its audio is there, never waiting
// for later audio (docs/predict.md, "Streaming"). With the same audio, model and options the
// frames equal Predictor::predict of the whole clip with predict.encode_batch 1 bit for bit (the
// same log-mel arithmetic, encoder and decoder at batch 1, the overlap-add in the same order).
//
// The model's arithmetic runs on the calling thread alone (products on one thread, FTZ + DAZ as
// nn.flush_denormals says, set on this thread only), as each of predict()'s threads does;
// workspaces are allocated in the constructor and by the first window.
#pragma once

#include <chrono>
#include <cstddef>
#include <functional>
#include <iosfwd>
#include <vector>

#include "gesturegru/audio/logmel_stream.h"
#include "gesturegru/motion/representation.h"
#include "gesturegru/nn/tensor.h"
#include "gesturegru/predict/predictor.h"
#include "gesturegru/util/stop_flag.h"

namespace gesturegru::audio {
class PcmStreamReader;
}

namespace gesturegru::predict {

// Receives the motion frames in order: `frames` (F x representation dims, model rate, not
// normalised) are frames [first, first + F) of the take.
class MotionSink {
 public:
  virtual ~MotionSink() = default;
  virtual void write(const motion::FrameMatrix& frames, long long first) = 0;
};

// One window run (for latency measurements).
struct StreamWindow {
  int index = 0;                  // k
  long long samples_seen = 0;     // audio samples pushed when it ran
  long long first_frame = 0;      // frames [first_frame, first_frame + frames) written after it
  int frames = 0;
  double compute_seconds = 0;     // encoder + decoder + overlap-add + the sink's write
  std::chrono::steady_clock::time_point written;  // when the sink returned
};

class StreamPredictor {
 public:
  // `predictor` gives the model and the options (hop, seed pose; predict.fps is ignored: frames
  // are at the model rate) and must outlive this object; `sample_rate` is the stream's.
  // ConfigError as LogMelStream (audio.padding must be "zero").
  StreamPredictor(Predictor& predictor, int sample_rate);

  // Mono samples (after the channel mixdown): every window whose audio is complete runs and its
  // completed frames go to `sink`.
  void push(const float* samples, std::size_t count, MotionSink& sink);
  // The end of the audio: the remaining windows (over silence after the end) and the last frames.
  // DataError when the stream held no whole log-mel frame. Nothing may be pushed afterwards.
  void finish(MotionSink& sink);

  // Called after every window (optional; for benchmarks and progress).
  std::function<void(const StreamWindow&)> on_window;

  int windows_run() const { return next_window_; }
  long long frames_written() const { return frames_written_; }
  long long audio_frames() const { return static_cast<long long>(logmel_.frames_taken()); }
  bool finished() const { return finished_; }

 private:
  using Mat = nn::Matrix<float>;
  // Normalises every log-mel frame ready and runs every window whose audio is complete.
  void drain_features(MotionSink& sink);
  // Appends the normalised row `row` as padded audio row next_row_ (moving the kept rows to the
  // front when the history is full).
  void append_row(const Mat& row);
  // Runs window next_window_ (its padded rows are all in history_) and writes the frames it
  // completes: up to (k + 1) h, or up to `end` when it is the last window.
  void run_window(MotionSink& sink, bool last, long long end);
  // Writes frames [frames_written_, until) from the window predictions in recent_.
  void write_frames(MotionSink& sink, long long until, bool last_is_final);

  Predictor& predictor_;
  audio::LogMelStream logmel_;
  int Te_ = 0, To_ = 0, hop_ = 0, Din_ = 0, Dm_ = 0;
  bool finished_ = false;
  // Padded audio rows as predict() pads them: row p is audio frame p - (Te - To), silence before.
  Mat history_;             // R x Din, R = 2 Te + h + L: rows [history_base_, history_base_ + R)
  int lookback_ = 0;        // L: rows of the rest gate's lookback beyond a window's Te
  long long history_base_ = 0;
  long long next_row_ = 0;  // padded rows appended so far
  int next_window_ = 0;
  long long frames_written_ = 0;
  // The last ceil(To / h) windows' predictions (normalised), window k in slot k % slots.
  std::vector<Mat> recent_;  // each To x Dm
  int newest_ = -1;          // index of the newest window in recent_
  // Workspaces.
  audio::FeatureMatrix feature_row_;  // 1 x bands
  Mat normalised_row_;                // 1 x Din
  Mat encoder_input_;                 // Te x Din
  Mat decoder_state_;                 // 1 x H
  Mat known_pose_;                    // 1 x Dm
  Mat blended_;                       // F x Dm (the frames written at once, joined; F = h but for the first and last windows)
  Mat joined_;                        // To x Dm join "newest": a window's frames as joined
  Mat last_frame_;                    // 1 x Dm  join "newest": the last frame written (normalised)
  motion::FrameMatrix out_;           // F x Dm, denormalised
};

struct StreamSummary {
  int sample_rate = 0;
  int channels = 0;
  long long samples = 0;       // mono samples read
  long long audio_frames = 0;  // log-mel frames
  long long frames = 0;        // motion frames written
  int windows = 0;
  bool interrupted = false;    // `stop` was set: ended after the window in progress, no end windows
};

// predict --stream: reads `reader` to its end, predicting as the audio arrives, into `sink`.
// Stops early (summary.interrupted) when *stop becomes true, checked between reads (a signal
// handler sets it; the read returns when the signal interrupts it). A malformed stream throws
// DataError after every complete frame before the fault was written. Unless `quiet`, one line on
// `log` at the end.
StreamSummary predict_stream(Predictor& predictor, audio::PcmStreamReader& reader, MotionSink& sink,
                             const util::StopFlag* stop, std::ostream& log, bool quiet);

}  // namespace gesturegru::predict
