#include "gesturegru/metrics/report.h"

#include <algorithm>
#include <iomanip>
#include <sstream>

#include "gesturegru/metrics/keys.h"
#include "gesturegru/metrics/statistics.h"
#include "gesturegru/nn/seq2seq.h"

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

using ModelSection = nn::Seq2SeqConfig;  // its field names: the report's "model" block

// The sources of the window losses and the Euler-angle error, in the tables' order.
constexpr const char* kWindowSources[] = {key::kModelSource, key::kZeroVelocity, key::kMeanPose};

std::string percent(const json& rate) {
  if (!rate.is_number()) return "–";
  std::ostringstream s;
  s << std::fixed << std::setprecision(1) << 100.0 * rate.get<double>() << " %";
  return s.str();
}

std::string worst_segment_text(const json& r) {
  const json& w = at_path(r, {key::kWorstSegment});
  if (!w.is_object()) return "–";
  std::ostringstream s;
  s << percent(w.at(key::kInRangeRate)) << " (";
  if (w.contains(key::kTake)) s << w.at(key::kTake).get<std::string>() << " ";
  s << "from " << format_number(w.at(key::kStartSeconds), 3) << " s)";
  return s.str();
}

// The realism and speech-dependence tables of one report ("" when the report has none).
std::string realism_markdown(const json& report) {
  const json& r = at_path(report, {key::kRealism});
  if (!r.is_object()) return "";
  if (!r.at(key::kSkipped).is_null()) return "\nWhole-take realism skipped: " + r.at(key::kSkipped).get<std::string>() + "\n";
  std::ostringstream md;
  const json& o = r.at(key::kOptions);
  md << "\n## Whole-take realism (root-relative joint positions)\n\n";
  if (!r.at(key::kNote).is_null()) md << "Note: " << r.at(key::kNote).get<std::string>() << "\n\n";
  md << "In range: every joint within its training range widened by " << percent(o.at(key::kRangeMargin))
     << "; segments of " << format_number(o.at(key::kSegmentSeconds)) << " s; envelope over "
     << format_number(o.at(key::kEnvelopeSeconds)) << " s.\n\n";
  md << "| | in range | worst segment | mean speed | speed ratio | speed Hellinger | best-lag energy-speed r (lag s) | "
        "envelope r with truth |\n|---|---|---|---|---|---|---|---|\n";
  for (const char* who : {key::kTruth, key::kModelSource, key::kZeroVelocity, key::kMeanPose}) {
    const json& x = r.at(key::kOverall).at(who);
    md << "| " << who << " | " << percent(x.at(key::kInRangeRate)) << " | " << worst_segment_text(x) << " | "
       << format_number(x.at(key::kMeanSpeed)) << " | " << format_number(x.at(key::kSpeedRatio), 3) << " | "
       << format_number(x.at(key::kSpeedHellinger), 3) << " | " << format_number(x.at(key::kBestLagCorrelation), 3) << " ("
       << format_number(x.at(key::kBestLagSeconds), 3) << ") | " << format_number(x.at(key::kEnvelopeCorrelation), 3)
       << " |\n";
  }
  md << "\n| take | model in range | model worst segment | model speed ratio | truth in range |\n|---|---|---|---|---|\n";
  for (const auto& t : r.at(key::kTakes)) {
    md << "| " << t.at(key::kName).get<std::string>() << " | " << percent(t.at(key::kModelSource).at(key::kInRangeRate)) << " | "
       << worst_segment_text(t.at(key::kModelSource)) << " | " << format_number(t.at(key::kModelSource).at(key::kSpeedRatio), 3) << " | "
       << percent(t.at(key::kTruth).at(key::kInRangeRate)) << " |\n";
  }
  const json& d = r.at(key::kSpeechDependence);
  if (!d.at(key::kSkipped).is_null()) {
    return md.str() + "\nSpeech dependence skipped: " + d.at(key::kSkipped).get<std::string>() + "\n";
  }
  md << "\n## Speech dependence\n\nEach take predicted from its own audio, from another take's audio ("
     << d.at(key::kPairing).get<std::string>() << ") and from silence; correlations with the take's own speech "
     << "energy and with the truth's speed envelope.\n\n"
        "| audio | best-lag energy-speed r | envelope r with truth | r with the energy heard | in range | speed ratio |\n"
        "|---|---|---|---|---|---|\n";
  for (const char* who : {key::kOwn, key::kOther, key::kSilence}) {
    const json& x = d.at(key::kOverall).at(who);
    if (!x.is_object()) {
      md << "| " << who << " | – | – | – | – | – |\n";
      continue;
    }
    // The pooled block has no heard correlation: the frame-weighted mean of the takes' values.
    WeightedMean heard;
    for (const auto& t : d.at(key::kTakes)) {
      const json& v = at_path(t, {who, key::kHeardBestLagCorrelation});
      if (v.is_number()) heard.add(v.get<double>(), t.at(key::kOwn).at(key::kFrames).get<double>());
    }
    md << "| " << who << " | " << format_number(x.at(key::kBestLagCorrelation), 3) << " | "
       << format_number(x.at(key::kEnvelopeCorrelation), 3) << " | "
       << format_number(json_number(heard.value()), 3) << " | "
       << percent(x.at(key::kInRangeRate)) << " | " << format_number(x.at(key::kSpeedRatio), 3) << " |\n";
  }
  md << "\n| take | other audio | envelope r own | envelope r other | envelope r silence | own better |\n"
        "|---|---|---|---|---|---|\n";
  for (const auto& t : d.at(key::kTakes)) {
    const json& better = t.at(key::kOwnFollowsTruthBetter);
    md << "| " << t.at(key::kName).get<std::string>() << " | "
       << (t.at(key::kOtherAudio).is_string() ? t.at(key::kOtherAudio).get<std::string>() : std::string("–")) << " | "
       << format_number(at_path(t, {key::kOwn, key::kEnvelopeCorrelation}), 3) << " | "
       << format_number(at_path(t, {key::kOther, key::kEnvelopeCorrelation}), 3) << " | "
       << format_number(at_path(t, {key::kSilence, key::kEnvelopeCorrelation}), 3) << " | "
       << (better.is_boolean() ? (better.get<bool>() ? "yes" : "no") : "–") << " |\n";
  }
  return md.str();
}

