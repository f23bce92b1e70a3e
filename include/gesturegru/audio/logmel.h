// Log mel-spectrogram features: the paper's speech input (log of 27 mel-scaled FFT magnitude
// values per frame, no cosine transform), at the model's frame rate so that feature frame i and
// motion frame i describe the same instant.
//
// Alignment: frame i is centred on time i / fps, its window starts W/2 samples before that
// (W = window length), and there is one frame per centre time in [0, duration); details and the
// padding: docs/audio.md ("Alignment and padding").
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "gesturegru/util/options.h"

namespace gesturegru::audio {

struct AudioClip;

// Frames x bands, row i = frame i.
using FeatureMatrix = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

// Config keys "audio.<field>". Defaults follow the paper and openSMILE's usual framing, with the
// hop set to the model's 50 fps and filters defined as torchaudio's
// melscale_fbanks(..., norm=None, mel_scale="htk") so that a reference exists in a known library.
struct LogMelOptions {
  // audio.num_bands: the paper's 27 mel values per frame.
  int num_bands = 27;
  // audio.fps: frames per second; 50 = the model's frame rate (a 20 ms hop).
  double fps = 50.0;
  // audio.frame_ms: analysis window length; openSMILE's usual 25 ms.
  double frame_ms = 25.0;
  // audio.window: "hamming" (openSMILE's usual) or "hann"; both symmetric (w[0] = w[W-1]),
  // as torch.hamming_window(W, periodic=False).
  std::string window = "hamming";
  // audio.fft_size: 0 = the next power of two >= the window length (openSMILE's zero padding);
  // otherwise a power of two >= the window length.
  int fft_size = 0;
  // audio.power: exponent on |FFT|; 1 = magnitude spectrum as in the paper, 2 = power spectrum.
  double power = 1.0;
  // audio.low_hz: lowest filter edge; 20 Hz, openSMILE's usual lower band limit.
  double low_hz = 20.0;
  // audio.high_hz: highest filter edge; 8 kHz holds most speech energy. Clipped to the Nyquist
  // frequency when the file's sample rate is lower than 2 * high_hz.
  double high_hz = 8000.0;
  // audio.log_floor: features are ln(max(mel, log_floor)); 1e-4 (ln = -9.21) is about the
  // quietest band value a nonzero 16-bit recording gives (1 LSB of noise: -9.8 .. -9.1 at
  // 16-44.1 kHz), so digital silence lands next to the quietest sound a corpus holds instead of
  // 14 below it (1e-10, ln = -23.03, was a value no recording's features reach; models drifted
  // on it). Band values of a recording stay above it (docs/audio.md).
  double log_floor = 1e-4;
  // audio.pre_emphasis: k in y[n] = x[n] - k x[n-1] over the whole signal; 0 = none, as in the paper.
  double pre_emphasis = 0.0;
  // audio.padding: what lies outside the signal for the first and last windows: "zero" (silence,
  // invents no signal) or "reflect" (mirror image without repeating the edge sample, as numpy's
  // and torch's "reflect").
  std::string padding = "zero";

  static constexpr const char* kSection = "audio";
  static void register_options(util::OptionRegistry<LogMelOptions>& r);

  // ConfigError naming the key (e.g. "audio.num_bands") and the accepted range for a bad value:
  // the registered ranges, fft_size a power of two, high_hz above low_hz.
  void validate() const;
  // validate() plus the checks that depend on the sample rate: a window of at least 2 samples,
  // an explicit fft_size >= the window, low_hz below the (clipped) high_hz.
  void validate_for_rate(int sample_rate) const;

  // {"num_bands": 27, ...}: the feature cache's and gesture-data's record of the options.
  nlohmann::json to_json() const;
};

class LogMelExtractor;

// The buffers of one thread's frame computations (FFT input and spectrum, magnitudes), made for
// one extractor; reused by LogMelExtractor::compute_frames so that a stream allocates them once.
class LogMelWorkspace {
 public:
  explicit LogMelWorkspace(const LogMelExtractor& extractor);
  ~LogMelWorkspace();
  LogMelWorkspace(const LogMelWorkspace&) = delete;
  LogMelWorkspace& operator=(const LogMelWorkspace&) = delete;

