#include "gesturegru/corpus/corpus.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <ostream>
#include <set>

#include "gesturegru/audio/audio_file.h"
#include "gesturegru/corpus/cache.h"
#include "gesturegru/corpus/normalizer.h"
#include "gesturegru/util/atomic_file.h"
#include "gesturegru/util/error.h"
#include "gesturegru/util/text.h"

namespace gesturegru::corpus {

namespace fs = std::filesystem;

namespace {

const char* const kManifestName = "corpus.json";
const char* const kCacheFolderName = ".gesturegru-cache";

bool is_audio_extension(const std::string& ext) {
  return ext == ".wav" || ext == ".flac" || ext == ".ogg" || ext == ".aiff" || ext == ".aif";
}
bool is_motion_extension(const std::string& ext) { return ext == ".bvh" || ext == ".c3d"; }

// f(), with `prefix` before the message of a DataError it throws.
template <class F>
auto with_context(const std::string& prefix, F f) {
  try {
    return f();
  } catch (const DataError& e) {
    throw DataError(prefix + e.what());
  }
}

std::string join(const std::vector<std::string>& names) {
  std::string s;
  for (std::size_t i = 0; i < names.size(); ++i) s += (i ? ", " : "") + names[i];
  return s;
}

// Pairs the folder's sound and motion files by stem.
std::vector<TakeFiles> pair_folder(const CorpusOptions& options, std::ostream& log, std::vector<std::string>& warnings) {
  std::error_code ec;
  if (!fs::is_directory(options.folder, ec)) {
    throw DataError("corpus folder '" + options.folder + "' does not exist or is not a folder (corpus.folder)");
  }
  std::map<std::string, std::vector<fs::path>> audio, motion;
  std::vector<fs::path> files;
  for (const auto& entry : fs::directory_iterator(options.folder, ec)) {
    if (entry.is_regular_file()) files.push_back(entry.path());
  }
  if (ec) throw DataError("corpus folder '" + options.folder + "': cannot list: " + ec.message());
  std::sort(files.begin(), files.end());
  for (const fs::path& p : files) {
    const std::string ext = lower_extension(p.string());
    const std::string stem = p.stem().string();
    if (is_audio_extension(ext)) audio[stem].push_back(p);
    if (is_motion_extension(ext)) motion[stem].push_back(p);
  }
  std::set<std::string> stems;
  for (const auto& [s, _] : audio) stems.insert(s);
  for (const auto& [s, _] : motion) stems.insert(s);
  std::vector<TakeFiles> takes;
  for (const std::string& stem : stems) {
    auto a = audio.find(stem);
    auto m = motion.find(stem);
    auto require_one = [&](const auto& found, const auto& files, const char* kind) {
      if (found == files.end() || found->second.size() < 2) return;
      std::vector<std::string> names;
      for (const auto& p : found->second) names.push_back(p.filename().string());
      throw DataError("corpus folder '" + options.folder + "': take '" + stem + "' has several " + kind + " files (" +
                      join(names) + "); keep one or list the takes in a manifest");
    };
    require_one(a, audio, "sound");
    require_one(m, motion, "motion");
    if (m == motion.end()) {
      warn(log, &warnings,
           "'" + a->second[0].string() + "' has no motion file with the same stem (.bvh or .c3d): skipped");
      continue;
    }
    TakeFiles t;
    t.name = stem;
    t.motion_path = m->second[0].string();
    if (a != audio.end()) {
      if (options.audio) t.audio_path = a->second[0].string();
    } else if (options.audio) {
      warn(log, &warnings, "'" + t.motion_path + "' has no sound file with the same stem (.wav, .flac, ...): skipped" +
                              " (set corpus.audio=false to train on motion only)");
      continue;
    }
    takes.push_back(std::move(t));
  }
  return takes;
}

struct ManifestTake {
  TakeFiles files;
  std::string split;  // "", "train" or "validation"
};

std::vector<ManifestTake> read_manifest(const std::string& path, const CorpusOptions& options, std::ostream& log,
                                        std::vector<std::string>& warnings) {
  nlohmann::json j = read_json_file(path, "an object with a \"takes\" array", "corpus manifest '" + path + "'");
  auto bad = [&](const std::string& where, const std::string& what) {
    return DataError("corpus manifest '" + path + "', " + where + ": " + what);
  };
  if (!j.is_object()) throw bad("top level", "expected an object with a \"takes\" array");
  if (j.contains("format") && j["format"] != "gesturegru-corpus") {
    throw bad("\"format\"", "expected \"gesturegru-corpus\", got " + j["format"].dump());
  }
  if (j.contains("version") && j["version"] != 1) {
    throw bad("\"version\"", "expected 1, got " + j["version"].dump());
  }
  if (!j.contains("takes") || !j["takes"].is_array()) throw bad("\"takes\"", "expected an array of takes");
  const fs::path base = fs::path(path).parent_path();
  auto resolve = [&](const std::string& p) { return fs::path(p).is_absolute() ? p : (base / p).string(); };
  std::vector<ManifestTake> takes;
  std::set<std::string> seen;
  for (std::size_t i = 0; i < j["takes"].size(); ++i) {
    const nlohmann::json& t = j["takes"][i];
    const std::string where = "takes[" + std::to_string(i) + "]";
    if (!t.is_object()) throw bad(where, "expected an object");
    for (const auto& [key, value] : t.items()) {
      if (key != "name" && key != "audio" && key != "motion" && key != "split") {
        throw bad(where + "." + key, "unknown key (expected name, audio, motion, split)");
      }
      if (!value.is_string()) throw bad(where + "." + key, "expected a string, got " + value.dump());
    }
    if (!t.contains("motion")) throw bad(where, "missing \"motion\" (path of the .bvh or .c3d file)");
    ManifestTake m;
    m.files.motion_path = resolve(t["motion"].get<std::string>());
    m.files.name = t.contains("name") ? t["name"].get<std::string>() : fs::path(m.files.motion_path).stem().string();
    if (m.files.name.empty()) throw bad(where + ".name", "must not be empty");
    if (!seen.insert(m.files.name).second) throw bad(where + ".name", "take '" + m.files.name + "' listed twice");
    if (t.contains("split")) {
      m.split = t["split"].get<std::string>();
      if (m.split != "train" && m.split != "validation") {
        throw bad(where + ".split", "expected \"train\" or \"validation\", got \"" + m.split + "\"");
      }
    }
    if (!fs::is_regular_file(m.files.motion_path)) {
      throw bad(where + ".motion", "take '" + m.files.name + "': file '" + m.files.motion_path + "' does not exist");
    }
    if (t.contains("audio") && options.audio) {
      m.files.audio_path = resolve(t["audio"].get<std::string>());
      if (!fs::is_regular_file(m.files.audio_path)) {
        throw bad(where + ".audio", "take '" + m.files.name + "': file '" + m.files.audio_path + "' does not exist");
      }
    } else if (options.audio) {
      warn(log, &warnings, "corpus manifest '" + path + "', " + where + ": take '" + m.files.name +
                              "' has no \"audio\": skipped (set corpus.audio=false to train on motion only)");
      continue;
    }
    takes.push_back(std::move(m));
  }
  std::sort(takes.begin(), takes.end(),
            [](const ManifestTake& a, const ManifestTake& b) { return a.files.name < b.files.name; });
  return takes;
}

// The corpus folder for defaults (cache): corpus.folder, else the manifest's folder.
std::string base_folder(const CorpusOptions& options, const std::string& manifest_path) {
  if (!options.folder.empty()) return options.folder;
  const fs::path parent = fs::path(manifest_path).parent_path();
  return parent.empty() ? "." : parent.string();
}

}  // namespace

void CorpusOptions::register_options(util::OptionRegistry<CorpusOptions>& r) {
  using util::at_least;
  using util::between;
  using C = CorpusOptions;
  r.field("folder", &C::folder, "folder holding the takes (WAV + BVH/C3D per take)");
  r.field("manifest", &C::manifest,
          "JSON manifest of the takes (empty: <folder>/corpus.json if present, else pair by file stem)");
  r.field("validation_takes", &C::validation_takes,
          "held-out take names (empty: manifest split, else the last num_validation_takes)");
  r.field("num_validation_takes", &C::num_validation_takes, "takes held out by the default split (paper: 2)",
          at_least(0));
  r.field("fps", &C::fps, "model frame rate; motion is resampled to it (paper: 50)", between(1, 1000));
  r.field("audio", &C::audio, "load audio (false for motion pretraining)");
  r.field("cache", &C::cache, "reuse features cached by earlier runs");
  r.field("cache_dir", &C::cache_dir, "feature cache folder (empty: <folder>/.gesturegru-cache)");
  r.field("max_length_difference", &C::max_length_difference, "seconds audio and motion may differ before a warning",
          at_least(0));
}

void CorpusOptions::validate() const {
  util::check_options(*this);
  if (folder.empty() && manifest.empty()) {
    throw ConfigError("corpus.folder: a corpus folder (or corpus.manifest) is required");
  }
  std::set<std::string> names;
  for (const auto& n : validation_takes) {
    if (n.empty()) throw ConfigError("corpus.validation_takes: empty take name");
    if (!names.insert(n).second) throw ConfigError("corpus.validation_takes: take '" + n + "' listed twice");
  }
}

CorpusListing list_corpus(const CorpusOptions& options, std::ostream& log) {
  options.validate();
  CorpusListing listing;
  std::string manifest = options.manifest;
  if (manifest.empty() && !options.folder.empty() && fs::is_regular_file(fs::path(options.folder) / kManifestName)) {
    manifest = (fs::path(options.folder) / kManifestName).string();
  }
  std::vector<std::string> manifest_splits;
  if (!manifest.empty()) {
    listing.manifest_path = manifest;
    for (auto& m : read_manifest(manifest, options, log, listing.warnings)) {
      listing.takes.push_back(std::move(m.files));
      manifest_splits.push_back(m.split);
    }
  } else {
    listing.takes = pair_folder(options, log, listing.warnings);
  }
  if (listing.takes.empty()) {
    const std::string where = manifest.empty() ? "corpus folder '" + options.folder + "'" : "corpus manifest '" + manifest + "'";
    throw DataError(where + ": no takes found (" +
                    (options.audio ? std::string("expected pairs such as take.wav + take.bvh or take.c3d")
                                   : std::string("expected .bvh or .c3d files")) +
                    ")");
  }
  std::vector<std::string> names;
  for (const auto& t : listing.takes) names.push_back(t.name);

  // The split: explicit names, else the manifest's, else the last N in sorted order (the paper's).
  const int n = static_cast<int>(listing.takes.size());
  const bool manifest_has_split =
      std::any_of(manifest_splits.begin(), manifest_splits.end(), [](const std::string& s) { return !s.empty(); });
  if (!options.validation_takes.empty()) {
    for (const auto& v : options.validation_takes) {
      auto it = std::find(names.begin(), names.end(), v);
      if (it == names.end()) {
        throw ConfigError("corpus.validation_takes: no take named '" + v + "' in the corpus (takes: " + join(names) + ")");
      }
      listing.takes[static_cast<std::size_t>(it - names.begin())].validation = true;
    }
  } else if (manifest_has_split) {
    for (int i = 0; i < n; ++i) listing.takes[i].validation = manifest_splits[i] == "validation";
  } else {
    if (options.num_validation_takes >= n) {
      throw ConfigError("corpus.num_validation_takes: " + std::to_string(options.num_validation_takes) +
                        " validation takes leave no training take in a corpus of " + std::to_string(n) +
                        " (set it lower or name corpus.validation_takes)");
    }
    for (int i = n - options.num_validation_takes; i < n; ++i) listing.takes[i].validation = true;
  }
  if (std::all_of(listing.takes.begin(), listing.takes.end(), [](const TakeFiles& t) { return t.validation; })) {
    throw ConfigError(std::string(options.validation_takes.empty() ? "corpus manifest split" : "corpus.validation_takes") +
                      ": every take is a validation take; at least one must remain for training");
  }
  return listing;
}

int reconcile_lengths(const std::string& take, audio::FeatureMatrix& audio, motion::FrameMatrix& motion, double fps,
                      double max_difference_seconds, std::ostream& log, std::vector<std::string>* warnings) {
  if (audio.rows() == 0) throw DataError("take '" + take + "': the audio gives no feature frames (empty sound file?)");
  if (motion.rows() == 0) throw DataError("take '" + take + "': the motion file gives no frames");
  const long common = std::min(audio.rows(), motion.rows());
  const double difference = std::abs(static_cast<double>(audio.rows() - motion.rows())) / fps;
  if (difference > max_difference_seconds) {
    char buf[320];
    std::snprintf(buf, sizeof buf,
                  "take '%s': audio is %.2f s and motion %.2f s long (differ by %.2f s > %.2f s, "
                  "corpus.max_length_difference); both trimmed to %.2f s",
                  take.c_str(), audio.rows() / fps, motion.rows() / fps, difference, max_difference_seconds,
                  common / fps);
    warn(log, warnings, buf);
  }
  if (audio.rows() > common) audio.conservativeResize(common, audio.cols());
  if (motion.rows() > common) motion.conservativeResize(common, motion.cols());
  return static_cast<int>(common);
}

void check_finite(const float* data, long rows, long cols, const std::string& take, const std::string& what,
                  const std::vector<std::string>& columns) {
  for (long r = 0; r < rows; ++r) {
    for (long c = 0; c < cols; ++c) {
      const float v = data[r * cols + c];
      if (std::isfinite(v)) continue;
      std::string column = "column " + std::to_string(c);
      if (static_cast<std::size_t>(c) < columns.size()) column += " (" + columns[static_cast<std::size_t>(c)] + ")";
      throw DataError("take '" + take + "': " + what + " frame " + std::to_string(r) + ", " + column + " is " +
                      (std::isnan(v) ? "NaN" : "infinite") + " (expected finite values)");
    }
  }
}

struct CorpusLoader {
  static Corpus load(const CorpusOptions& options, const audio::LogMelOptions& audio_options,
                     std::shared_ptr<const motion::MotionRepresentation> representation,
                     const motion::RepresentationOptions* representation_options, std::ostream& log) {
    Corpus corpus;
    corpus.options_ = options;
    corpus.audio_options_ = audio_options;
    CorpusListing listing = list_corpus(options, log);
    corpus.warnings_ = listing.warnings;
    if (options.audio) {
      audio_options.validate();
      if (std::abs(audio_options.fps - options.fps) > 1e-9) {
        throw ConfigError("audio.fps (" + std::to_string(audio_options.fps) + ") must equal corpus.fps (" +
                          std::to_string(options.fps) + "): feature frames and motion frames are paired one to one");
      }
    }
    if (!representation) {
      const auto first = std::find_if(listing.takes.begin(), listing.takes.end(),
                                      [](const TakeFiles& t) { return !t.validation; });
      representation = with_context("take '" + first->name + "' (reference skeleton of the corpus): ", [&] {
        return motion::create_representation(first->motion_path, *representation_options);
      });
    }
    corpus.representation_ = representation;

    const std::string folder = base_folder(options, listing.manifest_path);
    TakeLoader loader{corpus,
                      *representation,
                      FeatureCache(options.cache_dir.empty() ? (fs::path(folder) / kCacheFolderName).string()
                                                             : options.cache_dir,
                                   options.cache),
                      {{"kind", "motion"}, {"fps", options.fps}, {"representation", representation->to_json()}},
                      {{"kind", "audio"}, {"logmel", audio_options.to_json()}},
                      representation->column_names(),
                      corpus.audio_columns(),
                      {},
                      log};
    for (const TakeFiles& files : listing.takes) {
      Take take;
      take.name = files.name;
      take.validation = files.validation;
      take.audio_path = files.audio_path;
      take.motion_path = files.motion_path;
      loader.load_motion(files, take);
      if (options.audio) loader.load_audio(files, take);
      corpus.takes_.push_back(std::move(take));
    }
    return corpus;
  }

