#include "gesturegru/corpus/cut.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <set>

#include "gesturegru/audio/audio_file.h"
#include "gesturegru/motion/bvh.h"
#include "gesturegru/util/atomic_file.h"
#include "gesturegru/util/error.h"
#include "gesturegru/util/text.h"

namespace gesturegru::corpus {

namespace fs = std::filesystem;

namespace {

std::string seconds_text(double s) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3f s", s);
  return buf;
}

// "<stem>_<digits>": a piece of `stem` written by an earlier cut.
bool is_piece_of(const std::string& name, const std::string& stem) {
  if (name.size() <= stem.size() + 1 || name.compare(0, stem.size(), stem) != 0 || name[stem.size()] != '_') return false;
  return std::all_of(name.begin() + static_cast<long>(stem.size()) + 1, name.end(), [](unsigned char c) { return std::isdigit(c); });
}

// Integer PCM of at most 16 bits in one channel: the mono float samples are exactly 16-bit values.
bool exact_in_pcm16(const audio::AudioInfo& info) {
  const std::string& f = info.format;
  return info.channels == 1 && (f.find(" 8 bit PCM") != std::string::npos || f.find(" 16 bit PCM") != std::string::npos);
}

// The takes listed in an existing manifest, minus earlier pieces of `stem`.
nlohmann::json existing_takes(const std::string& path, const std::string& stem, nlohmann::json* top) {
  *top = nlohmann::json::object();
  if (!fs::exists(path)) return nlohmann::json::array();
  const std::string label = "corpus manifest '" + path + "'";
  *top = read_json_file(path, "an object with a \"takes\" array", label);
  if (!top->is_object() || !top->contains("takes") || !(*top)["takes"].is_array()) {
    throw DataError(label + ": expected an object with a \"takes\" array (docs/corpus.md)");
  }
  if (top->contains("format") && (*top)["format"] != "gesturegru-corpus") {
    throw DataError(label + ", \"format\": expected \"gesturegru-corpus\", got " + (*top)["format"].dump());
  }
  nlohmann::json kept = nlohmann::json::array();
  const nlohmann::json& takes = (*top)["takes"];
  for (std::size_t i = 0; i < takes.size(); ++i) {
    const nlohmann::json& t = takes[i];
    const std::string where = label + ", takes[" + std::to_string(i) + "]";
    if (!t.is_object() || !t.contains("motion") || !t["motion"].is_string() || (t.contains("name") && !t["name"].is_string())) {
      throw DataError(where + ": expected an object with a \"motion\" string");
    }
    nlohmann::json entry = t;
    if (!entry.contains("name")) entry["name"] = fs::path(t["motion"].get<std::string>()).stem().string();
    if (!is_piece_of(entry["name"].get<std::string>(), stem)) kept.push_back(std::move(entry));
  }
  return kept;
}

}  // namespace

void CutOptions::validate() const {
  if (!(min_seconds > 0) || !std::isfinite(min_seconds)) {
    throw ConfigError("--min-seconds: must be positive, got " + std::to_string(min_seconds));
  }
  if (!(max_seconds >= min_seconds) || !std::isfinite(max_seconds)) {
    throw ConfigError("--max-seconds: must be at least --min-seconds (" + std::to_string(min_seconds) + "), got " +
                      std::to_string(max_seconds));
  }
  if (validation_takes < 0) throw ConfigError("--validation: must be 0 or more, got " + std::to_string(validation_takes));
  if (!(max_length_difference >= 0)) {
    throw ConfigError("corpus.max_length_difference: must be 0 or more, got " + std::to_string(max_length_difference));
  }
  if (manifest_name.empty()) throw ConfigError("manifest_name: must not be empty");
}

int piece_count(double seconds, const CutOptions& o, const std::string& take) {
  if (seconds < o.min_seconds) {
    throw DataError(take + ": lasts " + seconds_text(seconds) + ", shorter than --min-seconds " + seconds_text(o.min_seconds));
  }
  // Counts whose pieces fit [min, max] (the tolerance keeps exact fits, e.g. 40 s into 20 s pieces).
  const long lo = std::max(1L, static_cast<long>(std::ceil(seconds / o.max_seconds - 1e-9)));
  const long hi = static_cast<long>(std::floor(seconds / o.min_seconds + 1e-9));
  if (lo > hi) {
    throw DataError(take + ": " + seconds_text(seconds) + " cannot be cut into equal pieces of " +
                    seconds_text(o.min_seconds) + " to " + seconds_text(o.max_seconds) + " (" + std::to_string(hi) +
                    " pieces are too long, " + std::to_string(lo) + " too short); widen the range");
  }
  // The piece length s/n is monotonic in n: the best count is next to s / middle.
  const double middle = 0.5 * (o.min_seconds + o.max_seconds);
  long best = lo;
  for (long n : {static_cast<long>(std::floor(seconds / middle)), static_cast<long>(std::ceil(seconds / middle))}) {
    n = std::clamp(n, lo, hi);
    if (std::abs(seconds / n - middle) < std::abs(seconds / best - middle)) best = n;
  }
  return static_cast<int>(best);
}