// The gesture metrics' table (docs/evaluation.md, "Gesture metrics"); "" for a report without them.
std::string gesture_markdown(const json& report) {
  const json& g = at_path(report, {key::kGestureMetrics});
  if (!g.is_object()) return "";
  if (!g.at(key::kSkipped).is_null()) return "\nGesture metrics skipped: " + g.at(key::kSkipped).get<std::string>() + "\n";
  std::ostringstream md;
  const json& lengths = g.at(key::kOptions).at(key::kFgdClipFrames);
  md << "\n## Gesture metrics (root-relative joint positions)\n\n| |";
  for (const auto& L : lengths) md << " FGD " << L.get<int>() << " |";
  md << " beats: onset -> beat | beat -> onset | beats / s | diversity | L1div | CCA first / mean | acceleration |"
        " jerk |\n|---|";
  for (std::size_t i = 0; i < lengths.size(); ++i) md << "---|";
  md << "---|---|---|---|---|---|---|---|\n";
  const char* const sources[] = {key::kTruth, key::kModelSource, key::kZeroVelocity, key::kMeanPose, key::kMismatched};
  for (const char* who : sources) {
    const json& s = at_path(g, {key::kSources, who});
    if (!s.is_object()) continue;
    md << "| " << who << " |";
    for (const auto& L : lengths) md << " " << format_number(s.at(key::kFgd).value(std::to_string(L.get<int>()), json()), 4) << " |";
    const json& b = s.at(key::kBeatConsistency);
    md << " " << format_number(b.at(key::kOnsetToBeat), 3) << " | " << format_number(b.at(key::kBeatToOnset), 3) << " | "
       << format_number(b.at(key::kBeatsPerSecond), 3) << " | " << format_number(s.at(key::kDiversity), 4) << " | "
       << format_number(s.at(key::kL1Deviation), 4) << " | " << format_number(at_path(s, {key::kCca, key::kFirst}), 3) << " / "
       << format_number(at_path(s, {key::kCca, key::kMean}), 3) << " | "
       << format_number(at_path(s, {key::kKinematics, key::kMeanAcceleration}), 4) << " | "
       << format_number(at_path(s, {key::kKinematics, key::kMeanJerk}), 4) << " |\n";
  }
  // Per joint, GENEA's average acceleration / jerk of each source.
  const json& joints = at_path(g, {key::kSources, key::kTruth, key::kKinematics, key::kJoints});
  if (joints.is_array() && !joints.empty()) {
    md << "\nAcceleration / jerk per joint (length units / s^2, / s^3):\n\n| joint |";
    for (const char* who : sources) md << " " << who << " |";
    md << "\n|---|---|---|---|---|---|\n";
    for (std::size_t j = 0; j < joints.size(); ++j) {
      md << "| " << joints[j].at(key::kName).get<std::string>() << " |";
      for (const char* who : sources) {
        const json& k = at_path(g, {key::kSources, who, key::kKinematics, key::kJoints});
        if (!k.is_array() || j >= k.size()) {
          md << " – |";
          continue;
        }
        md << " " << format_number(k[j].at(key::kAcceleration), 4) << " / " << format_number(k[j].at(key::kJerk), 4) << " |";
      }
      md << "\n";
    }
  }
  const json& learned = at_path(g, {key::kLearnedFgd});
  if (learned.is_object() && learned.value(key::kSkipped, json()).is_null() && learned.contains(key::kSources)) {
    md << "\nLearned-feature FGD (encoder `" << learned.at(key::kEncoder).get<std::string>() << "`, "
       << learned.at(key::kEncoderHash).get<std::string>() << ", " << learned.at(key::kFeatures) << " features of "
       << learned.at(key::kClipFrames) << "-frame clips):";
    for (const auto& [who, v] : learned.at(key::kSources).items()) md << " " << who << " " << format_number(v, 4) << ";";
    md << "\n";
  }
  md << "\n" << g.at(key::kOnsets).at(key::kCount) << " speech onsets (" << format_number(g.at(key::kOnsets).at(key::kPerSecond), 3)
     << " per second). Mismatched: " << (g.at(key::kMismatchedPairing).is_string() ? g.at(key::kMismatchedPairing).get<std::string>() : "–")
     << ".\n";
  return md.str();
}

}  // namespace

