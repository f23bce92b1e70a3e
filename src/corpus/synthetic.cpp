#include "gesturegru/corpus/synthetic.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "gesturegru/audio/audio_file.h"
#include "gesturegru/util/atomic_file.h"
#include "gesturegru/util/error.h"

namespace gesturegru::corpus {

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kBackground = 0.002;  // background noise peak (-54 dBFS; -59 dBFS rms)

// splitmix64: tiny, fast and fully specified, so the corpus is the same on every platform and
// standard library (std::uniform_real_distribution is not).
// The toolkit's Rng (util/rng.h, mt19937_64) is not used here: another engine would change every
// synthetic corpus (and so the golden curves trained on them).
class Rng {
 public:
  explicit Rng(std::uint64_t seed) : state_(seed) {}
  std::uint64_t next() {
    std::uint64_t z = (state_ += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  }
  double uniform() { return static_cast<double>(next() >> 11) * (1.0 / 9007199254740992.0); }  // [0, 1)
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  int uniform_int(int lo, int hi) {  // inclusive
    return lo + static_cast<int>(uniform() * (hi - lo + 1));
  }

 private:
  std::uint64_t state_;
};

// One-pole low-pass with time constant tau (seconds) at rate `rate`.
std::vector<float> low_pass(const std::vector<float>& x, double tau, double rate) {
  std::vector<float> y(x.size());
  const double a = 1.0 - std::exp(-1.0 / (tau * rate));
  double s = 0.0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    s += (x[i] - s) * a;
    y[i] = static_cast<float>(s);
  }
  return y;
}

// Envelope follower: fast attack, slow release, like arm lifts that start with speech and sink
// back when it stops.
std::vector<float> follow(const std::vector<float>& x, double attack, double release, double rate) {
  std::vector<float> y(x.size());
  const double a_up = 1.0 - std::exp(-1.0 / (attack * rate));
  const double a_down = 1.0 - std::exp(-1.0 / (release * rate));
  double s = 0.0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    s += (x[i] - s) * (x[i] > s ? a_up : a_down);
    y[i] = static_cast<float>(s);
  }
  return y;
}

// Linear interpolation into a control-rate signal at time t (clamped to its ends).
float sample_at(const std::vector<float>& x, double rate, double t) {
  if (x.empty()) return 0.0f;
  double pos = t * rate;
  if (pos <= 0.0) return x.front();
  const std::size_t i = static_cast<std::size_t>(pos);
  if (i + 1 >= x.size()) return x.back();
  const double frac = pos - static_cast<double>(i);
  return static_cast<float>(x[i] + (x[i + 1] - x[i]) * frac);
}

// Audio-only state that the public drive does not need.
struct AudioPlan {
  std::vector<float> formant;       // first formant (Hz) of the current syllable
  std::vector<float> consonant;     // amplitude of the noise burst at syllable onsets
};

