// Metrics on arrays of root-relative joint positions (F x 3J per take), from any system: the
// whole-take realism numbers and the field's gesture metrics of evaluate, the same functions.
#include <pybind11/stl.h>

#include <optional>
#include <string>
#include <vector>

#include "arrays.h"
#include "bindings.h"
#include "errors.h"
#include "json_convert.h"

#include "gesturegru/metrics/gesture_metrics.h"
#include "gesturegru/metrics/gesture_statistics.h"
#include "gesturegru/metrics/keys.h"
#include "gesturegru/metrics/realism.h"

namespace gesturegru::python {

nlohmann::json merged_options_json(const py::object& options, const py::kwargs& kwargs, const std::string& what);

namespace {

Eigen::MatrixXd positions_of(const py::handle& array, const std::string& what) {
  const CArray<double> a = py::cast<CArray<double>>(array);
  const auto map = map_2d(a, what);
  if (map.cols() % 3 != 0 || map.cols() == 0) {
    throw DataError(what + ": " + std::to_string(map.cols()) + " columns; expected x, y, z of each joint (3J)");
  }
  if (!map.allFinite()) throw DataError(what + ": NaN or infinite position");
  return map;
}

std::vector<Eigen::MatrixXd> takes_of(const py::handle& takes, const std::string& what) {
  std::vector<Eigen::MatrixXd> out;
  if (py::isinstance<py::array>(takes)) {
    out.push_back(positions_of(takes, what));
    return out;
  }
  int i = 0;
  for (const auto& t : takes) out.push_back(positions_of(t, what + "[" + std::to_string(i++) + "]"));
  return out;
}

metrics::TakePositions pointers(const std::vector<Eigen::MatrixXd>& takes) {
  metrics::TakePositions out;
  for (const auto& t : takes) out.push_back(&t);
  return out;
}

// Each options struct of section "evaluate" takes its own keys from one dict of evaluate.* names.
template <class S>
S section_options(const nlohmann::json& values, const std::string& source) {
  const auto registry = util::registered_options<S>();
  nlohmann::json own = nlohmann::json::object();
  for (auto& [key, value] : values.items()) {
    for (const auto& spec : registry.specs()) {
      if (spec.key == registry.section() + "." + key) own[key] = value;
    }
  }
  return options_from_dict<S>(own, source);
}

// Every name of `values` must belong to one of the evaluate.* structs.
void check_known(const nlohmann::json& values, const std::string& source) {
  const auto a = util::registered_options<metrics::RealismOptions>();
  const auto b = util::registered_options<metrics::GestureMetricsOptions>();
  for (auto& [key, value] : values.items()) {
    bool known = false;
    for (const auto& spec : a.specs()) known = known || spec.key == "evaluate." + key;
    for (const auto& spec : b.specs()) known = known || spec.key == "evaluate." + key;
    if (!known) throw ConfigError(source + ": unknown config key 'evaluate." + key + "'");
  }
}

}  // namespace

void bind_metrics(py::module_& m) {
  // The keys of gesture_metrics' result that the package's helpers read (metrics/keys.h).
  py::module_ keys = m.def_submodule("keys", "JSON keys of the metrics' results (C++: metrics/keys.h)");
  keys.attr("sources") = metrics::key::kSources;
  keys.attr("truth") = metrics::key::kTruth;
  keys.attr("beat_consistency") = metrics::key::kBeatConsistency;
  keys.attr("kinematics") = metrics::key::kKinematics;
  m.def(
      "realism",
      [](py::object positions, double fps, py::object energy, py::object truth, py::object pose_range, py::object options,
         py::kwargs kwargs) {
        const nlohmann::json values = merged_options_json(options, kwargs, "realism");
        check_known(values, "realism");
        const auto ro = section_options<metrics::RealismOptions>(values, "realism");
        Eigen::MatrixXd motion = positions_of(positions, "positions");
        std::optional<metrics::PoseRange> range;
        if (!pose_range.is_none()) range = metrics::PoseRange::from_json(to_json(pose_range, "pose_range"), "pose_range");
        if (range && range->num_joints() * 3 != motion.cols()) {
          throw DataError("pose_range: " + std::to_string(range->num_joints()) + " joints, positions have " +
                          std::to_string(motion.cols() / 3));
        }
        Eigen::VectorXd e;
        if (!energy.is_none()) e = map_1d(py::cast<CArray<double>>(energy), "energy");
        std::optional<Eigen::MatrixXd> t;
        if (!truth.is_none()) {
          t = positions_of(truth, "truth");
          if (t->rows() != motion.rows() || t->cols() != motion.cols()) {
            throw DataError("truth: " + std::to_string(t->rows()) + " x " + std::to_string(t->cols()) +
                            " positions, the motion has " + std::to_string(motion.rows()) + " x " +
                            std::to_string(motion.cols()));
          }
        }
        nlohmann::json out;
        {
          py::gil_scoped_release release;
          const metrics::MotionTrace trace = metrics::trace_positions(std::move(motion), fps, range ? &*range : nullptr, ro);
          std::optional<metrics::MotionTrace> truth_trace;
          if (t) truth_trace = metrics::trace_positions(std::move(*t), fps, range ? &*range : nullptr, ro);
          out = metrics::realism_json(metrics::measure_realism(trace, ro, energy.is_none() ? nullptr : &e,
                                                               truth_trace ? &*truth_trace : nullptr),
                                      ro);
        }
        return from_json(out);
      },
      py::arg("positions"), py::arg("fps") = 50.0, py::arg("energy") = py::none(), py::arg("truth") = py::none(),
      py::arg("pose_range") = py::none(), py::arg("options") = py::none(),
      "Whole-take realism of one take (F x 3J root-relative positions): in-range rate and segments (with a "
      "pose_range, e.g. Model.pose_range), mean speed, speed ratio and Hellinger distance to the truth, "
      "energy-speed correlations (with energy, e.g. speech_energy(features)). The dict evaluate writes per take; "
      "options: evaluate.* names.");
  m.def(
      "gesture_metrics",
      [](py::object truth, py::dict sources, py::object onsets, py::object reference, double fps, py::object names,
         py::object joint_names, py::object options, py::kwargs kwargs) {
        const nlohmann::json values = merged_options_json(options, kwargs, "gesture_metrics");
        check_known(values, "gesture_metrics");
        const auto go = section_options<metrics::GestureMetricsOptions>(values, "gesture_metrics");
        const std::vector<Eigen::MatrixXd> truth_takes = takes_of(truth, "truth");
        std::vector<std::pair<std::string, std::vector<Eigen::MatrixXd>>> source_takes;
        for (const auto& item : sources) {
          const std::string name = item.first.cast<std::string>();
          source_takes.emplace_back(name, takes_of(item.second, "sources['" + name + "']"));
        }
        std::vector<Eigen::MatrixXd> reference_takes;
        if (!reference.is_none()) reference_takes = takes_of(reference, "reference");
        metrics::GestureInputs in;
        in.fps = fps;
        if (!names.is_none()) {
          in.names = names.cast<std::vector<std::string>>();
        } else {
          for (std::size_t i = 0; i < truth_takes.size(); ++i) in.names.push_back("take " + std::to_string(i));
        }
        if (!onsets.is_none()) {
          for (const auto& o : onsets) in.onsets.push_back(o.cast<std::vector<double>>());
        } else {
          in.onsets.resize(truth_takes.size());
        }
        if (!joint_names.is_none()) in.joint_names = joint_names.cast<std::vector<std::string>>();
        in.truth = pointers(truth_takes);
        for (const auto& [name, takes] : source_takes) in.sources.emplace_back(name, pointers(takes));
        in.reference = pointers(reference_takes);
        nlohmann::json out;
        {
          py::gil_scoped_release release;
          out = metrics::gesture_metrics_json(in, go);
        }
        return from_json(out);
      },
      py::arg("truth"), py::arg("sources") = py::dict(), py::arg("onsets") = py::none(), py::arg("reference") = py::none(),
      py::arg("fps") = 50.0, py::arg("names") = py::none(), py::arg("joint_names") = py::none(),
      py::arg("options") = py::none(),
      "The field's gesture metrics as evaluate computes them: FGD, beat consistency, diversity, L1 deviation, CCA, "
      "acceleration and jerk, for the truth, each source (one array per true take, same shapes), the zero-velocity "
      "baseline and the mismatched pairing. truth/sources/reference: lists of F x 3J root-relative positions; onsets: "
      "speech onset times (seconds) per take (onset_times); options: evaluate.* names. Returns evaluate's dict.");
  m.def(
      "metric_clips",
      [](py::object takes, int frames, py::object options, py::kwargs kwargs) {
        const nlohmann::json values = merged_options_json(options, kwargs, "metric_clips");
        check_known(values, "metric_clips");
        const auto go = section_options<metrics::GestureMetricsOptions>(values, "metric_clips");
        const std::vector<Eigen::MatrixXd> t = takes_of(takes, "takes");
        Eigen::MatrixXd clips;
        {
          py::gil_scoped_release release;
          clips = metrics::metric_clips(pointers(t), frames, go);
        }
        return to_numpy(std::move(clips));
      },
      py::arg("takes"), py::arg("frames"), py::arg("options") = py::none(),
      "The clips FGD and diversity use: N x (frames * 3J), clip_stride_share and max_clips as evaluate.");
  m.def(
      "frechet_distance",
      [](const CArray<double>& a, const CArray<double>& b) {
        const Eigen::MatrixXd x = map_2d(a, "a"), y = map_2d(b, "b");
        if (x.cols() != y.cols()) throw DataError("frechet_distance: a has " + std::to_string(x.cols()) +
                                                  " columns, b " + std::to_string(y.cols()));
        if (x.rows() < 2 || y.rows() < 2) throw DataError("frechet_distance: needs at least 2 samples on each side");
        py::gil_scoped_release release;
        return metrics::frechet_distance_of_samples(x, y);
      },
      py::arg("a"), py::arg("b"), "Frechet distance between the Gaussian fits of two sample sets (N1 x D, N2 x D).");
  m.def(
      "pairwise_l1_diversity",
      [](const CArray<double>& features, int pairs, std::uint64_t seed) {
        const Eigen::MatrixXd f = map_2d(features, "features");
        py::gil_scoped_release release;
        return metrics::pairwise_l1_diversity(f, pairs, seed);
      },
      py::arg("features"), py::arg("pairs") = 1000, py::arg("seed") = 1,
      "Mean over random pairs of rows (seeded) of the L1 distance per value (evaluate's diversity of clips).");
  m.def(
      "canonical_correlations",
      [](const CArray<double>& x, const CArray<double>& y) {
        const Eigen::MatrixXd a = map_2d(x, "x"), b = map_2d(y, "y");
        py::gil_scoped_release release;
        return metrics::canonical_correlations(a, b);
      },
      py::arg("x"), py::arg("y"), "Canonical correlations of paired rows (N x Dx, N x Dy), descending.");
}

}  // namespace gesturegru::python