std::string report_markdown(const json& report) {
  std::ostringstream md;
  const json& m = report.at(key::kModel);
  md << "# Evaluation of `" << m.value(key::kPath, "") << "`\n\n";
  md << "- " << m.value(ModelSection::kArrangementKey, "") << ", " << m.value(ModelSection::kHiddenKey, 0) << " GRU units, "
     << m.value(ModelSection::kEncoderStepsKey, 0) << " -> " << m.value(ModelSection::kDecoderStepsKey, 0) << " frames at "
     << format_number(m.at(key::kFps)) << " fps, iteration " << m.value(key::kIteration, 0LL) << "\n";
  md << "- corpus `" << at_path(report, {key::kCorpus, key::kFolder}).get<std::string>() << "`, takes:";
  for (const auto& t : report.at(key::kCorpus).at(key::kTakes)) md << " " << t.at(key::kName).get<std::string>();
  md << "\n- " << at_path(report, {key::kWindows, key::kCount}) << " windows, seed " << at_path(report, {key::kWindows, key::kSeed})
     << "\n\n";

  md << "## Window losses\n\n| | MSE (normalised) | angle loss |\n|---|---|---|\n";
  for (const char* who : kWindowSources) {
    md << "| " << who << " | " << format_number(at_path(report, {key::kLosses, who, key::kMse})) << " | "
       << format_number(at_path(report, {key::kLosses, who, key::kAngleLoss})) << " |\n";
  }
  md << "\n";
  const json& euler = report.at(key::kEulerError);
  if (euler.is_object()) {
    md << "## Euler-angle error (Martinez; radians; root excluded)\n\n| | ";
    for (const auto& h : euler.at(key::kHorizons)) md << format_number(h.at(key::kMs)) << " ms | ";
    md << "mean over " << report.at(key::kModel).at(ModelSection::kDecoderStepsKey) << " frames |\n|---|";
    for (std::size_t i = 0; i <= euler.at(key::kHorizons).size(); ++i) md << "---|";
    md << "\n";
    for (const char* who : kWindowSources) {
      md << "| " << who << " | ";
      for (const auto& h : euler.at(key::kHorizons)) md << format_number(h.at(who)) << " | ";
      md << format_number(euler.at(key::kMeanOverFrames).at(who)) << " |\n";
    }
    md << "\n";
  } else {
    md << "Euler-angle error skipped: " << report.value(key::kEulerErrorSkipped, "") << "\n\n";
  }
  const json& wt = report.at(key::kWholeTakes);
  if (wt.at(key::kSkipped).is_null()) {
    md << "## Whole takes\n\n| | mean speed | mean acceleration | mean jerk | energy-speed r | best r (lag s) |\n"
          "|---|---|---|---|---|---|\n";
    for (const char* who : {key::kTruth, key::kPrediction}) {
      const json& s = wt.at(who);
      md << "| " << who << " | " << format_number(s.at(key::kMeanSpeed)) << " | "
         << format_number(s.at(key::kMeanAcceleration)) << " | " << format_number(s.at(key::kMeanJerk)) << " | "
         << format_number(s.at(key::kEnergySpeedCorrelation), 3) << " | " << format_number(s.at(key::kBestLagCorrelation), 3)
         << " (" << format_number(s.at(key::kBestLagSeconds), 3) << ") |\n";
    }
    md << "\nHellinger distance between the speed histograms: " << format_number(wt.at(key::kHellingerDistance), 3)
       << " (" << wt.at(key::kHistogram).at(key::kEdges).size() - 1 << " bins up to "
       << format_number(wt.at(key::kHistogram).at(key::kOverflowFrom)) << " plus overflow)\n\n";
    md << "| joint | speed true | speed pred | accel true | accel pred | jerk true | jerk pred |\n"
          "|---|---|---|---|---|---|---|\n";
    for (const auto& j : wt.at(key::kJoints)) {
      md << "| " << j.at(key::kName).get<std::string>();
      for (const char* q : {key::kSpeed, key::kAcceleration, key::kJerk}) {
        md << " | " << format_number(j.at(key::kTruth).at(q)) << " | " << format_number(j.at(key::kPrediction).at(q));
      }
      md << " |\n";
    }
  } else {
    md << "Whole-take metrics skipped: " << wt.at(key::kSkipped).get<std::string>() << "\n";
  }
  md << realism_markdown(report) << gesture_markdown(report);
  return md.str();
}