void plan_speech(const SyntheticCorpusOptions& o, Rng& rng, SyntheticDrive& drive, AudioPlan& plan) {
  const double rate = drive.control_rate;
  const std::size_t n = static_cast<std::size_t>(std::ceil(o.seconds * rate)) + 2;
  drive.envelope.assign(n, 0.0f);
  drive.f0.assign(n, 0.0f);
  drive.left_weight.assign(n, 0.0f);
  drive.right_weight.assign(n, 0.0f);
  drive.background.assign(n, static_cast<float>(kBackground));
  plan.formant.assign(n, 500.0f);
  plan.consonant.assign(n, 0.0f);
  drive.base_f0 = rng.uniform(100.0, 150.0);

  double t = rng.uniform(0.5, 1.0);  // every take starts (and ends) at rest
  float last_f0 = static_cast<float>(drive.base_f0);
  float last_left = 0.0f, last_right = 0.0f;
  std::size_t filled = 0;  // control samples before this index have their hold values set
  auto hold_until = [&](std::size_t end) {
    for (; filled < std::min(end, n); ++filled) {
      drive.f0[filled] = last_f0;
      drive.left_weight[filled] = last_left;
      drive.right_weight[filled] = last_right;
    }
  };
  while (t < o.seconds - 0.8) {
    const int syllables = rng.uniform_int(3, 14);
    const double utterance_f0 = drive.base_f0 * rng.uniform(0.92, 1.08);
    const double loudness = rng.uniform(0.6, 1.0);
    const double hand = rng.uniform();
    // Which arm gestures during this utterance: right, left or both.
    const float w_left = hand < 0.4 ? 0.25f : 1.0f;
    const float w_right = (hand >= 0.4 && hand < 0.7) ? 0.25f : 1.0f;
    const double utterance_start = t;
    double planned = 0.0;
    std::vector<double> durations;
    for (int s = 0; s < syllables; ++s) {
      const double d = rng.uniform(0.16, 0.28);  // ~4.5 syllables per second
      if (utterance_start + planned + d > o.seconds - 0.4) break;
      durations.push_back(d);
      planned += d;
    }
    if (durations.empty()) break;
    for (double d : durations) {
      const double amp = loudness * rng.uniform(0.45, 1.0);
      const double accent = rng.uniform(-0.05, 0.25);
      const double formant = rng.uniform(300.0, 850.0);
      const std::size_t i0 = static_cast<std::size_t>(t * rate);
      const std::size_t i1 = std::min(n, static_cast<std::size_t>((t + d) * rate));
      hold_until(i0);
      for (std::size_t i = i0; i < i1; ++i) {
        const double p = (static_cast<double>(i) / rate - t) / d;  // 0..1 through the syllable
        const double progress = (static_cast<double>(i) / rate - utterance_start) / planned;
        const double bump = std::sin(kPi * std::clamp(p, 0.0, 1.0));
        drive.envelope[i] = static_cast<float>(amp * bump * bump);
        // Declination over the utterance plus a pitch accent per syllable.
        drive.f0[i] = static_cast<float>(utterance_f0 * (1.0 - 0.12 * progress) * (1.0 + accent * bump));
        drive.left_weight[i] = w_left;
        drive.right_weight[i] = w_right;
        plan.formant[i] = static_cast<float>(formant);
        plan.consonant[i] = static_cast<float>(p < 0.12 ? 0.06 * amp * (1.0 - p / 0.12) : 0.0);
      }
      filled = std::max(filled, i1);
      last_f0 = drive.f0[i1 > 0 ? i1 - 1 : 0];
      last_left = w_left;
      last_right = w_right;
      t += d;
    }
    double pause = rng.uniform(0.3, 1.0);  // pause between utterances
    if (o.varied_pauses) {
      // Draws only with the option, so that the default corpus stays as it was.
      if (rng.uniform() < 0.25) pause = rng.uniform(2.0, 6.0);
      // Its background: digital silence or noise of 1e-5 .. 5e-3 peak (-100 .. -46 dBFS).
      const double level = rng.uniform() < 1.0 / 3.0 ? 0.0 : std::pow(10.0, rng.uniform(-5.0, std::log10(5e-3)));
      const std::size_t i0 = std::min(n, static_cast<std::size_t>(t * rate));
      const std::size_t i1 = std::min(n, static_cast<std::size_t>((t + pause) * rate));
      for (std::size_t i = i0; i < i1; ++i) drive.background[i] = static_cast<float>(level);
    }
    t += pause;
  }
  hold_until(n);
}

