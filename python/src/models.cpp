// Models: a trained speech-to-motion model (predict::Predictor over model::load_trained_model, as the
// predict executable builds it) and its streaming form (predict::StreamPredictor).
#include <pybind11/stl.h>

#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "arrays.h"
#include "bindings.h"
#include "errors.h"
#include "json_convert.h"

#include "gesturegru/audio/audio_file.h"
#include "gesturegru/audio/logmel.h"
#include "gesturegru/motion/expmap_representation.h"
#include "gesturegru/config/config.h"
#include "gesturegru/predict/predictor.h"
#include "gesturegru/predict/stream_predictor.h"
#include "gesturegru/model/trained_model.h"

namespace gesturegru::python {

nlohmann::json merged_options_json(const py::object& options, const py::kwargs& kwargs, const std::string& what);

namespace {

// One loaded model. The predictor's network keeps workspaces, so one call computes at a time
// (`busy`, taken with the GIL released).
class Model {
 public:
  Model(const std::string& path, const std::string& checkpoint, int threads, const nlohmann::json& predict_options)
      : options_(options_from_dict<config::PredictOptions>(predict_options, "Model options")) {
    const char* preferred = nullptr;
    if (checkpoint == "best") {
      preferred = model::kBestCheckpoint;
    } else if (checkpoint == "latest") {
      preferred = model::kLatestCheckpoint;
    } else {
      throw ConfigError("Model checkpoint '" + checkpoint + "': expected best or latest (a run folder's "
                        "checkpoint-best.ckpt or checkpoint-latest.ckpt; a .ckpt path is read as it is)");
    }
    predictor_ = std::make_unique<predict::Predictor>(model::load_trained_model(path, preferred), options_,
                                                    metrics::RealismOptions{}, nn::NumericsOptions{}, threads);
  }

  const model::TrainedModel& trained() const { return predictor_->model(); }
  predict::Predictor& predictor() { return *predictor_; }
  std::mutex& busy() { return busy_; }
  const config::PredictOptions& options() const { return options_; }

  // Log-mel features with the model's audio options, as predict computes them.
  audio::FeatureMatrix features(const float* samples, std::size_t count, int sample_rate, const std::string& name) {
    audio::AudioClip clip;
    clip.path = name;
    clip.sample_rate = sample_rate;
    clip.samples.assign(samples, samples + count);
    const audio::LogMelExtractor extractor(trained().config.audio, sample_rate);
    return extractor.compute(clip);
  }

  const motion::ExpmapRepresentation& expmap(const char* what) const {
    const auto* e = dynamic_cast<const motion::ExpmapRepresentation*>(trained().representation.get());
    if (!e) throw ConfigError(std::string(what) + ": the model's representation is '" +
                              trained().representation->kind() + "', not a BVH skeleton (expmap)");
    return *e;
  }

  motion::FrameMatrix checked_frames(const CArray<float>& frames) const {
    const auto map = map_2d(frames, "frames");
    if (map.cols() != trained().representation->dim()) {
      throw DataError("frames: " + std::to_string(map.cols()) + " columns, the model's representation has " +
                      std::to_string(trained().representation->dim()));
    }
    return map;
  }

 private:
  config::PredictOptions options_;
  std::unique_ptr<predict::Predictor> predictor_;
  std::mutex busy_;
};

// Frames of a stream collected between two calls.
class CollectingSink : public predict::MotionSink {
 public:
  void write(const motion::FrameMatrix& frames, long long) override {
    if (frames.rows() == 0) return;
    const Eigen::Index old = collected.rows();
    collected.conservativeResize(old + frames.rows(), frames.cols());
    collected.bottomRows(frames.rows()) = frames;
  }
  motion::FrameMatrix collected;
};

class Stream {
 public:
  Stream(Model& model, int sample_rate) : model_(model), dim_(model.trained().representation->dim()) {
    stream_ = std::make_unique<predict::StreamPredictor>(model.predictor(), sample_rate);
  }

  py::array push(const CArray<float>& samples) {
    const auto map = map_1d(samples, "samples");
    CollectingSink sink;
    sink.collected.resize(0, dim_);
    {
      py::gil_scoped_release release;
      std::lock_guard<std::mutex> lock(model_.busy());
      stream_->push(map.data(), static_cast<std::size_t>(map.size()), sink);
    }
    return to_numpy(std::move(sink.collected));
  }

  py::array finish() {
    CollectingSink sink;
    sink.collected.resize(0, dim_);
    {
      py::gil_scoped_release release;
      std::lock_guard<std::mutex> lock(model_.busy());
      stream_->finish(sink);
    }
    return to_numpy(std::move(sink.collected));
  }

  const predict::StreamPredictor& state() const { return *stream_; }