 private:
  // What every take is loaded with: the feature cache and its keys' configurations, the column
  // names errors give, one log-mel extractor per sample rate (building it plans the FFT).
  struct TakeLoader {
    Corpus& corpus;
    const motion::MotionRepresentation& representation;
    const FeatureCache cache;
    const nlohmann::json motion_config, audio_config;
    const std::vector<std::string> motion_columns, audio_columns;
    std::map<int, std::unique_ptr<audio::LogMelExtractor>> extractors;
    std::ostream& log;

    void load_motion(const TakeFiles& files, Take& take) {
      const CorpusOptions& options = corpus.options_;
      const std::string motion_key = FeatureCache::key(file_content_hash(files.motion_path), motion_config);
      if (cache.lookup(files.name, "motion", motion_key, representation.dim(), take.motion, log, &corpus.warnings_)) {
        ++corpus.stats_.motion_cached;
      } else {
        take.motion = with_context("take '" + files.name + "': ",
                                   [&] { return representation.load(files.motion_path, options.fps); });
        check_finite(take.motion.data(), take.motion.rows(), take.motion.cols(), files.name,
                     "motion ('" + files.motion_path + "' at " + std::to_string(options.fps) + " fps)", motion_columns);
        if (take.motion.rows() == 0) throw DataError("take '" + files.name + "': the motion file gives no frames");
        cache.store(files.name, "motion", motion_key, take.motion, log, &corpus.warnings_);
        ++corpus.stats_.motion_computed;
      }
      check_finite(take.motion.data(), take.motion.rows(), take.motion.cols(), files.name, "motion", motion_columns);
    }

