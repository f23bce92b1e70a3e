#include "gesturegru/audio/logmel.h"

#include <fftw3.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <mutex>
#include <sstream>

#include "gesturegru/audio/audio_file.h"
#include "gesturegru/util/error.h"

namespace gesturegru::audio {

namespace {

constexpr double kPi = 3.14159265358979323846;

// FFTW's planner (and plan destruction) share global state; fftwf_execute_* on distinct arrays
// is the only thread-safe entry point.
std::mutex& fftw_planner_mutex() {
  static std::mutex m;
  return m;
}

std::string number(double v) {
  std::ostringstream s;
  s.precision(10);
  s << v;
  return s.str();
}

[[noreturn]] void bad_value(const std::string& key, const std::string& value,
                            const std::string& expected) {
  throw ConfigError("config key '" + key + "': expected " + expected + ", got " + value);
}

bool is_power_of_two(long long n) { return n > 0 && (n & (n - 1)) == 0; }

int next_power_of_two(int n) {
  int p = 1;
  while (p < n) p <<= 1;
  return p;
}

int window_length_for(double frame_ms, int sample_rate) {
  return static_cast<int>(std::lround(frame_ms * sample_rate / 1000.0));
}

}  // namespace

// Memory from fftwf_malloc: aligned as FFTW's plans expect for the new-array execute calls.
// Outside the anonymous namespace: LogMelWorkspace::Impl (external linkage) holds them.
namespace detail {
template <typename T>
struct FftwBuffer {
  explicit FftwBuffer(size_t n) : data(static_cast<T*>(fftwf_malloc(sizeof(T) * std::max<size_t>(n, 1)))) {
    if (!data) throw RuntimeFailure("out of memory allocating an FFT buffer");
  }
  ~FftwBuffer() { fftwf_free(data); }
  FftwBuffer(const FftwBuffer&) = delete;
  FftwBuffer& operator=(const FftwBuffer&) = delete;
  T* data;
};
}  // namespace detail
using detail::FftwBuffer;

// ---------------------------------------------------------------------------------------------
// Options

void LogMelOptions::register_options(util::OptionRegistry<LogMelOptions>& r) {
  using util::at_least;
  using util::between;
  using util::from_below;
  using util::one_of;
  using O = LogMelOptions;
  r.field("num_bands", &O::num_bands, "log-mel bands per frame (paper: 27)", between(1, 1024));
  r.field("fps", &O::fps, "feature frames per second (= the model's motion fps)", between(1, 1000));
  r.field("frame_ms", &O::frame_ms, "analysis window length in ms", between(1, 1000));
  r.field("window", &O::window, "analysis window shape", one_of({"hamming", "hann"}));
  r.field("fft_size", &O::fft_size, "FFT length (0: next power of two >= window)", between(0, 1 << 20));
  r.field("power", &O::power, "exponent on |FFT| (1: magnitude, 2: power)", between(0.1, 4));
  r.field("low_hz", &O::low_hz, "lowest mel filter edge in Hz", at_least(0));
  r.field("high_hz", &O::high_hz, "highest mel filter edge in Hz (clipped to Nyquist)", at_least(1));
  // The floor is applied in float: it must be a normal float and below 1.
  r.field("log_floor", &O::log_floor, "features are ln(max(mel, log_floor))", from_below(1e-30, 1));
  r.field("pre_emphasis", &O::pre_emphasis, "k in y[n] = x[n] - k x[n-1] (0: none)", from_below(0, 1));
  r.field("padding", &O::padding, "signal outside the file for edge windows", one_of({"zero", "reflect"}));
}

void LogMelOptions::validate() const {
  util::check_options(*this);
  if (fft_size != 0 && (!is_power_of_two(fft_size) || fft_size < 2)) {
    bad_value("audio.fft_size", std::to_string(fft_size),
              "0 (next power of two of the window) or a power of two in [2, 1048576]");
  }
  if (high_hz <= low_hz) {
    bad_value("audio.high_hz", number(high_hz), "a frequency above audio.low_hz = " + number(low_hz) + " Hz");
  }
}

void LogMelOptions::validate_for_rate(int sample_rate) const {
  validate();
  if (sample_rate < 1) {
    throw ConfigError("sample rate " + std::to_string(sample_rate) + " Hz: expected >= 1 Hz");
  }
  const int w = window_length_for(frame_ms, sample_rate);
  if (w < 2) {
    bad_value("audio.frame_ms", number(frame_ms),
              "a window of at least 2 samples at " + std::to_string(sample_rate) + " Hz (gives " +
                  std::to_string(w) + ")");
  }
  if (fft_size != 0 && fft_size < w) {
    bad_value("audio.fft_size", std::to_string(fft_size),
              "0 or a power of two >= the window length of " + std::to_string(w) + " samples at " +
                  std::to_string(sample_rate) + " Hz");
  }
  const double nyquist = sample_rate / 2.0;
  if (low_hz >= std::min(high_hz, nyquist)) {
    bad_value("audio.low_hz", number(low_hz),
              "a frequency below min(audio.high_hz, Nyquist) = " +
                  number(std::min(high_hz, nyquist)) + " Hz at " + std::to_string(sample_rate) +
                  " Hz");
  }
}

nlohmann::json LogMelOptions::to_json() const { return util::options_to_json(*this); }

// ---------------------------------------------------------------------------------------------
// Mel scale and filterbank

double hz_to_mel_htk(double hz) { return 2595.0 * std::log10(1.0 + hz / 700.0); }
double mel_to_hz_htk(double mel) { return 700.0 * (std::pow(10.0, mel / 2595.0) - 1.0); }

Eigen::MatrixXd mel_filterbank_htk(int num_bins, double low_hz, double high_hz, int num_bands,
                                   int sample_rate) {
  // Peaks: num_bands + 2 points evenly spaced in mel from low_hz to high_hz (filter b rises from
  // point b to b+1 and falls to b+2), as torchaudio's _create_triangular_filterbank.
  const double mel_low = hz_to_mel_htk(low_hz);
  const double mel_high = hz_to_mel_htk(high_hz);
  std::vector<double> points(static_cast<size_t>(num_bands) + 2);
  const double step = (mel_high - mel_low) / (num_bands + 1);
  for (int p = 0; p < num_bands + 2; ++p) points[p] = mel_to_hz_htk(mel_low + step * p);

  const double bin_hz = (num_bins > 1) ? sample_rate / (2.0 * (num_bins - 1)) : 0.0;
  Eigen::MatrixXd fb = Eigen::MatrixXd::Zero(num_bins, num_bands);  // bins x bands
  for (int k = 0; k < num_bins; ++k) {
    const double f = k * bin_hz;
    for (int b = 0; b < num_bands; ++b) {
      const double rise = (f - points[b]) / (points[b + 1] - points[b]);
      const double fall = (points[b + 2] - f) / (points[b + 2] - points[b + 1]);
      fb(k, b) = std::max(0.0, std::min(rise, fall));
    }
  }
  return fb;
}

// ---------------------------------------------------------------------------------------------
// Extractor

struct LogMelExtractor::Impl {
  LogMelOptions options;
  int sample_rate = 0;
  int window_length = 0;  // W
  int fft_size = 0;       // N >= W; the window sits in in[0, W), in[W, N) stays zero
  int num_bins = 0;       // N / 2 + 1
  double high_hz = 0.0;   // after clipping to Nyquist
  bool integer_fps = false;
  long long fps_int = 0;
  std::vector<float> window;  // W
  Eigen::MatrixXd filterbank;  // bins x bands (dense copy for inspection)
  // Sparse filters: band b uses bins [first_bin[b], first_bin[b] + weights_of(b).size()).
  std::vector<int> first_bin;        // bands
  std::vector<int> weight_offset;    // bands + 1, into weights
  std::vector<float> weights;
  fftwf_plan plan = nullptr;

