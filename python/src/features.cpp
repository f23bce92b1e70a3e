// Features: log-mel with the options of the config keys audio.* (the same registry: names,
// ranges, errors), speech onsets (onset.*) and speech energy.
#include <pybind11/stl.h>

#include "arrays.h"
#include "bindings.h"
#include "errors.h"
#include "json_convert.h"

#include "gesturegru/audio/logmel.h"
#include "gesturegru/audio/onset.h"
#include "gesturegru/metrics/gesture_metrics.h"
#include "gesturegru/metrics/realism.h"
#include "gesturegru/config/config_structs.h"

namespace gesturegru::python {

namespace {

// keyword arguments over an optional dict
nlohmann::json merged_options(const py::object& options, const py::kwargs& kwargs, const std::string& what) {
  nlohmann::json values = options.is_none() ? nlohmann::json::object() : to_json(options, what);
  if (!values.is_object()) throw ConfigError(what + ": expected a dict of option names");
  const nlohmann::json keywords = to_json(kwargs, what);
  for (auto it = keywords.begin(); it != keywords.end(); ++it) values[it.key()] = it.value();
  return values;
}

}  // namespace

nlohmann::json merged_options_json(const py::object& options, const py::kwargs& kwargs, const std::string& what) {
  return merged_options(options, kwargs, what);
}

void bind_features(py::module_& m) {
  m.def(
      "logmel",
      [](const CArray<float>& samples, int sample_rate, py::object options, py::kwargs kwargs) {
        const auto opts = options_from_dict<audio::LogMelOptions>(merged_options(options, kwargs, "logmel"), "logmel");
        const auto map = map_1d(samples, "samples");
        audio::FeatureMatrix features;
        {
          py::gil_scoped_release release;
          const audio::LogMelExtractor extractor(opts, sample_rate);
          features = extractor.compute(map.data(), static_cast<std::size_t>(map.size()));
        }
        return to_numpy(std::move(features));
      },
      py::arg("samples"), py::arg("sample_rate"), py::arg("options") = py::none(),
      "Log mel-spectrogram (T x num_bands float32, natural log) of mono samples. Options (a dict and/or "
      "keyword arguments) are the config keys audio.* by name: num_bands, fps, frame_ms, window, fft_size, "
      "power, low_hz, high_hz, log_floor, pre_emphasis, padding; ConfigError naming the key as for a config "
      "file (logmel_options() lists them).");
  m.def(
      "onset_times",
      [](const CArray<float>& features, double fps, double power, py::object options, py::kwargs kwargs) {
        const auto opts = options_from_dict<audio::OnsetOptions>(merged_options(options, kwargs, "onset_times"),
                                                                 "onset_times");
        const audio::FeatureMatrix f = map_2d(features, "features");
        py::gil_scoped_release release;
        return audio::onset_times(f, fps, power, opts);
      },
      py::arg("features"), py::arg("fps") = 50.0, py::arg("power") = 1.0, py::arg("options") = py::none(),
      "Speech onsets (seconds) of log-mel features, as evaluate's beat consistency finds them; options: "
      "the config keys onset.* by name.");
  m.def(
      "speech_energy",
      [](const CArray<float>& features) {
        const audio::FeatureMatrix f = map_2d(features, "features");
        return to_numpy(metrics::speech_energy(f));
      },
      py::arg("features"), "Speech energy per frame: the mean of the log-mel bands (T values).");

  m.def("logmel_options", [] { return from_json(options_description<audio::LogMelOptions>()); },
        "The log-mel options (config keys audio.*): [{key, name, type, default, range, help}].");
  m.def("onset_options", [] { return from_json(options_description<audio::OnsetOptions>()); },
        "The onset options (config keys onset.*): [{key, name, type, default, range, help}].");
  m.def("realism_options", [] { return from_json(options_description<metrics::RealismOptions>()); },
        "The whole-take realism options (config keys evaluate.*): [{key, name, type, default, range, help}].");
  m.def("gesture_metrics_options", [] { return from_json(options_description<metrics::GestureMetricsOptions>()); },
        "The gesture metrics' options (config keys evaluate.*): [{key, name, type, default, range, help}].");
  m.def("predict_options", [] { return from_json(options_description<config::PredictOptions>()); },
        "The Model options (config keys predict.*): [{key, name, type, default, range, help}].");
}

}  // namespace gesturegru::python
