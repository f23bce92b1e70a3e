// train(): motion pretraining or speech-to-motion training, the library's run_training with the
// config layers of the executables (task defaults < resumed run's config.json < the configs given)
// and Ctrl-C handled as they handle SIGINT: the step in progress ends, checkpoint-latest.ckpt is
// written, and KeyboardInterrupt carries the trainer's message (how to resume).
#include <pybind11/stl.h>

#include <atomic>
#include <memory>
#include <ostream>
#include <sstream>
#include <streambuf>
#include <string>

#include "bindings.h"
#include "errors.h"
#include "json_convert.h"

#include "gesturegru/nn/tensor.h"
#include "gesturegru/config/cli.h"
#include "gesturegru/config/config.h"
#include "gesturegru/train/trainer.h"
#include "gesturegru/util/error.h"

namespace gesturegru::python {

namespace {

// The trainer's log and progress lines to a Python file object (sys.stderr), a line at a time,
// taking the GIL for each (the trainer runs with the GIL released).
class PythonLineBuffer : public std::streambuf {
 public:
  explicit PythonLineBuffer(py::object file) : file_(std::move(file)) {}
  ~PythonLineBuffer() override {
    if (!line_.empty()) {
      py::gil_scoped_acquire gil;
      emit();
    }
  }

 protected:
  int overflow(int c) override {
    if (c == traits_type::eof()) return 0;
    line_.push_back(static_cast<char>(c));
    if (c == '\n' || c == '\r') {
      py::gil_scoped_acquire gil;
      emit();
    }
    return c;
  }

 private:
  void emit() {
    try {
      file_.attr("write")(line_);
      file_.attr("flush")();
    } catch (py::error_already_set&) {
      // A closed or failing log file must not stop training.
    }
    line_.clear();
  }
  py::object file_;
  std::string line_;
};

train::Task parse_task(const std::string& task) {
  if (task == "speech") return train::Task::kSpeech;
  if (task == "motion") return train::Task::kMotion;
  throw ConfigError("train task '" + task + "': expected speech (train-speech2motion) or motion (pretrain-motion)");
}

}  // namespace

void bind_training(py::module_& m) {
  m.def(
      "train",
      [](py::object config, const std::string& task_name, py::object resume, py::object progress, py::object log) {
        const train::Task task = parse_task(task_name);
        config::ConfigLayers layers(train::task_defaults(task));
        std::string resume_dir;
        if (!resume.is_none()) {
          resume_dir = py::str(resume).cast<std::string>();
          layers.add_json(config::read_run_config(resume_dir), "'" + resume_dir + "/config.json'");
          layers.set("train.out", resume_dir, "resume");
        }
        py::list configs;
        if (py::isinstance<py::list>(config) || py::isinstance<py::tuple>(config)) {
          configs = py::list(config);
        } else if (!config.is_none()) {
          configs.append(config);
        }
        for (const auto& c : configs) {
          if (py::isinstance<py::dict>(c)) {
            layers.add_json(to_json(c, "train config"), "train config");
          } else {
            layers.add_file(py::str(c).cast<std::string>());  // a JSON config file, as --config
          }
        }
        const config::Config resolved = layers.resolve();

        std::atomic<bool> stop{false};
        std::unique_ptr<py::error_already_set> pending;  // raised by a callback or a signal handler
        std::unique_ptr<PythonLineBuffer> buffer;
        std::ostringstream discard;
        std::unique_ptr<std::ostream> log_stream;
        if (log.is_none()) log = py::module_::import("sys").attr("stderr");
        if (log.is(py::bool_(false))) {
          log_stream = std::make_unique<std::ostream>(discard.rdbuf());
        } else {
          buffer = std::make_unique<PythonLineBuffer>(log);
          log_stream = std::make_unique<std::ostream>(buffer.get());
        }
        train::TrainHooks hooks;
        hooks.log = log_stream.get();
        hooks.interrupt = &stop;
        // Ctrl-C reaches Python's handler between steps (the step itself runs without the GIL).
        hooks.after_step = [&](long long) {
          if (pending) return;
          py::gil_scoped_acquire gil;
          if (PyErr_CheckSignals() != 0) {
            pending = std::make_unique<py::error_already_set>();
            stop = true;
          }
        };
        if (!progress.is_none()) {
          hooks.on_record = [&](const nlohmann::json& record) {
            if (pending) return;
            py::gil_scoped_acquire gil;
            try {
              progress(from_json(record));
            } catch (py::error_already_set& e) {
              pending = std::make_unique<py::error_already_set>(std::move(e));
              stop = true;
            }
          };
        }
        nn::set_num_threads(resolved.train.threads);  // the process default, as the executables set it
        train::TrainResult result;
        try {
          py::gil_scoped_release release;
          result = train::run_training(resolved, task, resume_dir, hooks);
        } catch (const Interrupted& e) {
          if (pending && !pending->matches(PyExc_KeyboardInterrupt)) {
            pending->restore();  // the callback's own exception, raised after the checkpoint
            throw py::error_already_set();
          }
          throw;  // KeyboardInterrupt with the trainer's message (where the state is, how to resume)
        }
        if (pending) {
          pending->restore();  // raised after the last step: the run folder is complete
          throw py::error_already_set();
        }
        py::dict out;
        out["run_dir"] = result.run_dir;
        out["iterations"] = result.iterations;
        out["best_validation_mse"] = result.best_validation_mse;
        out["best_iteration"] = result.best_iteration;
        py::list records;
        for (const auto& r : result.records) records.append(from_json(r));
        out["records"] = records;
        return out;
      },
      py::arg("config"), py::arg("task") = "speech", py::arg("resume") = py::none(), py::arg("progress") = py::none(),
      py::arg("log") = py::none(),
      "Trains a model. config: a dict (nested or dotted config keys), a JSON config file path, or a list of them "
      "(later wins), over the task's defaults (task 'speech': train-speech2motion, 'motion': pretrain-motion). "
      "resume: a run folder to continue from its checkpoint-latest.ckpt (its config.json below `config`). "
      "progress: called with each train-log.jsonl record (a dict). log: a file object for the trainer's lines "
      "(default sys.stderr; False: none). Ctrl-C: checkpoint-latest.ckpt is written, then KeyboardInterrupt. "
      "Returns {run_dir, iterations, best_validation_mse, best_iteration, records}.");
}

}  // namespace gesturegru::python