  ~Impl() {
    if (plan) {
      std::lock_guard<std::mutex> lock(fftw_planner_mutex());
      fftwf_destroy_plan(plan);
    }
  }
};

LogMelExtractor::LogMelExtractor(const LogMelOptions& options, int sample_rate)
    : impl_(std::make_unique<Impl>()) {
  options.validate_for_rate(sample_rate);
  Impl& m = *impl_;
  m.options = options;
  m.sample_rate = sample_rate;
  m.window_length = window_length_for(options.frame_ms, sample_rate);
  m.fft_size = options.fft_size != 0 ? options.fft_size : next_power_of_two(m.window_length);
  m.num_bins = m.fft_size / 2 + 1;
  m.high_hz = std::min(options.high_hz, sample_rate / 2.0);
  m.integer_fps = options.fps == std::floor(options.fps);
  m.fps_int = static_cast<long long>(options.fps);

  // Symmetric window (w[0] == w[W-1]): torch.hamming_window(W, periodic=False) and
  // torch.hann_window(W, periodic=False).
  const int w_len = m.window_length;
  const double a = options.window == "hamming" ? 0.54 : 0.5;
  m.window.resize(w_len);
  for (int n = 0; n < w_len; ++n) {
    m.window[n] = static_cast<float>(a - (1.0 - a) * std::cos(2.0 * kPi * n / (w_len - 1)));
  }

  m.filterbank = mel_filterbank_htk(m.num_bins, options.low_hz, m.high_hz, options.num_bands,
                                    sample_rate);
  m.first_bin.resize(options.num_bands);
  m.weight_offset.assign(options.num_bands + 1, 0);
  for (int b = 0; b < options.num_bands; ++b) {
    int lo = 0;
    while (lo < m.num_bins && m.filterbank(lo, b) == 0.0) ++lo;
    int hi = m.num_bins;
    while (hi > lo && m.filterbank(hi - 1, b) == 0.0) --hi;
    m.first_bin[b] = lo;
    for (int k = lo; k < hi; ++k) m.weights.push_back(static_cast<float>(m.filterbank(k, b)));
    m.weight_offset[b + 1] = static_cast<int>(m.weights.size());
  }

  // FFTW_ESTIMATE: the plan depends only on the size, so features are bit-identical from run to
  // run (FFTW_MEASURE may pick a different algorithm each time) and planning costs microseconds.
  FftwBuffer<float> in(m.fft_size);
  FftwBuffer<fftwf_complex> out(m.num_bins);
  {
    std::lock_guard<std::mutex> lock(fftw_planner_mutex());
    m.plan = fftwf_plan_dft_r2c_1d(m.fft_size, in.data, out.data, FFTW_ESTIMATE);
  }
  if (!m.plan) {
    throw RuntimeFailure("FFTW could not plan a real FFT of size " + std::to_string(m.fft_size));
  }
}

struct LogMelWorkspace::Impl {
  explicit Impl(const LogMelExtractor& extractor)
      : in(static_cast<size_t>(extractor.fft_size())),
        spectrum(static_cast<size_t>(extractor.num_bins())),
        magnitude(static_cast<size_t>(extractor.num_bins())) {
    std::fill(in.data, in.data + extractor.fft_size(), 0.0f);  // in[W, N) stays zero
  }
  FftwBuffer<float> in;               // N: windowed frame, zeros after W
  FftwBuffer<fftwf_complex> spectrum;  // N/2+1
  std::vector<float> magnitude;        // N/2+1: |X|^power
};

LogMelWorkspace::LogMelWorkspace(const LogMelExtractor& extractor) : impl_(std::make_unique<Impl>(extractor)) {}
LogMelWorkspace::~LogMelWorkspace() = default;

LogMelExtractor::~LogMelExtractor() = default;
LogMelExtractor::LogMelExtractor(LogMelExtractor&&) noexcept = default;
LogMelExtractor& LogMelExtractor::operator=(LogMelExtractor&&) noexcept = default;

const LogMelOptions& LogMelExtractor::options() const { return impl_->options; }
int LogMelExtractor::sample_rate() const { return impl_->sample_rate; }
int LogMelExtractor::num_bands() const { return impl_->options.num_bands; }
int LogMelExtractor::window_length() const { return impl_->window_length; }
int LogMelExtractor::fft_size() const { return impl_->fft_size; }
int LogMelExtractor::num_bins() const { return impl_->num_bins; }
double LogMelExtractor::high_hz() const { return impl_->high_hz; }
const std::vector<float>& LogMelExtractor::window() const { return impl_->window; }
Eigen::MatrixXf LogMelExtractor::filterbank() const { return impl_->filterbank.cast<float>(); }

std::size_t LogMelExtractor::num_frames(std::size_t num_samples) const {
  const Impl& m = *impl_;
  // Frames i with centre time i / fps < duration = num_samples / sample_rate.
  if (m.integer_fps) {
    const unsigned long long numerator = static_cast<unsigned long long>(num_samples) * m.fps_int;
    return static_cast<std::size_t>((numerator + m.sample_rate - 1) / m.sample_rate);
  }
  const long double exact = static_cast<long double>(num_samples) * m.options.fps / m.sample_rate;
  return static_cast<std::size_t>(std::ceil(exact - 1e-9L));
}

long long LogMelExtractor::frame_center_sample(std::size_t frame) const {
  const Impl& m = *impl_;
  if (m.integer_fps) {
    // round(frame * sample_rate / fps) in integers: exact for any length.
    const long long num = static_cast<long long>(frame) * m.sample_rate;
    return (2 * num + m.fps_int) / (2 * m.fps_int);
  }
  return std::llround(static_cast<long double>(frame) * m.sample_rate / m.options.fps);
}

long long LogMelExtractor::frame_start_sample(std::size_t frame) const {
  return frame_center_sample(frame) - impl_->window_length / 2;
}

FeatureMatrix LogMelExtractor::compute(const float* samples, std::size_t num_samples) const {
  FeatureMatrix out;
  compute_into(samples, num_samples, out);
  return out;
}

void LogMelExtractor::compute_into(const float* samples, std::size_t num_samples,
                                   FeatureMatrix& out) const {
  const Impl& m = *impl_;
  const std::size_t frames = num_frames(num_samples);
  const int bands = m.options.num_bands;
  if (out.rows() != static_cast<Eigen::Index>(frames) || out.cols() != bands) {
    out.resize(static_cast<Eigen::Index>(frames), bands);
  }
  if (frames == 0) return;

  const long long length = static_cast<long long>(num_samples);
  const int w_len = m.window_length;
  const bool reflect = m.options.padding == "reflect";
  if (reflect) {
    const long long before = std::max(0LL, -frame_start_sample(0));
    const long long after = std::max(0LL, frame_start_sample(frames - 1) + w_len - length);
    if (std::max(before, after) > length - 1) {
      throw DataError("signal of " + std::to_string(length) +
                      " samples is too short for audio.padding = \"reflect\" (needs more than " +
                      std::to_string(std::max(before, after)) + " samples)");
    }
  }

  // Pre-emphasis over the whole signal (x[-1] = 0): one copy per call, none per frame.
  std::vector<float> emphasised;
  const float* x = samples;
  if (m.options.pre_emphasis != 0.0) {
    const float k = static_cast<float>(m.options.pre_emphasis);
    emphasised.resize(num_samples);
    emphasised[0] = samples[0];
    for (std::size_t n = 1; n < num_samples; ++n) emphasised[n] = samples[n] - k * samples[n - 1];
    x = emphasised.data();
  }

  LogMelWorkspace workspace(*this);
  compute_frames(x, 0, length, length, 0, frames, out.data(), workspace, samples, num_samples);
}

void LogMelExtractor::compute_frames(const float* x, long long offset, long long available, long long length,
                                     std::size_t first, std::size_t count, float* out, LogMelWorkspace& workspace,
                                     const float* raw, std::size_t raw_count) const {
  const Impl& m = *impl_;
  const int bands = m.options.num_bands;
  const int w_len = m.window_length;
  const bool reflect = m.options.padding == "reflect";
  auto throw_outside = [&](std::size_t frame) {
    throw ConfigError("log-mel frame " + std::to_string(frame) + " needs samples outside the " +
                      std::to_string(available) + " given from sample " + std::to_string(offset));
  };
  float* in = workspace.impl_->in.data;                 // N: windowed frame, zeros after W
  fftwf_complex* spectrum_data = workspace.impl_->spectrum.data;  // N/2+1
  float* magnitude = workspace.impl_->magnitude.data();  // |X|^power
  const float* window = m.window.data();
  const float floor_value = static_cast<float>(m.options.log_floor);
  const double power = m.options.power;
  for (std::size_t i = first; i < first + count; ++i) {
    const long long start = frame_start_sample(i);
    if (start >= 0 && start + w_len <= length) {
      if (start + w_len > offset + available || start < offset) throw_outside(i);
      const float* src = x + (start - offset);
      for (int n = 0; n < w_len; ++n) in[n] = src[n] * window[n];
    } else {
      for (int n = 0; n < w_len; ++n) {
        long long j = start + n;
        float v = 0.0f;
        if (j >= 0 && j < length) {
          if (j < offset || j >= offset + available) throw_outside(i);
          v = x[j - offset];
        } else if (reflect) {
          j = j < 0 ? -j : 2 * (length - 1) - j;  // mirror without repeating the edge sample
          if (j < offset || j >= offset + available) throw_outside(i);
          v = x[j - offset];
        }
        in[n] = v * window[n];
      }
    }
    fftwf_execute_dft_r2c(m.plan, in, spectrum_data);
    if (power == 1.0) {
      for (int k = 0; k < m.num_bins; ++k) {
        magnitude[k] = std::sqrt(spectrum_data[k][0] * spectrum_data[k][0] +
                                 spectrum_data[k][1] * spectrum_data[k][1]);
      }
    } else if (power == 2.0) {
      for (int k = 0; k < m.num_bins; ++k) {
        magnitude[k] = spectrum_data[k][0] * spectrum_data[k][0] +
                       spectrum_data[k][1] * spectrum_data[k][1];
      }
    } else {
      const float half_power = static_cast<float>(power / 2.0);
      for (int k = 0; k < m.num_bins; ++k) {
        magnitude[k] = std::pow(spectrum_data[k][0] * spectrum_data[k][0] +
                                    spectrum_data[k][1] * spectrum_data[k][1],
                                half_power);
      }
    }
    float* row = out + (i - first) * bands;
    for (int b = 0; b < bands; ++b) {
      const float* wts = m.weights.data() + m.weight_offset[b];
      const float* mag = magnitude + m.first_bin[b];
      const int used = m.weight_offset[b + 1] - m.weight_offset[b];
      float sum = 0.0f;
      for (int k = 0; k < used; ++k) sum += wts[k] * mag[k];
      // NaN or inf: a non-finite sample in the window, or a spectrum beyond float (|x| ~ 1e17).
      if (!(sum <= std::numeric_limits<float>::max())) {
        if (raw) reject_frame(raw, raw_count, i);
        throw DataError("log-mel frame " + std::to_string(i) + " (t = " + number(i / m.options.fps) +
                        " s): the spectrum is not finite (a NaN, infinite or huge sample in its window)");
      }
      row[b] = std::log(std::max(sum, floor_value));
    }
  }
}

void LogMelExtractor::reject_frame(const float* samples, std::size_t num_samples, std::size_t frame) const {
  const Impl& m = *impl_;
  const long long length = static_cast<long long>(num_samples);
  const long long start = frame_start_sample(frame);
  const bool reflect = m.options.padding == "reflect";
  // The samples the frame was made of, as compute_into maps them (plus the one before each for
  // pre-emphasis), in order.
  long long peak_index = -1;
  float peak = 0.0f;
  for (long long j = start - 1; j < start + m.window_length; ++j) {
    long long source = j;
    if (source < 0 || source >= length) {
      if (!reflect) continue;
      source = source < 0 ? -source : 2 * (length - 1) - source;
      if (source < 0 || source >= length) continue;
    }
    const float v = samples[source];
    if (!std::isfinite(v)) {
      const double t = static_cast<double>(source) / m.sample_rate;
      throw DataError("sample " + std::to_string(source) + " (t = " + number(t) + " s, in log-mel frame " +
                      std::to_string(frame) + ") is " + (std::isnan(v) ? "NaN" : "infinite") +
                      ", expected a finite value");
    }
    if (std::abs(v) > peak || peak_index < 0) {
      peak = std::abs(v);
      peak_index = source;
    }
  }
  std::ostringstream peak_text;  // float precision: 1e26f prints as 1e+26
  peak_text << peak;
  throw DataError("log-mel frame " + std::to_string(frame) + " (t = " + number(frame / m.options.fps) +
                  " s): the spectrum overflows float; the window's largest sample is " + peak_text.str() +
                  " (sample " + std::to_string(peak_index) +
                  "), expected sound samples within about [-1, 1] (a float file holding garbage?)");
}

FeatureMatrix LogMelExtractor::compute(const AudioClip& clip) const {
  try {
    return compute(clip.samples);
  } catch (const DataError& e) {
    throw DataError("'" + clip.path + "': " + e.what());
  }
}

// ---------------------------------------------------------------------------------------------
// Test signal

std::vector<float> make_test_signal(double seconds, int sample_rate, unsigned seed) {
  if (!(seconds >= 0.0) || sample_rate < 1) {
    throw ConfigError("make_test_signal: seconds = " + number(seconds) + ", sample rate = " +
                      std::to_string(sample_rate) + ": expected seconds >= 0 and rate >= 1");
  }
  const std::size_t n = static_cast<std::size_t>(std::llround(seconds * sample_rate));
  std::vector<float> out(n);
  const double nyquist = sample_rate / 2.0;
  const double chirp_top = std::min(6000.0, 0.45 * sample_rate);
  uint32_t state = seed * 2654435761u + 12345u;  // LCG for the noise: same on every platform
  // Pitch glide (0.7 Hz) and syllable envelope (4 Hz) vary slowly: evaluated every kBlock samples
  // and interpolated linearly in between, which keeps the generator fast for 10-minute signals.
  constexpr std::size_t kBlock = 64;
  auto pitch_at = [](double t) { return 150.0 + 50.0 * std::sin(2.0 * kPi * 0.7 * t); };
  auto envelope_at = [](double t) { return 0.55 + 0.45 * std::sin(2.0 * kPi * 4.0 * t); };
  double f0_phase = 0.0;
  double pitch0 = 0.0, pitch1 = 0.0, envelope0 = 0.0, envelope1 = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    const double t = static_cast<double>(i) / sample_rate;
    const std::size_t in_block = i % kBlock;
    if (in_block == 0) {
      const double t_end = static_cast<double>(i + kBlock) / sample_rate;
      pitch0 = pitch_at(t);
      pitch1 = pitch_at(t_end);
      envelope0 = envelope_at(t);
      envelope1 = envelope_at(t_end);
    }
    const double blend = static_cast<double>(in_block) / kBlock;
    const double f0 = pitch0 + (pitch1 - pitch0) * blend;  // gliding pitch
    f0_phase += 2.0 * kPi * f0 / sample_rate;
    if (f0_phase > 2.0 * kPi) f0_phase -= 2.0 * kPi;
    // Harmonics h = 1..8 below Nyquist, sin(h p) by the recurrence
    // sin(h p) = 2 cos(p) sin((h-1) p) - sin((h-2) p): two trig calls per sample instead of eight.
    const double two_cos = 2.0 * std::cos(f0_phase);
    double s_prev = 0.0, s_cur = std::sin(f0_phase), voiced = 0.0;
    for (int h = 1; h <= 8 && h * f0 < nyquist; ++h) {
      voiced += s_cur / h;
      const double s_next = two_cos * s_cur - s_prev;
      s_prev = s_cur;
      s_cur = s_next;
    }
    const double envelope = envelope0 + (envelope1 - envelope0) * blend;  // syllable rate
    // Linear chirp 200 Hz .. chirp_top repeating every second.
    const double tc = std::fmod(t, 1.0);
    const double chirp = 0.1 * std::sin(2.0 * kPi * (200.0 * tc + 0.5 * (chirp_top - 200.0) * tc * tc));
    state = state * 1664525u + 1013904223u;
    const double noise = 0.02 * (static_cast<double>(state >> 8) / 16777216.0 * 2.0 - 1.0);
    out[i] = static_cast<float>(0.3 * envelope * voiced + chirp + noise);
  }
  return out;
}

}  // namespace gesturegru::audio