    // The log-mel features, then audio and motion reconciled to one length.
    void load_audio(const TakeFiles& files, Take& take) {
      const CorpusOptions& options = corpus.options_;
      const audio::LogMelOptions& audio_options = corpus.audio_options_;
      const std::string audio_key = FeatureCache::key(file_content_hash(files.audio_path), audio_config);
      if (cache.lookup(files.name, "logmel", audio_key, audio_options.num_bands, take.audio, log, &corpus.warnings_)) {
        ++corpus.stats_.audio_cached;
      } else {
        const audio::AudioClip clip =
            with_context("take '" + files.name + "': ", [&] { return audio::read_audio(files.audio_path); });
        auto& extractor = extractors[clip.sample_rate];
        if (!extractor) extractor = std::make_unique<audio::LogMelExtractor>(audio_options, clip.sample_rate);
        take.audio = with_context("take '" + files.name + "' ('" + files.audio_path + "'): ",
                                  [&] { return extractor->compute(clip.samples); });
        check_finite(take.audio.data(), take.audio.rows(), take.audio.cols(), files.name,
                     "log-mel audio ('" + files.audio_path + "')", audio_columns);
        if (take.audio.rows() > 0) cache.store(files.name, "logmel", audio_key, take.audio, log, &corpus.warnings_);
        ++corpus.stats_.audio_computed;
      }
      check_finite(take.audio.data(), take.audio.rows(), take.audio.cols(), files.name, "log-mel audio",
                   audio_columns);
      const long before_audio = take.audio.rows(), before_motion = take.motion.rows();
      reconcile_lengths(files.name, take.audio, take.motion, options.fps, options.max_length_difference, log,
                        &corpus.warnings_);
      if (before_audio != before_motion) ++corpus.stats_.trimmed;
    }
  };
};

Corpus Corpus::load(const CorpusOptions& options, const audio::LogMelOptions& audio_options,
                    const motion::RepresentationOptions& representation_options, std::ostream& log) {
  return CorpusLoader::load(options, audio_options, nullptr, &representation_options, log);
}

Corpus Corpus::load(const CorpusOptions& options, const audio::LogMelOptions& audio_options,
                    std::shared_ptr<const motion::MotionRepresentation> representation, std::ostream& log) {
  if (!representation) throw ConfigError("Corpus::load: no motion representation given");
  return CorpusLoader::load(options, audio_options, std::move(representation), nullptr, log);
}

namespace {
std::vector<const Take*> takes_of_split(const std::vector<Take>& takes, bool validation) {
  std::vector<const Take*> out;
  for (const auto& t : takes) {
    if (t.validation == validation) out.push_back(&t);
  }
  return out;
}
}  // namespace

std::vector<const Take*> Corpus::training_takes() const { return takes_of_split(takes_, false); }
std::vector<const Take*> Corpus::validation_takes() const { return takes_of_split(takes_, true); }

std::vector<std::string> Corpus::audio_columns() const {
  std::vector<std::string> names;
  char buf[16];
  for (int b = 0; b < audio_dim(); ++b) {
    std::snprintf(buf, sizeof buf, "mel_%02d", b);
    names.push_back(buf);
  }
  return names;
}

Normalizer fit_motion_normalizer(const Corpus& corpus, double min_std) {
  std::vector<const Normalizer::Matrix*> parts;
  for (const Take* t : corpus.training_takes()) parts.push_back(&t->motion);
  return Normalizer::fit(parts, min_std);
}

Normalizer fit_audio_normalizer(const Corpus& corpus, double min_std) {
  if (!corpus.has_audio()) throw ConfigError("corpus.audio is false: the corpus has no audio features to normalise");
  std::vector<const Normalizer::Matrix*> parts;
  for (const Take* t : corpus.training_takes()) parts.push_back(&t->audio);
  return Normalizer::fit(parts, min_std);
}

}  // namespace gesturegru::corpus
