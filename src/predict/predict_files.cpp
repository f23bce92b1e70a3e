// The batch layer of predict: inputs to files, the per-file loop of Predictor::run with its
// warnings and progress lines, the realism report, and predict_files (the executable's work).
#include "gesturegru/predict/predictor.h"

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <iomanip>
#include <map>
#include <ostream>
#include <set>
#include <sstream>

#include "gesturegru/audio/audio_file.h"
#include "gesturegru/metrics/keys.h"
#include "gesturegru/parallel/distributed.h"
#include "gesturegru/util/atomic_file.h"
#include "gesturegru/util/error.h"
#include "gesturegru/util/text.h"

namespace gesturegru::predict {

namespace fs = std::filesystem;

namespace {

bool is_sound_file(const fs::path& path) {
  static const std::set<std::string> extensions = {".wav", ".flac", ".ogg", ".oga", ".aif",
                                                   ".aiff", ".au", ".caf", ".w64"};
  return extensions.count(lower_extension(path.string())) > 0;
}

// Duration in ms from the sound file's header, by which files are grouped into batches (and
// shard_inputs cuts the same groups); throws as audio::probe_audio.
long long header_milliseconds(const std::string& file) {
  const audio::AudioInfo info = audio::probe_audio(file);
  return info.sample_rate > 0 ? info.frames * 1000 / info.sample_rate : 0;
}

// Output names, first come first served: for each file, the earlier file whose output name
// (name_of(file)) it shares, or nullptr when it claims its own. A second input with the same stem
// is refused rather than silently overwriting the first one's output.
template <class NameOf>
std::vector<const std::string*> claim_output_names(const std::vector<std::string>& files, NameOf name_of) {
  std::map<std::string, const std::string*> claimed;
  std::vector<const std::string*> claimed_by;
  for (const std::string& file : files) {
    const auto [it, fresh] = claimed.emplace(name_of(file), &file);
    claimed_by.push_back(fresh ? nullptr : it->second);
  }
  return claimed_by;
}

std::string stem_of(const std::string& file) { return fs::path(file).stem().string(); }

// Longest first; equal lengths keep their input order.
template <class V>
void sort_longest_first(std::vector<std::pair<long long, V>>& by_length) {
  std::stable_sort(by_length.begin(), by_length.end(), [](const auto& a, const auto& b) { return a.first > b.first; });
}

// Inputs to files: a file is taken as it is, a folder gives its sound files (is_sound_file; not
// recursive) in sorted order. Missing paths and folders without them go to `problems` (a message each).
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

}  // namespace

int PredictReport::succeeded() const {
  return static_cast<int>(std::count_if(files.begin(), files.end(), [](const PredictedFile& f) { return f.ok; }));
}
int PredictReport::failed() const { return static_cast<int>(files.size()) - succeeded(); }

InputShare shard_inputs(const std::vector<std::string>& inputs, const std::string& spec, int batch_rows,
                        std::ostream& log) {
  InputShare share{inputs, "", 0};
  int index = 0, count = 1;
  if (!spec.empty()) {
    const std::size_t slash = spec.find('/');
    std::size_t used_i = 0, used_n = 0;
    try {
      if (slash == std::string::npos) throw std::invalid_argument(spec);
      index = std::stoi(spec.substr(0, slash), &used_i);
      count = std::stoi(spec.substr(slash + 1), &used_n);
    } catch (const std::exception&) {
      used_i = std::string::npos;  // "/" must not pass as the default 0/1
    }
    if (slash == std::string::npos || used_i != slash || used_n != spec.size() - slash - 1 || count < 1 ||
        index < 0 || index >= count) {
      throw ConfigError("shard '" + spec + "': expected i/n with 0 <= i < n (e.g. 0/4)");
    }
  } else if (!parallel::launcher_rank(index, count)) {
    return share;
  }
  if (count == 1) return share;
  share.label = "shard " + std::to_string(index) + "/" + std::to_string(count);
  std::vector<std::string> problems;
  const std::vector<std::string> files = expand_inputs(inputs, problems);
  const std::vector<const std::string*> claimed_by = claim_output_names(files, stem_of);
  std::vector<std::pair<long long, std::string>> by_length;  // duration in ms, as the predictor groups
  for (std::size_t i = 0; i < files.size(); ++i) {
    const std::string& file = files[i];
    if (claimed_by[i]) {
      problems.push_back("'" + file + "': its output (stem '" + stem_of(file) + "') is already written for '" +
                         *claimed_by[i] + "'");
      continue;
    }
    try {
      by_length.push_back({header_milliseconds(file), file});
    } catch (const std::exception& e) {
      problems.push_back("'" + file + "': " + e.what());
    }
  }
  if (index == 0) {
    for (const auto& p : problems) log << "warning: skipping " << p << "\n";
    share.skipped = static_cast<int>(problems.size());
  }
  sort_longest_first(by_length);
  const std::size_t rows = static_cast<std::size_t>(batch_rows);
  const std::size_t groups = (by_length.size() + rows - 1) / rows;
  const parallel::Share groups_of_share = parallel::share_of(groups, index, count);
  share.inputs.clear();
  for (std::size_t i = groups_of_share.begin * rows; i < std::min(by_length.size(), groups_of_share.end * rows); ++i) {
    share.inputs.push_back(by_length[i].second);
  }
  return share;
}

std::vector<std::pair<long long, std::size_t>> Predictor::plan_outputs(const std::vector<std::string>& inputs,
                                                                        const std::string& out_dir,
                                                                        PredictReport& report, std::ostream& log) const {
  std::vector<std::string> problems;
  const std::vector<std::string> files = expand_inputs(inputs, problems);
  for (const std::string& p : problems) {
    report.files.emplace_back().error = p;
    log << "warning: skipping " << p << "\n";
  }
  std::error_code ec;
  fs::create_directories(out_dir, ec);
  if (ec || !fs::is_directory(out_dir)) {
    throw ConfigError("--out-dir '" + out_dir + "': cannot create the folder" + (ec ? ": " + ec.message() : ""));
  }

  auto output_of = [&](const std::string& file) {
    return (fs::path(out_dir) / (stem_of(file) + "." + options_.format)).string();
  };
  const std::vector<const std::string*> claimed_by = claim_output_names(files, output_of);
  std::vector<std::size_t> pending;
  for (std::size_t i = 0; i < files.size(); ++i) {
    PredictedFile& entry = report.files.emplace_back();
    entry.input = files[i];
    const std::string output = output_of(files[i]);
    if (claimed_by[i]) {
      entry.error = "'" + files[i] + "': its output '" + output + "' is already written for '" + *claimed_by[i] + "'";
      log << "warning: skipping " << entry.error << "\n";
    } else {
      entry.output = output;
      pending.push_back(report.files.size() - 1);
    }
  }

  // Groups of similar length (by the header's frame count) so that batch rows finish together.
  std::vector<std::pair<long long, std::size_t>> by_length;
  for (std::size_t index : pending) {
    PredictedFile& entry = report.files[index];
    try {
      by_length.push_back({header_milliseconds(entry.input), index});
    } catch (const std::exception& e) {
      entry.error = e.what();
      entry.output.clear();
      log << "warning: skipping '" << entry.input << "': " << entry.error << "\n";
    }
  }
  sort_longest_first(by_length);
  return by_length;
}

void Predictor::predict_group(PredictReport& report, const std::vector<std::size_t>& members, std::ostream& log,
                              bool quiet) {
  using Clock = std::chrono::steady_clock;
  const auto group_start = Clock::now();
  // The group's features (or why they could not be had); reading and feature extraction are
  // independent per file. Group member g is report.files[members[g]].
  std::vector<audio::FeatureMatrix> group(members.size());
  std::vector<std::string> errors(group.size());
#pragma omp parallel for schedule(dynamic) num_threads(threads())
  for (long g = 0; g < static_cast<long>(group.size()); ++g) {
    const auto i = static_cast<std::size_t>(g);
    try {
      group[i] = features(audio::read_audio(report.files[members[i]].input));
      if (group[i].rows() == 0) throw DataError("no audio frames (shorter than one 20 ms frame)");
    } catch (const std::exception& e) {
      errors[i] = e.what();
    }
  }
  std::vector<const audio::FeatureMatrix*> batch;
  std::vector<std::string> names;
  std::vector<std::size_t> batch_entries;
  for (std::size_t g = 0; g < group.size(); ++g) {
    PredictedFile& entry = report.files[members[g]];
    if (!errors[g].empty()) {
      entry.error = errors[g];
      entry.output.clear();
      log << "warning: skipping '" << entry.input << "': " << entry.error << "\n";
      continue;
    }
    batch.push_back(&group[g]);
    names.push_back(entry.input);
    batch_entries.push_back(members[g]);
  }
  if (batch.empty()) return;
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

PredictReport Predictor::run(const std::vector<std::string>& inputs, const std::string& out_dir, std::ostream& log,
                             bool quiet) {
  if (!config::is_motion_file_format(options_.format)) {
    throw ConfigError("config key 'predict.format' is '" + options_.format +
                      "': a format for a motion stream (predict --stream); files are " +
                      config::format_list(config::motion_file_formats()));
  }
  PredictReport report;
  const std::vector<std::pair<long long, std::size_t>> by_length = plan_outputs(inputs, out_dir, report, log);
  for (std::size_t start = 0; start < by_length.size(); start += static_cast<std::size_t>(batch_)) {
    const std::size_t end = std::min(by_length.size(), start + static_cast<std::size_t>(batch_));
    std::vector<std::size_t> members;
    for (std::size_t g = start; g < end; ++g) members.push_back(by_length[g].second);
    predict_group(report, members, log, quiet);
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
    const metrics::PoseRange* range = model_.pose_range ? &*model_.pose_range : nullptr;
    const metrics::MotionTrace trace = metrics::trace_motion(frames, *model_.representation, model_fps(), range, realism_);
    const Eigen::VectorXd energy = metrics::speech_energy(features);
    entry.realism = metrics::realism_json(metrics::measure_realism(trace, realism_, &energy), realism_);
    for (const char* key : {"speed_ratio", "speed_hellinger", "envelope_correlation"}) entry.realism.erase(key);  // need the truth
  } catch (const std::exception& e) {
    entry.realism = nullptr;
    entry.realism_error = e.what();
    log << "warning: no realism numbers for '" << entry.input << "': " << entry.realism_error << "\n";
    return;
  }
  entry.input_features = input_features_json(features, model_.audio_normalizer, model_.config.audio.power);
  if (quiet) return;
  if (!entry.input_features.is_null()) {
    const nlohmann::json& in = entry.input_features;
    std::ostringstream line;
    line << std::setprecision(3) << "predict: input " << entry.input << ": "
         << 100 * in["frames_outside_range"].get<double>() << " % of frames outside the training features, level "
         << in["level_difference_db"].get<double>() << " dB against the corpus";
    log << line.str() << "\n";
  }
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

nlohmann::json input_features_json(const audio::FeatureMatrix& features, const corpus::Normalizer& audio_norm,
                                   double power) {
  if (!audio_norm.has_range() || features.rows() == 0 || features.cols() != audio_norm.full_dim()) return nullptr;
  const Eigen::VectorXd& low = audio_norm.minimum();
  const Eigen::VectorXd& high = audio_norm.maximum();
  long long frames_outside = 0, values_outside = 0;
  double difference = 0;
  for (Eigen::Index f = 0; f < features.rows(); ++f) {
    bool outside = false;
    for (Eigen::Index b = 0; b < features.cols(); ++b) {
      const double v = features(f, b);
      const bool out = v < low(b) || v > high(b);
      values_outside += out;
      outside = outside || out;
      difference += v - audio_norm.mean()(b);
    }
    frames_outside += outside;
  }
  const double values = static_cast<double>(features.size());
  return {{"frames_outside_range", static_cast<double>(frames_outside) / static_cast<double>(features.rows())},
          {"bands_outside_range", static_cast<double>(values_outside) / values},
          {"level_difference_db", 20.0 / power * std::log10(std::exp(1.0)) * difference / values}};
}

nlohmann::json predict_report_json(const PredictReport& report, const model::TrainedModel& model,
                                   const metrics::RealismOptions& realism) {
  nlohmann::json files = nlohmann::json::array();
  for (const PredictedFile& f : report.files) {
    files.push_back({{"input", f.input},
                     {"output", f.output},
                     {"ok", f.ok},
                     {"error", f.error.empty() ? nlohmann::json(nullptr) : nlohmann::json(f.error)},
                     {"realism", f.realism},
                     {"input_features", f.input_features},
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
           {{metrics::key::kRangeMargin, realism.range_margin},
            {metrics::key::kSegmentSeconds, realism.segment_seconds},
            {metrics::key::kMaxLagSeconds, realism.max_lag_seconds}}},
          {"files", files}};
}

PredictReport predict_files(const config::Config& config, const std::string& model, const std::string& out_dir,
                            const std::vector<std::string>& inputs, std::ostream& log) {
  Predictor predictor(model::load_trained_model(model), config.predict, config.realism, config.numerics,
                      config.train.threads);
  return predictor.run(inputs, out_dir, log, config.train.quiet);
}

}  // namespace gesturegru::predict