std::vector<float> render_audio(const SyntheticCorpusOptions& o, Rng& rng, const SyntheticDrive& drive,
                                const AudioPlan& plan) {
  constexpr int kHarmonics = 16;  // 16 x f0 <= ~3.6 kHz: below Nyquist, voice-like spectrum
  const std::size_t total = static_cast<std::size_t>(std::llround(o.seconds * o.sample_rate));
  std::vector<float> out(total);
  const double rate = drive.control_rate;
  const std::size_t samples_per_control = static_cast<std::size_t>(o.sample_rate / rate);
  double weights[kHarmonics + 1];
  double phase = 0.0;
  for (std::size_t start = 0; start < total; start += samples_per_control) {
    // Harmonic weights once per control step: 1/k roll-off plus a first-formant bump and a fixed
    // second formant, normalised so the voiced waveform peaks near 1.
    const double tc = static_cast<double>(start) / o.sample_rate;
    const double f0c = sample_at(drive.f0, rate, tc);
    const double f1 = sample_at(plan.formant, rate, tc);
    double sum = 0.0;
    for (int k = 1; k <= kHarmonics; ++k) {
      const double f = k * f0c;
      const double g = (1.0 / k) * (1.0 + 3.0 * std::exp(-std::pow((f - f1) / 150.0, 2)) +
                                    1.5 * std::exp(-std::pow((f - 1800.0) / 250.0, 2)));
      weights[k] = g;
      sum += g;
    }
    for (int k = 1; k <= kHarmonics; ++k) weights[k] /= sum;
    const std::size_t end = std::min(total, start + samples_per_control);
    for (std::size_t s = start; s < end; ++s) {
      const double t = static_cast<double>(s) / o.sample_rate;
      const double env = sample_at(drive.envelope, rate, t);
      const double f0 = sample_at(drive.f0, rate, t);
      phase += 2.0 * kPi * f0 / o.sample_rate;
      if (phase > 2.0 * kPi) phase -= 2.0 * kPi;
      // cos(k phase) by the Chebyshev recursion: one cosine per sample instead of 16.
      const double c1 = std::cos(phase);
      double prev = 1.0, cur = c1, voiced = weights[1] * c1;
      for (int k = 2; k <= kHarmonics; ++k) {
        const double next = 2.0 * c1 * cur - prev;
        prev = cur;
        cur = next;
        voiced += weights[k] * cur;
      }
      const double noise = rng.uniform(-1.0, 1.0);
      const double consonant = sample_at(plan.consonant, rate, t);
      // (The default corpus keeps its exact double constant.)
      const double background = o.varied_pauses ? sample_at(drive.background, rate, t) : kBackground;
      const double value = 0.6 * env * voiced + (consonant + background) * noise;
      out[s] = static_cast<float>(std::clamp(value, -1.0, 1.0));
    }
  }
  return out;
}

// Slow idle sway of one channel: two sinusoids with random frequency and phase.
struct Sway {
  double a1, f1, p1, a2, f2, p2;
  double at(double t) const {
    return a1 * std::sin(2 * kPi * f1 * t + p1) + a2 * std::sin(2 * kPi * f2 * t + p2);
  }
};

// What drives the gesture, at the control rate: arm activity rises with speech and sinks in
// pauses; beats follow the syllables; the pitch's deviation from the base f0 while voiced.
struct MotionDrives {
  std::vector<float> act_left, act_right, act_head, beat_left, beat_right, beat_head, pitch;
  // Each drive at time td (seconds of speech; 0 before the speech starts).
  struct At {
    double al, ar, ah, bl, br, bh, pd;
  };
  At at(double td, double rate) const {
    if (td < 0) return {0, 0, 0, 0, 0, 0, 0};
    return {sample_at(act_left, rate, td),  sample_at(act_right, rate, td),  sample_at(act_head, rate, td),
            sample_at(beat_left, rate, td), sample_at(beat_right, rate, td), sample_at(beat_head, rate, td),
            sample_at(pitch, rate, td)};
  }
};