namespace {

// The summary's row label of report i: its name, else the model's path.
std::string row_label(const std::vector<json>& reports, const std::vector<std::string>& names, std::size_t i) {
  return i < names.size() && !names[i].empty() ? names[i] : reports[i].at(key::kModel).value(key::kPath, "");
}

std::string triple(const json& a, const json& b, const json& c, int p) {
  return format_number(a, p) + " / " + format_number(b, p) + " / " + format_number(c, p);
}

// The window metrics of every report, with a column per Euler horizon any report has.
void window_summary(std::ostringstream& md, const std::vector<json>& reports, const std::vector<std::string>& names) {
  std::vector<double> horizons;
  for (const auto& r : reports) {
    const json& e = r.at(key::kEulerError);
    if (!e.is_object()) continue;
    for (const auto& h : e.at(key::kHorizons)) {
      const double ms = h.at(key::kMs).get<double>();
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
    md << "| " << row_label(reports, names, i) << " | " << r.at(key::kModel).value(key::kIteration, 0LL) << " | "
       << triple(at_path(r, {key::kLosses, key::kModelSource, key::kMse}), at_path(r, {key::kLosses, key::kZeroVelocity, key::kMse}),
                 at_path(r, {key::kLosses, key::kMeanPose, key::kMse}), 3)
       << " | "
       << triple(at_path(r, {key::kLosses, key::kModelSource, key::kAngleLoss}), at_path(r, {key::kLosses, key::kZeroVelocity, key::kAngleLoss}),
                 at_path(r, {key::kLosses, key::kMeanPose, key::kAngleLoss}), 3)
       << " |";
    for (double ms : horizons) {
      const json* found = nullptr;
      const json& e = r.at(key::kEulerError);
      if (e.is_object()) {
        for (const auto& h : e.at(key::kHorizons)) {
          if (h.at(key::kMs).get<double>() == ms) found = &h;
        }
      }
      md << " " << (found ? triple((*found)[key::kModelSource], (*found)[key::kZeroVelocity], (*found)[key::kMeanPose], 3) : "–") << " |";
    }
    md << "\n";
  }
}

void whole_takes_summary(std::ostringstream& md, const std::vector<json>& reports, const std::vector<std::string>& names) {
  md << "\n### Whole validation takes (prediction / truth)\n\n"
        "| model | mean speed | mean accel | mean jerk | speed Hellinger | energy-speed r | best-lag r |\n"
        "|---|---|---|---|---|---|---|\n";
  for (std::size_t i = 0; i < reports.size(); ++i) {
    const json& wt = reports[i].at(key::kWholeTakes);
    md << "| " << row_label(reports, names, i) << " | ";
    if (!wt.at(key::kSkipped).is_null()) {
      md << "skipped: " << wt.at(key::kSkipped).get<std::string>() << " | | | | | |\n";
      continue;
    }
    auto both = [&](const char* name) {  // prediction / truth
      return format_number(wt.at(key::kPrediction).at(name), 3) + " / " + format_number(wt.at(key::kTruth).at(name), 3);
    };
    md << both(key::kMeanSpeed) << " | " << both(key::kMeanAcceleration) << " | " << both(key::kMeanJerk) << " | "
       << format_number(wt.at(key::kHellingerDistance), 3) << " | " << both(key::kEnergySpeedCorrelation) << " | "
       << both(key::kBestLagCorrelation) << " |\n";
  }
}

void realism_summary(std::ostringstream& md, const std::vector<json>& reports, const std::vector<std::string>& names) {
  md << "\n### Whole-take realism (model; root-relative joint positions)\n\n"
        "| model | in range | worst segment | speed ratio | speed Hellinger | best-lag r (truth) | "
        "envelope r own / other / silence | own better on every take |\n|---|---|---|---|---|---|---|---|\n";
  for (std::size_t i = 0; i < reports.size(); ++i) {
    const json& r = at_path(reports[i], {key::kRealism});
    md << "| " << row_label(reports, names, i) << " | ";
    if (!r.is_object() || !r.at(key::kSkipped).is_null()) {
      md << "skipped" << (r.is_object() ? ": " + r.at(key::kSkipped).get<std::string>() : std::string()) << " | | | | | | |\n";
      continue;
    }
    const json& m = r.at(key::kOverall).at(key::kModelSource);
    const json& d = r.at(key::kSpeechDependence);
    auto env = [&](const char* who) { return format_number(at_path(d, {key::kOverall, who, key::kEnvelopeCorrelation}), 3); };
    const json& every = at_path(d, {key::kOwnFollowsTruthBetterOnEveryTake});
    md << percent(m.at(key::kInRangeRate)) << " | " << worst_segment_text(m) << " | " << format_number(m.at(key::kSpeedRatio), 3)
       << " | " << format_number(m.at(key::kSpeedHellinger), 3) << " | " << format_number(m.at(key::kBestLagCorrelation), 3)
       << " (" << format_number(at_path(r, {key::kOverall, key::kTruth, key::kBestLagCorrelation}), 3) << ") | " << env(key::kOwn)
       << " / " << env(key::kOther) << " / " << env(key::kSilence) << " | "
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
    const json& g = at_path(reports[i], {key::kGestureMetrics});
    md << "| " << row_label(reports, names, i) << " | ";
    if (!g.is_object() || !g.at(key::kSkipped).is_null()) {
      md << key::kSkipped << (g.is_object() ? ": " + g.at(key::kSkipped).get<std::string>() : std::string())
         << " | | | | | | |\n";
      continue;
    }
    const std::string L = std::to_string(g.at(key::kOptions).at(key::kFgdClipFrames).at(0).get<int>());
    auto fgd = [&](const char* who) { return format_number(at_path(g, {key::kSources, who, key::kFgd, L.c_str()}), 4); };
    auto bc = [&](const char* who, const char* dir) {
      return format_number(at_path(g, {key::kSources, who, key::kBeatConsistency, dir}), 3);
    };
    md << L << " frames: " << fgd(key::kModelSource) << " / " << fgd(key::kMismatched) << " / " << fgd(key::kZeroVelocity) << " / "
       << fgd(key::kMeanPose) << " | " << bc(key::kModelSource, key::kOnsetToBeat) << " / " << bc(key::kTruth, key::kOnsetToBeat) << " / "
       << bc(key::kMismatched, key::kOnsetToBeat) << " | " << bc(key::kModelSource, key::kBeatToOnset) << " / "
       << bc(key::kTruth, key::kBeatToOnset) << " / " << bc(key::kMismatched, key::kBeatToOnset) << " | "
       << format_number(at_path(g, {key::kSources, key::kModelSource, key::kDiversity}), 4) << " / "
       << format_number(at_path(g, {key::kSources, key::kTruth, key::kDiversity}), 4) << " | "
       << format_number(at_path(g, {key::kSources, key::kModelSource, key::kCca, key::kFirst}), 3) << " |";
    for (const char* what : {key::kMeanAcceleration, key::kMeanJerk}) {
      const char* sep = " ";
      for (const char* who : {key::kModelSource, key::kTruth, key::kZeroVelocity, key::kMeanPose, key::kMismatched}) {
        md << sep << format_number(at_path(g, {key::kSources, who, key::kKinematics, what}), 4);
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