CutResult cut_paired_take(const std::string& audio_path, const std::string& motion_path, const std::string& out_dir,
                          const CutOptions& options) {
  options.validate();
  const std::string take = "take '" + audio_path + "' + '" + motion_path + "'";
  if (lower_extension(motion_path) != ".bvh") {
    throw DataError(take + ": the motion must be a .bvh file (convert pose arrays with gesture-data pose2bvh)");
  }
  const audio::AudioInfo info = audio::probe_audio(audio_path);
  const audio::AudioClip clip = audio::read_audio(audio_path);
  const motion::BvhMotion motion = motion::read_bvh(motion_path);
  const double fps = motion.fps(), rate = clip.sample_rate;
  const long F = motion.num_frames(), S = static_cast<long>(clip.samples.size());
  const double audio_seconds = S / rate, motion_seconds = F / fps;
  if (std::abs(audio_seconds - motion_seconds) > options.max_length_difference) {
    throw DataError(take + ": the audio lasts " + seconds_text(audio_seconds) + " and the motion " +
                    seconds_text(motion_seconds) + ", more than corpus.max_length_difference (" +
                    seconds_text(options.max_length_difference) + ") apart: not the same take?");
  }
  // The shorter of the two is cut (as the corpus loader trims), in whole motion frames: audio that
  // ends within half a frame of a frame boundary counts as lasting to it (its last piece is then up
  // to half a frame shorter in sound than in motion).
  const long frames = std::min(F, static_cast<long>(std::llround(S * fps / rate)));
  CutResult result;
  result.source_seconds = frames / fps;
  const int n = piece_count(result.source_seconds, options, take);

  const std::string stem = fs::path(motion_path).stem().string();
  const int width = std::max<int>(2, static_cast<int>(std::to_string(n - 1).size()));
  auto sample_of = [&](long frame) { return std::min(S, static_cast<long>(std::llround(frame * rate / fps))); };
  for (int k = 0; k < n; ++k) {
    CutPiece p;
    std::string index = std::to_string(k);
    p.name = stem + "_" + std::string(width - index.size(), '0') + index;
    p.first_frame = std::llround(static_cast<double>(k) * frames / n);
    p.frames = std::llround(static_cast<double>(k + 1) * frames / n) - p.first_frame;
    p.first_sample = sample_of(p.first_frame);
    p.samples = sample_of(p.first_frame + p.frames) - p.first_sample;
    p.seconds = p.frames / fps;
    result.pieces.push_back(p);
  }

  std::error_code ec;
  fs::create_directories(out_dir, ec);
  if (!fs::is_directory(out_dir)) throw ConfigError("OUTDIR '" + out_dir + "': cannot create the folder: " + ec.message());
  const audio::AudioEncoding encoding =
      exact_in_pcm16(info) ? audio::AudioEncoding::kWavPcm16 : audio::AudioEncoding::kWavFloat32;
  nlohmann::json top;
  const std::string manifest_path = (fs::path(out_dir) / options.manifest_name).string();
  nlohmann::json takes = existing_takes(manifest_path, stem, &top);  // read before anything is written
  for (const CutPiece& p : result.pieces) {
    motion::BvhMotion piece;
    piece.skeleton = motion.skeleton;
    piece.frame_time = motion.frame_time;
    piece.frames = motion.frames.middleRows(p.first_frame, p.frames);
    motion::write_bvh((fs::path(out_dir) / (p.name + ".bvh")).string(), piece);
    const auto first = clip.samples.begin() + p.first_sample;
    audio::write_wav((fs::path(out_dir) / (p.name + ".wav")).string(), std::vector<float>(first, first + p.samples),
                     clip.sample_rate, encoding);
    takes.push_back({{"name", p.name}, {"audio", p.name + ".wav"}, {"motion", p.name + ".bvh"}});
  }

  std::sort(takes.begin(), takes.end(), [](const nlohmann::json& a, const nlohmann::json& b) { return a["name"] < b["name"]; });
  std::set<std::string> names;
  const int total = static_cast<int>(takes.size());
  result.validation = std::min(total, options.validation_takes);
  for (int i = 0; i < total; ++i) {
    const std::string name = takes[i]["name"];
    if (!names.insert(name).second) {
      throw DataError("corpus manifest '" + manifest_path + "': take '" + name + "' would be listed twice");
    }
    takes[i]["split"] = i >= total - result.validation ? "validation" : "train";
    result.manifest_takes.push_back(name);
  }
  top["format"] = "gesturegru-corpus";
  top["version"] = 1;
  top["takes"] = std::move(takes);
  write_file_atomically(manifest_path, top.dump(2) + "\n");
  return result;
}

}  // namespace gesturegru::corpus