MotionDrives motion_drives(const SyntheticDrive& drive) {
  const double rate = drive.control_rate;
  const auto weighted = [](const std::vector<float>& w, const std::vector<float>& env) {
    std::vector<float> x(env.size());
    for (std::size_t i = 0; i < env.size(); ++i) x[i] = env[i] * w[i];
    return x;
  };
  const std::vector<float> left_drive = weighted(drive.left_weight, drive.envelope);
  const std::vector<float> right_drive = weighted(drive.right_weight, drive.envelope);
  MotionDrives d;
  d.act_left = follow(left_drive, 0.10, 0.30, rate);
  d.act_right = follow(right_drive, 0.10, 0.30, rate);
  d.act_head = follow(drive.envelope, 0.10, 0.30, rate);
  d.beat_left = low_pass(left_drive, 0.04, rate);
  d.beat_right = low_pass(right_drive, 0.04, rate);
  d.beat_head = low_pass(drive.envelope, 0.04, rate);
  std::vector<float> pitch_raw(drive.envelope.size());
  for (std::size_t i = 0; i < pitch_raw.size(); ++i) {
    pitch_raw[i] = drive.envelope[i] > 0.05f
                       ? static_cast<float>((drive.f0[i] - drive.base_f0) / drive.base_f0)
                       : 0.0f;
  }
  d.pitch = low_pass(pitch_raw, 0.08, rate);
  return d;
}

// The idle sway of every channel (C), drawn from `rng`.
std::vector<Sway> random_sway(int channels, Rng& rng) {
  std::vector<Sway> sway(channels);
  for (int c = 0; c < channels; ++c) {
    const bool position = c < 3;
    const double amp = position ? 1.0 : 1.2;  // cm or degrees
    sway[c] = {amp * rng.uniform(0.5, 1.0), rng.uniform(0.05, 0.2), rng.uniform(0.0, 2 * kPi),
               amp * rng.uniform(0.2, 0.6), rng.uniform(0.2, 0.4), rng.uniform(0.0, 2 * kPi)};
  }
  sway[1].a1 *= 0.3;  // breathing-sized vertical motion
  sway[1].a2 *= 0.3;
  return sway;
}

motion::BvhMotion render_motion(const SyntheticCorpusOptions& o, Rng& rng, const SyntheticDrive& drive) {
  const double rate = drive.control_rate;
  const MotionDrives drives = motion_drives(drive);

  motion::BvhMotion m;
  m.skeleton = synthetic_skeleton();
  m.frame_time = 1.0 / o.motion_fps;
  const int frames = static_cast<int>(std::floor(o.seconds * o.motion_fps + 1e-9));
  const int channels = m.skeleton.num_channels();
  m.frames.setZero(frames, channels);

  const std::vector<Sway> sway = random_sway(channels, rng);
  std::vector<double> noise_state(channels, 0.0);
  const motion::Skeleton& sk = m.skeleton;
  auto col = [&](const char* joint, int axis_in_zxy) { return sk.joints[sk.find(joint)].first_channel + axis_in_zxy; };
  for (int f = 0; f < frames; ++f) {
    const double t = f / o.motion_fps;
    const auto [al, ar, ah, bl, br, bh, pd] = drives.at(t - o.lag_seconds, rate);  // the speech that drives this frame
    auto row = m.frames.row(f);
    for (int c = 0; c < channels; ++c) {
      noise_state[c] = 0.95 * noise_state[c] + 0.05 * rng.uniform(-1.0, 1.0) * 1.0;  // ~0.1 deg
      row(c) = sway[c].at(t) + noise_state[c];
    }
    row(1) += 95.0;  // standing hip height, cm
    const double lift = 35.0, beat = 18.0;
    row(col("Spine", 1)) += 2.0 * ah;
    row(col("Neck", 1)) += 3.0 * bh;
    row(col("Head", 1)) += 8.0 * bh - 2.0 * ah;
    row(col("Head", 0)) += 25.0 * pd * ah;
    row(col("LeftShoulder", 0)) += 5.0 * al;
    row(col("RightShoulder", 0)) -= 5.0 * ar;
    // Arms hang at the sides (+-75 deg about Z from the T-pose) and lift and swing forward with speech.
    row(col("LeftArm", 0)) += -75.0 + lift * al;
    row(col("LeftArm", 2)) -= 20.0 * al + 6.0 * bl;
    row(col("LeftArm", 1)) += 10.0 * pd * al;
    row(col("LeftForeArm", 2)) -= 15.0 + 35.0 * al + beat * bl;
    row(col("LeftHand", 0)) += 15.0 * bl;
    row(col("LeftHand", 1)) += 40.0 * pd * al;
    row(col("RightArm", 0)) += 75.0 - lift * ar;
    row(col("RightArm", 2)) += 20.0 * ar + 6.0 * br;
    row(col("RightArm", 1)) += 10.0 * pd * ar;
    row(col("RightForeArm", 2)) += 15.0 + 35.0 * ar + beat * br;
    row(col("RightHand", 0)) -= 15.0 * br;
    row(col("RightHand", 1)) += 40.0 * pd * ar;
  }
  // Round to what a BVH exporter would write (4 decimals), so values read back exactly as generated.
  m.frames = (m.frames.array() * 1e4).round() / 1e4;
  return m;
}

