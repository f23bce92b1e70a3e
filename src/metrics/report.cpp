#include "gesturegru/metrics/report.h"

#include <algorithm>
#include <iomanip>
#include <sstream>

#include "gesturegru/metrics/statistics.h"

namespace gesturegru::metrics {

using nlohmann::json;

std::string format_number(const json& value, int precision) {
  if (!value.is_number()) return "–";
  std::ostringstream s;
  s << std::setprecision(precision) << value.get<double>();
  return s.str();
}

const json& at_path(const json& j, std::initializer_list<const char*> keys) {
  static const json null_value;
  const json* cur = &j;
  for (const char* k : keys) {
    if (!cur->is_object() || !cur->contains(k)) return null_value;
    cur = &(*cur)[k];
  }
  return *cur;
}

namespace {

std::string percent(const json& rate) {
  if (!rate.is_number()) return "–";
  std::ostringstream s;
  s << std::fixed << std::setprecision(1) << 100.0 * rate.get<double>() << " %";
  return s.str();
}

std::string worst_segment_text(const json& r) {
  const json& w = at_path(r, {"worst_segment"});
  if (!w.is_object()) return "–";
  std::ostringstream s;
  s << percent(w.at("in_range_rate")) << " (";
  if (w.contains("take")) s << w.at("take").get<std::string>() << " ";
  s << "from " << format_number(w.at("start_seconds"), 3) << " s)";
  return s.str();
}

// The realism and speech-dependence tables of one report ("" when the report has none).
std::string realism_markdown(const json& report) {
  const json& r = at_path(report, {"realism"});
  if (!r.is_object()) return "";
  if (!r.at("skipped").is_null()) return "\nWhole-take realism skipped: " + r.at("skipped").get<std::string>() + "\n";
  std::ostringstream md;
  const json& o = r.at("options");
  md << "\n## Whole-take realism (root-relative joint positions)\n\n";
  if (!r.at("note").is_null()) md << "Note: " << r.at("note").get<std::string>() << "\n\n";
  md << "In range: every joint within its training range widened by " << percent(o.at("range_margin"))
     << "; segments of " << format_number(o.at("segment_seconds")) << " s; envelope over "
     << format_number(o.at("envelope_seconds")) << " s.\n\n";
  md << "| | in range | worst segment | mean speed | speed ratio | speed Hellinger | best-lag energy-speed r (lag s) | "
        "envelope r with truth |\n|---|---|---|---|---|---|---|---|\n";
  for (const char* who : {"truth", "model", "zero_velocity", "mean_pose"}) {
    const json& x = r.at("overall").at(who);
    md << "| " << who << " | " << percent(x.at("in_range_rate")) << " | " << worst_segment_text(x) << " | "
       << format_number(x.at("mean_speed")) << " | " << format_number(x.at("speed_ratio"), 3) << " | "
       << format_number(x.at("speed_hellinger"), 3) << " | " << format_number(x.at("best_lag_correlation"), 3) << " ("
       << format_number(x.at("best_lag_seconds"), 3) << ") | " << format_number(x.at("envelope_correlation"), 3)
       << " |\n";
  }
  md << "\n| take | model in range | model worst segment | model speed ratio | truth in range |\n|---|---|---|---|---|\n";
  for (const auto& t : r.at("takes")) {
    md << "| " << t.at("name").get<std::string>() << " | " << percent(t.at("model").at("in_range_rate")) << " | "
       << worst_segment_text(t.at("model")) << " | " << format_number(t.at("model").at("speed_ratio"), 3) << " | "
       << percent(t.at("truth").at("in_range_rate")) << " |\n";
  }
  const json& d = r.at("speech_dependence");
  if (!d.at("skipped").is_null()) {
    return md.str() + "\nSpeech dependence skipped: " + d.at("skipped").get<std::string>() + "\n";
  }
  md << "\n## Speech dependence\n\nEach take predicted from its own audio, from another take's audio ("
     << d.at("pairing").get<std::string>() << ") and from silence; correlations with the take's own speech "
     << "energy and with the truth's speed envelope.\n\n"
        "| audio | best-lag energy-speed r | envelope r with truth | r with the energy heard | in range | speed ratio |\n"
        "|---|---|---|---|---|---|\n";
  for (const char* who : {"own", "other", "silence"}) {
    const json& x = d.at("overall").at(who);
    if (!x.is_object()) {
      md << "| " << who << " | – | – | – | – | – |\n";
      continue;
    }
    // The pooled block has no heard correlation: the frame-weighted mean of the takes' values.
    WeightedMean heard;
    for (const auto& t : d.at("takes")) {
      const json& v = at_path(t, {who, "heard_best_lag_correlation"});
      if (v.is_number()) heard.add(v.get<double>(), t.at("own").at("frames").get<double>());
    }
    md << "| " << who << " | " << format_number(x.at("best_lag_correlation"), 3) << " | "
       << format_number(x.at("envelope_correlation"), 3) << " | "
       << format_number(json_number(heard.value()), 3) << " | "
       << percent(x.at("in_range_rate")) << " | " << format_number(x.at("speed_ratio"), 3) << " |\n";
  }
  md << "\n| take | other audio | envelope r own | envelope r other | envelope r silence | own better |\n"
        "|---|---|---|---|---|---|\n";
  for (const auto& t : d.at("takes")) {
    const json& better = t.at("own_follows_truth_better");
    md << "| " << t.at("name").get<std::string>() << " | "
       << (t.at("other_audio").is_string() ? t.at("other_audio").get<std::string>() : std::string("–")) << " | "
       << format_number(at_path(t, {"own", "envelope_correlation"}), 3) << " | "
       << format_number(at_path(t, {"other", "envelope_correlation"}), 3) << " | "
       << format_number(at_path(t, {"silence", "envelope_correlation"}), 3) << " | "
       << (better.is_boolean() ? (better.get<bool>() ? "yes" : "no") : "–") << " |\n";
  }
  return md.str();
}

// The gesture metrics' table (docs/evaluation.md, "Gesture metrics"); "" for a report without them.
std::string gesture_markdown(const json& report) {
  const json& g = at_path(report, {"gesture_metrics"});
  if (!g.is_object()) return "";
  if (!g.at("skipped").is_null()) return "\nGesture metrics skipped: " + g.at("skipped").get<std::string>() + "\n";
  std::ostringstream md;
  const json& lengths = g.at("options").at("fgd_clip_frames");
  md << "\n## Gesture metrics (root-relative joint positions)\n\n| |";
  for (const auto& L : lengths) md << " FGD " << L.get<int>() << " |";
  md << " beats: onset -> beat | beat -> onset | beats / s | diversity | L1div | CCA first / mean | acceleration |"
        " jerk |\n|---|";
  for (std::size_t i = 0; i < lengths.size(); ++i) md << "---|";
  md << "---|---|---|---|---|---|---|---|\n";
  const char* const sources[] = {"truth", "model", "zero_velocity", "mean_pose", "mismatched"};
  for (const char* who : sources) {
    const json& s = at_path(g, {"sources", who});
    if (!s.is_object()) continue;
    md << "| " << who << " |";
    for (const auto& L : lengths) md << " " << format_number(s.at("fgd").value(std::to_string(L.get<int>()), json()), 4) << " |";
    const json& b = s.at("beat_consistency");
    md << " " << format_number(b.at("onset_to_beat"), 3) << " | " << format_number(b.at("beat_to_onset"), 3) << " | "
       << format_number(b.at("beats_per_second"), 3) << " | " << format_number(s.at("diversity"), 4) << " | "
       << format_number(s.at("l1_deviation"), 4) << " | " << format_number(at_path(s, {"cca", "first"}), 3) << " / "
       << format_number(at_path(s, {"cca", "mean"}), 3) << " | "
       << format_number(at_path(s, {"kinematics", "mean_acceleration"}), 4) << " | "
       << format_number(at_path(s, {"kinematics", "mean_jerk"}), 4) << " |\n";
  }
  // Per joint, GENEA's average acceleration / jerk of each source.
  const json& joints = at_path(g, {"sources", "truth", "kinematics", "joints"});
  if (joints.is_array() && !joints.empty()) {
    md << "\nAcceleration / jerk per joint (length units / s^2, / s^3):\n\n| joint |";
    for (const char* who : sources) md << " " << who << " |";
    md << "\n|---|---|---|---|---|---|\n";
    for (std::size_t j = 0; j < joints.size(); ++j) {
      md << "| " << joints[j].at("name").get<std::string>() << " |";
      for (const char* who : sources) {
        const json& k = at_path(g, {"sources", who, "kinematics", "joints"});
        if (!k.is_array() || j >= k.size()) {
          md << " – |";
          continue;
        }
        md << " " << format_number(k[j].at("acceleration"), 4) << " / " << format_number(k[j].at("jerk"), 4) << " |";
      }
      md << "\n";
    }
  }
  const json& learned = at_path(g, {"learned_fgd"});
  if (learned.is_object() && learned.value("skipped", json()).is_null() && learned.contains("sources")) {
    md << "\nLearned-feature FGD (encoder `" << learned.at("encoder").get<std::string>() << "`, "
       << learned.at("encoder_hash").get<std::string>() << ", " << learned.at("features") << " features of "
       << learned.at("clip_frames") << "-frame clips):";
    for (const auto& [who, v] : learned.at("sources").items()) md << " " << who << " " << format_number(v, 4) << ";";
    md << "\n";
  }
  md << "\n" << g.at("onsets").at("count") << " speech onsets (" << format_number(g.at("onsets").at("per_second"), 3)
     << " per second). Mismatched: " << (g.at("mismatched").is_string() ? g.at("mismatched").get<std::string>() : "–")
     << ".\n";
  return md.str();
}

}  // namespace

std::string report_markdown(const json& report) {
  std::ostringstream md;
  const json& m = report.at("model");
  md << "# Evaluation of `" << m.value("path", "") << "`\n\n";
  md << "- " << m.value("arrangement", "") << ", " << m.value("hidden", 0) << " GRU units, "
     << m.value("encoder_steps", 0) << " -> " << m.value("decoder_steps", 0) << " frames at "
     << format_number(m.at("fps")) << " fps, iteration " << m.value("iteration", 0LL) << "\n";
  md << "- corpus `" << at_path(report, {"corpus", "folder"}).get<std::string>() << "`, takes:";
  for (const auto& t : report.at("corpus").at("takes")) md << " " << t.at("name").get<std::string>();
  md << "\n- " << at_path(report, {"windows", "count"}) << " windows, seed " << at_path(report, {"windows", "seed"})
     << "\n\n";

  md << "## Window losses\n\n| | MSE (normalised) | angle loss |\n|---|---|---|\n";
  for (const char* who : {"model", "zero_velocity", "mean_pose"}) {
    md << "| " << who << " | " << format_number(at_path(report, {"losses", who, "mse"})) << " | "
       << format_number(at_path(report, {"losses", who, "angle_loss"})) << " |\n";
  }
  md << "\n";
  const json& euler = report.at("euler_error");
  if (euler.is_object()) {
    md << "## Euler-angle error (Martinez; radians; root excluded)\n\n| | ";
    for (const auto& h : euler.at("horizons")) md << format_number(h.at("ms")) << " ms | ";
    md << "mean over " << report.at("model").at("decoder_steps") << " frames |\n|---|";
    for (std::size_t i = 0; i <= euler.at("horizons").size(); ++i) md << "---|";
    md << "\n";
    for (const char* who : {"model", "zero_velocity", "mean_pose"}) {
      md << "| " << who << " | ";
      for (const auto& h : euler.at("horizons")) md << format_number(h.at(who)) << " | ";
      md << format_number(euler.at("mean_over_frames").at(who)) << " |\n";
    }
    md << "\n";
  } else {
    md << "Euler-angle error skipped: " << report.value("euler_error_skipped", "") << "\n\n";
  }
  const json& wt = report.at("whole_takes");
  if (wt.at("skipped").is_null()) {
    md << "## Whole takes\n\n| | mean speed | mean acceleration | mean jerk | energy-speed r | best r (lag s) |\n"
          "|---|---|---|---|---|---|\n";
    for (const char* who : {"truth", "prediction"}) {
      const json& s = wt.at(who);
      md << "| " << who << " | " << format_number(s.at("mean_speed")) << " | "
         << format_number(s.at("mean_acceleration")) << " | " << format_number(s.at("mean_jerk")) << " | "
         << format_number(s.at("energy_speed_correlation"), 3) << " | " << format_number(s.at("best_lag_correlation"), 3)
         << " (" << format_number(s.at("best_lag_seconds"), 3) << ") |\n";
    }
    md << "\nHellinger distance between the speed histograms: " << format_number(wt.at("hellinger_distance"), 3)
       << " (" << wt.at("histogram").at("edges").size() - 1 << " bins up to "
       << format_number(wt.at("histogram").at("overflow_from")) << " plus overflow)\n\n";
    md << "| joint | speed true | speed pred | accel true | accel pred | jerk true | jerk pred |\n"
          "|---|---|---|---|---|---|---|\n";
    for (const auto& j : wt.at("joints")) {
      md << "| " << j.at("name").get<std::string>();
      for (const char* q : {"speed", "acceleration", "jerk"}) {
        md << " | " << format_number(j.at("truth").at(q)) << " | " << format_number(j.at("prediction").at(q));
      }
      md << " |\n";
    }
  } else {
    md << "Whole-take metrics skipped: " << wt.at("skipped").get<std::string>() << "\n";
  }
  md << realism_markdown(report) << gesture_markdown(report);
  return md.str();
}

namespace {

// The summary's row label of report i: its name, else the model's path.
std::string row_label(const std::vector<json>& reports, const std::vector<std::string>& names, std::size_t i) {
  return i < names.size() && !names[i].empty() ? names[i] : reports[i].at("model").value("path", "");
}

std::string triple(const json& a, const json& b, const json& c, int p) {
  return format_number(a, p) + " / " + format_number(b, p) + " / " + format_number(c, p);
}

// The window metrics of every report, with a column per Euler horizon any report has.
void window_summary(std::ostringstream& md, const std::vector<json>& reports, const std::vector<std::string>& names) {
  std::vector<double> horizons;
  for (const auto& r : reports) {
    const json& e = r.at("euler_error");
    if (!e.is_object()) continue;
    for (const auto& h : e.at("horizons")) {
      const double ms = h.at("ms").get<double>();
      if (std::find(horizons.begin(), horizons.end(), ms) == horizons.end()) horizons.push_back(ms);
    }
  }
  std::sort(horizons.begin(), horizons.end());
  md << "### Window metrics (fixed window set; model / zero-velocity / mean-pose)\n\n";
  md << "| model | iter | MSE | angle loss |";
  for (double ms : horizons) md << " Euler " << format_number(ms) << " ms |";
  md << "\n|---|---|---|---|";
  for (std::size_t i = 0; i < horizons.size(); ++i) md << "---|";
  md << "\n";
  for (std::size_t i = 0; i < reports.size(); ++i) {
    const json& r = reports[i];
    md << "| " << row_label(reports, names, i) << " | " << r.at("model").value("iteration", 0LL) << " | "
       << triple(at_path(r, {"losses", "model", "mse"}), at_path(r, {"losses", "zero_velocity", "mse"}),
                 at_path(r, {"losses", "mean_pose", "mse"}), 3)
       << " | "
       << triple(at_path(r, {"losses", "model", "angle_loss"}), at_path(r, {"losses", "zero_velocity", "angle_loss"}),
                 at_path(r, {"losses", "mean_pose", "angle_loss"}), 3)
       << " |";
    for (double ms : horizons) {
      const json* found = nullptr;
      const json& e = r.at("euler_error");
      if (e.is_object()) {
        for (const auto& h : e.at("horizons")) {
          if (h.at("ms").get<double>() == ms) found = &h;
        }
      }
      md << " " << (found ? triple((*found)["model"], (*found)["zero_velocity"], (*found)["mean_pose"], 3) : "–") << " |";
    }
    md << "\n";
  }
}

void whole_takes_summary(std::ostringstream& md, const std::vector<json>& reports, const std::vector<std::string>& names) {
  md << "\n### Whole validation takes (prediction / truth)\n\n"
        "| model | mean speed | mean accel | mean jerk | speed Hellinger | energy-speed r | best-lag r |\n"
        "|---|---|---|---|---|---|---|\n";
  for (std::size_t i = 0; i < reports.size(); ++i) {
    const json& wt = reports[i].at("whole_takes");
    md << "| " << row_label(reports, names, i) << " | ";
    if (!wt.at("skipped").is_null()) {
      md << "skipped: " << wt.at("skipped").get<std::string>() << " | | | | | |\n";
      continue;
    }
    auto both = [&](const char* key) {  // prediction / truth
      return format_number(wt.at("prediction").at(key), 3) + " / " + format_number(wt.at("truth").at(key), 3);
    };
    md << both("mean_speed") << " | " << both("mean_acceleration") << " | " << both("mean_jerk") << " | "
       << format_number(wt.at("hellinger_distance"), 3) << " | " << both("energy_speed_correlation") << " | "
       << both("best_lag_correlation") << " |\n";
  }
}

void realism_summary(std::ostringstream& md, const std::vector<json>& reports, const std::vector<std::string>& names) {
  md << "\n### Whole-take realism (model; root-relative joint positions)\n\n"
        "| model | in range | worst segment | speed ratio | speed Hellinger | best-lag r (truth) | "
        "envelope r own / other / silence | own better on every take |\n|---|---|---|---|---|---|---|---|\n";
  for (std::size_t i = 0; i < reports.size(); ++i) {
    const json& r = at_path(reports[i], {"realism"});
    md << "| " << row_label(reports, names, i) << " | ";
    if (!r.is_object() || !r.at("skipped").is_null()) {
      md << "skipped" << (r.is_object() ? ": " + r.at("skipped").get<std::string>() : std::string()) << " | | | | | | |\n";
      continue;
    }
    const json& m = r.at("overall").at("model");
    const json& d = r.at("speech_dependence");
    auto env = [&](const char* who) { return format_number(at_path(d, {"overall", who, "envelope_correlation"}), 3); };
    const json& every = at_path(d, {"own_follows_truth_better_on_every_take"});
    md << percent(m.at("in_range_rate")) << " | " << worst_segment_text(m) << " | " << format_number(m.at("speed_ratio"), 3)
       << " | " << format_number(m.at("speed_hellinger"), 3) << " | " << format_number(m.at("best_lag_correlation"), 3)
       << " (" << format_number(at_path(r, {"overall", "truth", "best_lag_correlation"}), 3) << ") | " << env("own")
       << " / " << env("other") << " / " << env("silence") << " | "
       << (every.is_boolean() ? (every.get<bool>() ? "yes" : "no") : "–") << " |\n";
  }
}

void gesture_summary(std::ostringstream& md, const std::vector<json>& reports, const std::vector<std::string>& names) {
  md << "\n### Gesture metrics (root-relative joint positions)\n\n"
        "| model | FGD model / mismatched / zero velocity / mean pose | beats onset -> beat model / truth / mismatched "
        "| beat -> onset model / truth / mismatched | diversity model / truth | CCA first model "
        "| acceleration model / truth / zero velocity / mean pose / mismatched "
        "| jerk model / truth / zero velocity / mean pose / mismatched |\n"
        "|---|---|---|---|---|---|---|---|\n";
  for (std::size_t i = 0; i < reports.size(); ++i) {
    const json& g = at_path(reports[i], {"gesture_metrics"});
    md << "| " << row_label(reports, names, i) << " | ";
    if (!g.is_object() || !g.at("skipped").is_null()) {
      md << "skipped" << (g.is_object() ? ": " + g.at("skipped").get<std::string>() : std::string())
         << " | | | | | | |\n";
      continue;
    }
    const std::string L = std::to_string(g.at("options").at("fgd_clip_frames").at(0).get<int>());
    auto fgd = [&](const char* who) { return format_number(at_path(g, {"sources", who, "fgd", L.c_str()}), 4); };
    auto bc = [&](const char* who, const char* dir) {
      return format_number(at_path(g, {"sources", who, "beat_consistency", dir}), 3);
    };
    md << L << " frames: " << fgd("model") << " / " << fgd("mismatched") << " / " << fgd("zero_velocity") << " / "
       << fgd("mean_pose") << " | " << bc("model", "onset_to_beat") << " / " << bc("truth", "onset_to_beat") << " / "
       << bc("mismatched", "onset_to_beat") << " | " << bc("model", "beat_to_onset") << " / "
       << bc("truth", "beat_to_onset") << " / " << bc("mismatched", "beat_to_onset") << " | "
       << format_number(at_path(g, {"sources", "model", "diversity"}), 4) << " / "
       << format_number(at_path(g, {"sources", "truth", "diversity"}), 4) << " | "
       << format_number(at_path(g, {"sources", "model", "cca", "first"}), 3) << " |";
    for (const char* what : {"mean_acceleration", "mean_jerk"}) {
      const char* sep = " ";
      for (const char* who : {"model", "truth", "zero_velocity", "mean_pose", "mismatched"}) {
        md << sep << format_number(at_path(g, {"sources", who, "kinematics", what}), 4);
        sep = " / ";
      }
      md << " |";
    }
    md << "\n";
  }
}

}  // namespace

std::string summary_markdown(const std::vector<json>& reports, const std::vector<std::string>& names) {
  std::ostringstream md;
  window_summary(md, reports, names);
  whole_takes_summary(md, reports, names);
  realism_summary(md, reports, names);
  gesture_summary(md, reports, names);
  return md.str();
}

}  // namespace gesturegru::metrics