 private:
  Model& model_;
  int dim_ = 0;
  std::unique_ptr<predict::StreamPredictor> stream_;
};

}  // namespace

void bind_models(py::module_& m) {
  py::class_<Model>(m, "Model",
                    "A trained speech-to-motion model, loaded from a run folder (its checkpoint-best.ckpt) or a "
                    "checkpoint file; predicts as the predict executable does.")
      .def(py::init([](const std::string& path, const std::string& checkpoint, int threads, py::object options,
                       py::kwargs kwargs) {
             const nlohmann::json values = merged_options_json(options, kwargs, "Model options");
             py::gil_scoped_release release;
             return std::make_unique<Model>(path, checkpoint, threads, values);
           }),
           py::arg("path"), py::arg("checkpoint") = "best", py::arg("threads") = 0, py::arg("options") = py::none(),
           "path: run folder or .ckpt; checkpoint: best or latest (run folders); threads: 0 = all (train.threads); "
           "options (dict and/or keyword arguments): the config keys predict.* by name (hop, join, batch, "
           "encode_batch, format, fps, seed_pose, ...). DataError naming the checkpoint; ConfigError naming the key.")
      .def_property_readonly("path", [](Model& s) { return s.trained().path; })
      .def_property_readonly("iteration", [](Model& s) { return s.trained().iteration; })
      .def_property_readonly("fps", [](Model& s) { return s.predictor().model_fps(); }, "the model's frame rate")
      .def_property_readonly("output_fps", [](Model& s) { return s.predictor().output_fps(); },
                             "predict.fps, or the model's rate")
      .def_property_readonly("columns", [](Model& s) { return s.trained().representation->column_names(); })
      .def_property_readonly("representation", [](Model& s) { return s.trained().representation->kind(); })
      .def_property_readonly("config", [](Model& s) { return from_json(config::config_to_json(s.trained().config)); },
                             "the run's resolved config (nested dict)")
      .def_property_readonly("audio_options",
                             [](Model& s) { return from_json(s.trained().config.audio.to_json()); },
                             "the log-mel options the model was trained with (audio.*)")
      .def_property_readonly("pose_range",
                             [](Model& s) -> py::object {
                               const auto& r = s.trained().pose_range;
                               return r ? from_json(r->to_json()) : py::none();
                             },
                             "the training takes' pose range (realism's in-range test), or None")
      .def_property_readonly("joint_names",
                             [](Model& s) {
                               std::vector<std::string> names;
                               for (const auto& j : s.expmap("joint_names").skeleton().joints) names.push_back(j.name);
                               return names;
                             })
      .def(
          "features",
          [](Model& s, const CArray<float>& samples, int sample_rate) {
            const auto map = map_1d(samples, "samples");
            audio::FeatureMatrix f;
            {
              py::gil_scoped_release release;
              f = s.features(map.data(), static_cast<std::size_t>(map.size()), sample_rate, "audio");
            }
            return to_numpy(std::move(f));
          },
          py::arg("samples"), py::arg("sample_rate"), "Log-mel features with the model's audio options (T x bands).")
      .def(
          "predict",
          [](Model& s, const CArray<float>& samples, int sample_rate, const std::string& name) {
            const auto map = map_1d(samples, "samples");
            motion::FrameMatrix frames;
            {
              py::gil_scoped_release release;
              std::lock_guard<std::mutex> lock(s.busy());
              const audio::FeatureMatrix f = s.features(map.data(), static_cast<std::size_t>(map.size()), sample_rate, name);
              frames = s.predictor().predict(f, name);
            }
            return to_numpy(std::move(frames));
          },
          py::arg("samples"), py::arg("sample_rate"), py::arg("name") = "audio",
          "Motion for mono speech samples: T x D float32 frames at the model rate (T = log-mel frames), the numbers "
          "predict writes (.npy) for the file alone, bit for bit. `name` names the input in errors.")
      .def(
          "predict_features",
          [](Model& s, const CArray<float>& features, const std::string& name) {
            const audio::FeatureMatrix f = map_2d(features, "features");
            motion::FrameMatrix frames;
            {
              py::gil_scoped_release release;
              std::lock_guard<std::mutex> lock(s.busy());
              frames = s.predictor().predict(f, name);
            }
            return to_numpy(std::move(frames));
          },
          py::arg("features"), py::arg("name") = "features",
          "Motion for log-mel features (T x bands, as features() computes them; not normalised).")
      .def(
          "predict_features_batch",
          [](Model& s, const std::vector<CArray<float>>& features, py::object names) {
            std::vector<audio::FeatureMatrix> rows(features.size());
            std::vector<std::string> labels;
            for (std::size_t i = 0; i < features.size(); ++i) {
              rows[i] = map_2d(features[i], "features[" + std::to_string(i) + "]");
              labels.push_back("features[" + std::to_string(i) + "]");
            }
            if (!names.is_none()) labels = names.cast<std::vector<std::string>>();
            if (labels.size() != rows.size()) throw ConfigError("predict_features_batch: one name per features array");
            std::vector<motion::FrameMatrix> frames;
            {
              py::gil_scoped_release release;
              std::vector<const audio::FeatureMatrix*> pointers;
              for (const auto& r : rows) pointers.push_back(&r);
              std::lock_guard<std::mutex> lock(s.busy());
              frames = s.predictor().predict(pointers, labels);
            }
            py::list out;
            for (auto& f : frames) out.append(to_numpy(std::move(f)));
            return out;
          },
          py::arg("features"), py::arg("names") = py::none(),
          "predict_features of several feature arrays as the rows of one batch (as evaluate predicts its takes).")
      .def(
          "predict_file",
          [](Model& s, const std::string& path) {
            motion::FrameMatrix frames;
            {
              py::gil_scoped_release release;
              const audio::AudioClip clip = audio::read_audio(path);
              std::lock_guard<std::mutex> lock(s.busy());
              const audio::LogMelExtractor extractor(s.trained().config.audio, clip.sample_rate);
              frames = s.predictor().predict(extractor.compute(clip), path);
            }
            return to_numpy(std::move(frames));
          },
          py::arg("path"), "predict() of a sound file; DataError naming the file.")
      .def(
          "predict_batch",
          [](Model& s, const std::vector<CArray<float>>& clips, int sample_rate) {
            std::vector<audio::FeatureMatrix> features(clips.size());
            std::vector<std::string> names;
            std::vector<motion::FrameMatrix> frames;
            std::vector<Eigen::Map<const Eigen::VectorXf>> maps;
            for (std::size_t i = 0; i < clips.size(); ++i) {
              maps.push_back(map_1d(clips[i], "clip " + std::to_string(i)));
              names.push_back("clip " + std::to_string(i));
            }
            {
              py::gil_scoped_release release;
              std::vector<const audio::FeatureMatrix*> rows;
              for (std::size_t i = 0; i < clips.size(); ++i) {
                features[i] = s.features(maps[i].data(), static_cast<std::size_t>(maps[i].size()), sample_rate, names[i]);
                rows.push_back(&features[i]);
              }
              std::lock_guard<std::mutex> lock(s.busy());
              frames = s.predictor().predict(rows, names);
            }
            py::list out;
            for (auto& f : frames) out.append(to_numpy(std::move(f)));
            return out;
          },
          py::arg("clips"), py::arg("sample_rate"),
          "Several clips run together as the rows of one batch (as predict runs a group of predict.batch files: "
          "the same group in the same order gives its numbers); one frames array per clip.")
      .def(
          "write",
          [](Model& s, const CArray<float>& frames, const std::string& path, const std::string& source) {
            const motion::FrameMatrix f = s.checked_frames(frames);
            py::gil_scoped_release release;
            return s.predictor().write(f, path, source);
          },
          py::arg("frames"), py::arg("path"), py::arg("source") = "",
          "Writes model-rate frames as predict does: predict.format (bvh, c3d, npy) at predict.fps, atomically. "
          "Returns the frame count written.")
      .def(
          "to_bvh",
          [](Model& s, const CArray<float>& frames) {
            const motion::FrameMatrix f = s.checked_frames(frames);
            const auto& e = s.expmap("to_bvh");
            py::gil_scoped_release release;
            return e.decode(f, s.predictor().model_fps());
          },
          py::arg("frames"), "Model-rate frames as a Bvh take on the training skeleton.")
      .def(
          "from_bvh",
          [](Model& s, const motion::BvhMotion& take) {
            motion::FrameMatrix f;
            {
              const auto& e = s.expmap("from_bvh");
              py::gil_scoped_release release;
              f = e.encode(take, s.predictor().model_fps(), "Bvh");
            }
            return to_numpy(std::move(f));
          },
          py::arg("bvh"), "A take on the training skeleton as model frames (e.g. a recording to compare with).")
      .def(
          "positions",
          [](Model& s, const CArray<float>& frames) {
            const motion::FrameMatrix f = s.checked_frames(frames);
            Eigen::MatrixXd p;
            {
              py::gil_scoped_release release;
              p = metrics::root_relative_positions(f, *s.trained().representation, s.predictor().model_fps());
            }
            return to_numpy(std::move(p));
          },
          py::arg("frames"),
          "F x 3J root-relative joint positions (forward kinematics) of model frames: what the metrics score.")
      .def(
          "stream", [](Model& s, int sample_rate) { return std::make_unique<Stream>(s, sample_rate); },
          py::arg("sample_rate"), py::keep_alive<0, 1>(),
          "A streaming predictor: push(samples) returns the frames that became final.")
      .def("__repr__", [](Model& s) {
        return "<gesturegru.Model " + s.trained().path + ", iteration " + std::to_string(s.trained().iteration) + ">";
      });

  py::class_<Stream>(m, "Stream",
                     "Speech to motion while the speech arrives (docs/predict.md, 'Streaming'): the frames equal "
                     "Model.predict of the whole clip with encode_batch=1, bit for bit.")
      .def("push", &Stream::push, py::arg("samples"),
           "Mono samples; returns the newly final frames (N x D float32, possibly 0 rows).")
      .def("finish", &Stream::finish, "The end of the audio: returns the remaining frames.")
      .def_property_readonly("frames_written", [](const Stream& s) { return s.state().frames_written(); })
      .def_property_readonly("windows_run", [](const Stream& s) { return s.state().windows_run(); })
      .def_property_readonly("finished", [](const Stream& s) { return s.state().finished(); });
}

}  // namespace gesturegru::python