// WAV, 16-bit PCM, mono, written atomically like every other output.
void write_wav16(const std::string& path, const std::vector<float>& samples, int sample_rate) {
  // Plain scaling without libsndfile's float->int clipping heuristics: exact and deterministic.
  std::vector<std::int16_t> pcm(samples.size());
  for (std::size_t i = 0; i < samples.size(); ++i) {
    pcm[i] = static_cast<std::int16_t>(std::lround(std::clamp(samples[i], -1.0f, 1.0f) * 32767.0f));
  }
  audio::write_audio_pcm16(path, pcm, 1, sample_rate, audio::AudioEncoding::kWavPcm16);
}

}  // namespace

void SyntheticCorpusOptions::validate() const {
  auto require = [](bool ok, const std::string& message) {
    if (!ok) throw ConfigError("synthetic." + message);
  };
  require(!out_dir.empty(), "out_dir: an output folder is required");
  require(takes >= 1, "takes: expected at least 1, got " + std::to_string(takes));
  require(seconds >= 2.0 && seconds <= 24 * 3600.0,
          "seconds: expected 2 .. 86400 seconds per take, got " + std::to_string(seconds));
  require(sample_rate >= 8000 && sample_rate <= 192000,
          "sample_rate: expected 8000 .. 192000 Hz, got " + std::to_string(sample_rate));
  require(motion_fps >= 10.0 && motion_fps <= 240.0,
          "motion_fps: expected 10 .. 240, got " + std::to_string(motion_fps));
  require(lag_seconds >= 0.0 && lag_seconds <= 1.0,
          "lag_seconds: expected 0 .. 1 s, got " + std::to_string(lag_seconds));
  require(validation_takes >= 0 && (validation_takes == 0 || validation_takes < takes),
          "validation_takes: expected 0 .. takes-1 (" + std::to_string(takes - 1) + "), got " +
              std::to_string(validation_takes));
  require(!manifest_name.empty(), "manifest_name: must not be empty");
}