 private:
  friend class LogMelExtractor;
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Extracts log-mel frames from signals at one sample rate. Build it once per (options,
// sample_rate): the window, the filterbank and the FFTW plan are made in the constructor (plan
// creation is serialised by a process-wide mutex, as FFTW's planner is not thread-safe).
// compute() is const and thread-safe: each call uses its own buffers (allocated once per call,
// never per frame) with the shared plan.
class LogMelExtractor {
 public:
  // ConfigError (validate_for_rate) for bad options or a sample rate < 1.
  LogMelExtractor(const LogMelOptions& options, int sample_rate);
  ~LogMelExtractor();
  LogMelExtractor(const LogMelExtractor&) = delete;
  LogMelExtractor& operator=(const LogMelExtractor&) = delete;
  // A moved-from extractor may only be destroyed or assigned to.
  LogMelExtractor(LogMelExtractor&&) noexcept;
  LogMelExtractor& operator=(LogMelExtractor&&) noexcept;

  // num_frames(n) x num_bands, every value finite. An empty signal gives 0 rows. DataError for
  // padding "reflect" on a signal too short to mirror (fewer samples than the first or last window
  // overhangs, + 1); for a NaN or infinite sample inside a frame's window (naming the sample index
  // and time); and for a frame whose float spectrum overflows (samples of about 1e17 and more,
  // never real sound: naming the frame, its time and its largest sample). See docs/audio.md.
  FeatureMatrix compute(const float* samples, std::size_t num_samples) const;
  FeatureMatrix compute(const std::vector<float>& samples) const {
    return compute(samples.data(), samples.size());
  }
  // compute(clip.samples) with clip.path at the front of DataError messages.
  FeatureMatrix compute(const AudioClip& clip) const;
  // Same, writing into `out` (resized to num_frames x num_bands; no allocation when it already
  // has that shape) — for callers that extract many clips of similar length.
  void compute_into(const float* samples, std::size_t num_samples, FeatureMatrix& out) const;

  // Frames [first, first + count) into `out` (count x bands, row-major), with the arithmetic of
  // compute_into, from a part of a signal: `x` holds samples [offset, offset + available) after
  // pre-emphasis (y[n] = x[n] - k x[n-1], y[0] = x[0], in float as compute_into does), and the whole
  // signal has `length` samples (pass a length beyond every window while the end is not known).
  // ConfigError when a frame's window reaches outside the samples given; DataError for a frame
  // whose spectrum is not finite (naming the sample when `raw` holds the whole raw signal).
  // (The stream extractor of audio/logmel_stream.h feeds it.)
  void compute_frames(const float* x, long long offset, long long available, long long length, std::size_t first,
                      std::size_t count, float* out, LogMelWorkspace& workspace, const float* raw = nullptr,
                      std::size_t raw_count = 0) const;

  // ceil(num_samples * fps / sample_rate): one frame per centre time i / fps in [0, duration).
  std::size_t num_frames(std::size_t num_samples) const;
  // Sample index of frame i's centre time: round(i * sample_rate / fps).
  long long frame_center_sample(std::size_t frame) const;
  // First sample of frame i's window (may be negative: padding).
  long long frame_start_sample(std::size_t frame) const;

  const LogMelOptions& options() const;
  int sample_rate() const;
  int num_bands() const;
  int window_length() const;  // W = round(frame_ms * sample_rate / 1000) samples
  int fft_size() const;
  int num_bins() const;       // fft_size / 2 + 1
  double high_hz() const;     // after clipping to the Nyquist frequency
  // The analysis window (W values) and the filterbank (num_bins x num_bands, column b = filter b),
  // for tests and plots.
  const std::vector<float>& window() const;
  Eigen::MatrixXf filterbank() const;

 private:
  // Throws the DataError for frame `frame` whose band sums came out NaN or infinite.
  [[noreturn]] void reject_frame(const float* samples, std::size_t num_samples, std::size_t frame) const;

  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// HTK mel scale as torchaudio computes it: 2595 log10(1 + hz / 700) (= 1127 ln(1 + hz / 700)).
double hz_to_mel_htk(double hz);
double mel_to_hz_htk(double mel);

// torchaudio.functional.melscale_fbanks(num_bins, low_hz, high_hz, num_bands, sample_rate,
// norm=None, mel_scale="htk"): num_bins x num_bands triangular filters on the bin frequencies
// k * sample_rate / (2 * (num_bins - 1)), peaks at num_bands + 2 points evenly spaced in mel.
Eigen::MatrixXd mel_filterbank_htk(int num_bins, double low_hz, double high_hz, int num_bands,
                                   int sample_rate);

// A deterministic speech-like test signal (harmonic series on a gliding pitch, a chirp, an
// amplitude envelope at syllable rate and a little noise), peak below 1, for benchmarks and
// tests. Same seed, rate and length give the same samples (up to libm rounding of sin).
std::vector<float> make_test_signal(double seconds, int sample_rate, unsigned seed = 1);

}  // namespace gesturegru::audio