motion::Skeleton synthetic_skeleton() {
  motion::Skeleton s;
  using motion::Channel;
  auto add = [&](const std::string& name, const std::string& parent, double x, double y, double z) {
    motion::Joint j;
    j.name = name;
    j.parent = parent.empty() ? -1 : s.find(parent);
    j.offset = Eigen::Vector3d(x, y, z);
    j.channels = {Channel::kZrotation, Channel::kXrotation, Channel::kYrotation};
    if (parent.empty()) {  // the root also moves
      j.channels.insert(j.channels.begin(), {Channel::kXposition, Channel::kYposition, Channel::kZposition});
    }
    j.first_channel = s.num_channels();
    s.joints.push_back(j);
  };
  // Offsets in cm for an adult of about 1.75 m; the character faces +Z, its left is +X.
  add("Hips", "", 0, 0, 0);
  add("Spine", "Hips", 0, 9, 0);
  add("Spine1", "Spine", 0, 10, 0);
  add("Spine2", "Spine1", 0, 10, 0);
  add("Neck", "Spine2", 0, 17, 0);
  add("Head", "Neck", 0, 9, 1.5);
  s.joints.back().has_end_site = true;
  s.joints.back().end_site = Eigen::Vector3d(0, 18, 0);
  add("LeftShoulder", "Spine2", 3.5, 13, 0);
  add("LeftArm", "LeftShoulder", 14, 0, 0);
  add("LeftForeArm", "LeftArm", 28, 0, 0);
  add("LeftHand", "LeftForeArm", 25, 0, 0);
  s.joints.back().has_end_site = true;
  s.joints.back().end_site = Eigen::Vector3d(18, 0, 0);
  add("RightShoulder", "Spine2", -3.5, 13, 0);
  add("RightArm", "RightShoulder", -14, 0, 0);
  add("RightForeArm", "RightArm", -28, 0, 0);
  add("RightHand", "RightForeArm", -25, 0, 0);
  s.joints.back().has_end_site = true;
  s.joints.back().end_site = Eigen::Vector3d(-18, 0, 0);
  return s;
}

SyntheticTake synthesize_take(const SyntheticCorpusOptions& options, int take_index) {
  options.validate();
  // Independent streams per take and per purpose: changing the audio never changes the plan.
  const std::uint64_t base = options.seed * 0x100000001B3ull + static_cast<std::uint64_t>(take_index) * 7919u;
  Rng plan_rng(base ^ 0x5bd1e995ull), audio_rng(base ^ 0x27d4eb2full), motion_rng(base ^ 0x165667b1ull);
  SyntheticTake take;
  AudioPlan plan;
  plan_speech(options, plan_rng, take.drive, plan);
  take.audio = render_audio(options, audio_rng, take.drive, plan);
  take.motion = render_motion(options, motion_rng, take.drive);
  return take;
}

std::vector<std::string> write_synthetic_corpus(const SyntheticCorpusOptions& options) {
  options.validate();
  namespace fs = std::filesystem;
  std::error_code ec;
  fs::create_directories(options.out_dir, ec);
  if (ec) throw RuntimeFailure("'" + options.out_dir + "': cannot create folder: " + ec.message());
  std::vector<std::string> names;
  nlohmann::json takes = nlohmann::json::array();
  for (int i = 0; i < options.takes; ++i) {
    char name[32];
    std::snprintf(name, sizeof name, "take_%03d", i);
    const SyntheticTake take = synthesize_take(options, i);
    const std::string stem = (fs::path(options.out_dir) / name).string();
    write_wav16(stem + ".wav", take.audio, options.sample_rate);
    motion::write_bvh(stem + ".bvh", take.motion);
    names.push_back(name);
    const bool validation = i >= options.takes - options.validation_takes;
    takes.push_back({{"name", name},
                     {"audio", std::string(name) + ".wav"},
                     {"motion", std::string(name) + ".bvh"},
                     {"split", validation ? "validation" : "train"}});
  }
  nlohmann::json manifest = {
      {"format", "gesturegru-corpus"},
      {"version", 1},
      {"generator",
       {{"name", "make-synthetic-corpus"},
        {"seed", options.seed},
        {"seconds", options.seconds},
        {"sample_rate", options.sample_rate},
        {"motion_fps", options.motion_fps},
        {"lag_seconds", options.lag_seconds}}},
      {"takes", takes}};
  if (options.varied_pauses) manifest["generator"]["varied_pauses"] = true;
  write_file_atomically((fs::path(options.out_dir) / options.manifest_name).string(), manifest.dump(2) + "\n");
  return names;
}

}  // namespace gesturegru::corpus
