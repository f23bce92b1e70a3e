#include "gesturegru/train/trainer.h"

#include <gtest/gtest.h>

#include <csignal>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <sstream>

#include "common/test_util.h"
#include "common/tiny_model.h"
#include "gesturegru/corpus/synthetic.h"
#include "gesturegru/nn/float_mode.h"
#include "gesturegru/nn/tensor.h"
#include "gesturegru/model/checkpoint.h"
#include "gesturegru/model/trained_model.h"
#include "gesturegru/train/training_main.h"
#include "gesturegru/util/atomic_file.h"
#include "gesturegru/util/error.h"

namespace gesturegru::train {
namespace {

using nlohmann::json;
namespace fs = std::filesystem;

// One small synthetic corpus (4 takes of 12 s, one held out) shared by every test of the suite.
class TrainerTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    corpus_dir_ = new std::string((fs::temp_directory_path() / ("gesturegru-trainer-corpus-" +
                                                                std::to_string(::getpid())))
                                      .string());
    testing::write_tiny_corpus(*corpus_dir_, /*seed=*/3);
  }
  static void TearDownTestSuite() {
    std::error_code ec;
    fs::remove_all(*corpus_dir_, ec);
    delete corpus_dir_;
  }

  // A tiny model: 12 hidden units, 30 context frames, 6 predicted, checkpoints kept every 30 steps.
  static config::Config tiny_config(Task task, const std::string& out, int iterations = 60) {
    return testing::tiny_model_config(task, *corpus_dir_, out, iterations,
                                      {{"model.hidden", 12},
                                       {"train.batch_size", 4},
                                       {"train.eval_every", 10},
                                       {"train.checkpoint_every", 30}});
  }

  static TrainResult run(const config::Config& config, Task task, const std::string& resume = "", TrainHooks hooks = {}) {
    std::ostringstream log;
    hooks.log = &log;
    if (!hooks.interrupt) hooks.interrupt = &no_interrupt_;
    return run_training(config, task, resume, hooks);
  }

  // Records without the timing fields, which differ between runs.
  static std::vector<json> curve(const std::vector<json>& records) {
    std::vector<json> out;
    for (json r : records) {
      r.erase("seconds");
      r.erase("sequences_per_second");
      out.push_back(r);
    }
    return out;
  }

  static std::vector<json> read_log(const std::string& run_dir) {
    std::vector<json> records;
    std::ifstream in(run_dir + "/train-log.jsonl");
    std::string line;
    while (std::getline(in, line)) records.push_back(json::parse(line));
    return records;
  }

  // Hooks that raise `stop` after step `iteration`: an interrupt in the middle of a run.
  static TrainHooks stop_after(long long iteration, util::StopFlag& stop) {
    TrainHooks hooks;
    hooks.interrupt = &stop;
    hooks.after_step = [&stop, iteration](long long it) {
      if (it == iteration) stop = true;
    };
    return hooks;
  }

  static std::string* corpus_dir_;
  static std::atomic<bool> no_interrupt_;
};
std::string* TrainerTest::corpus_dir_ = nullptr;
std::atomic<bool> TrainerTest::no_interrupt_{false};

TEST_F(TrainerTest, MotionPretrainingLearnsAndWritesTheRunFolder) {
  testing::TempDir dir;
  const std::string out = dir.file("run");
  // 20 predicted frames (a horizon where repeating the last pose is clearly wrong), Adam.
  config::Config config = tiny_config(Task::kMotion, out, 300);
  config.model.decoder_steps = 20;
  config.train.batch_size = 8;
  config.train.eval_every = 20;
  config.optim.kind = nn::OptimizerKind::kAdam;
  config.optim.learning_rate = 0.01;
  const TrainResult result = run(config, Task::kMotion);
  EXPECT_EQ(result.iterations, 300);
  ASSERT_EQ(result.records.size(), 15u);
  for (const char* name : {"config.json", "normalisation.json", "train-log.jsonl", model::kBestCheckpoint, model::kLatestCheckpoint,
                           "checkpoint-0000030.ckpt", "checkpoint-0000300.ckpt"}) {
    EXPECT_TRUE(fs::exists(out + "/" + name)) << name;
  }
  // The log file holds the same records.
  EXPECT_EQ(curve(read_log(out)), curve(result.records));
  for (const auto& r : result.records) {
    for (const char* field :
         {"iteration", "learning_rate", "train_mse", "train_angle_loss", "validation_mse", "validation_angle_loss",
          "zero_velocity_mse", "zero_velocity_angle_loss", "mean_pose_mse", "mean_pose_angle_loss", "seconds",
          "sequences_per_second"}) {
      ASSERT_TRUE(r.contains(field)) << field << " missing in " << r.dump();
    }
    EXPECT_GT(r["zero_velocity_mse"].get<double>(), 0);
  }
  // Training loss goes down: the mean of the last three periods is well below the first period.
  const double first = result.records.front()["train_mse"].get<double>();
  double last = 0;
  for (std::size_t i = result.records.size() - 3; i < result.records.size(); ++i) {
    last += result.records[i]["train_mse"].get<double>() / 3;
  }
  EXPECT_LT(last, 0.7 * first) << "first period " << first << ", last periods " << last;

  // The best checkpoint is the record with the lowest validation MSE, and rebuilds alone.
  double best = 1e300;
  long long best_it = 0;
  for (const auto& r : result.records) {
    if (r["validation_mse"].get<double>() < best) {
      best = r["validation_mse"].get<double>();
      best_it = r["iteration"].get<long long>();
    }
  }
  EXPECT_EQ(result.best_iteration, best_it);
  const model::TrainedModel model = model::load_trained_model(out);
  EXPECT_EQ(model.iteration, best_it);
  EXPECT_EQ(model.model_config.arrangement, nn::Arrangement::kMotionPretrain);
  EXPECT_EQ(model.model_config.hidden, 12);
  EXPECT_EQ(model.motion_normalizer.model_dim(), model.model_config.motion_dim);
  EXPECT_EQ(model.representation->kind(), "expmap");
  EXPECT_EQ(model::load_trained_model(out, model::kLatestCheckpoint).iteration, 300);
  EXPECT_FALSE(fs::exists(out + "/checkpoint-0000020.ckpt"));

  // The run folder is not silently reused.
  EXPECT_THROW(run(tiny_config(Task::kMotion, out, 10), Task::kMotion), ConfigError);
}

// run_training_main stops on the flag the executable gives it (checkpoint-latest, exit 130) and
// leaves the process's SIGINT / SIGTERM handlers alone: the executables install them
// (src/cli/interrupt_signals.h).
TEST_F(TrainerTest, TrainingMainStopsOnTheGivenFlagAndInstallsNoSignalHandler) {
  const nn::ScopedThreadCount keep(nn::num_threads());  // run_training_main sets the process default
  struct sigaction int_before {}, term_before {}, int_after {}, term_after {};
  ASSERT_EQ(sigaction(SIGINT, nullptr, &int_before), 0);
  ASSERT_EQ(sigaction(SIGTERM, nullptr, &term_before), 0);
  testing::TempDir dir;
  const std::string out = dir.file("run");
  config::CommandLine cli("pretrain-motion", "test", task_defaults(Task::kMotion));
  std::vector<std::string> args = {"pretrain-motion", "--out", out};
  for (const std::string& s :
       {"corpus.folder=" + *corpus_dir_, std::string("model.hidden=12"), std::string("model.encoder_steps=30"),
        std::string("model.decoder_steps=6"), std::string("train.iterations=60"), std::string("train.batch_size=4"),
        std::string("train.eval_every=10"), std::string("train.eval_windows=4"), std::string("train.threads=1"),
        std::string("train.quiet=true")}) {
    args.push_back("--set");
    args.push_back(s);
  }
  std::vector<const char*> argv;
  for (const auto& a : args) argv.push_back(a.c_str());
  const util::StopFlag stop{true};  // as if the executable's handler had seen a signal before the start
  std::ostringstream cout_text, log;
  const int code = run_training_main(Task::kMotion, cli, static_cast<int>(argv.size()), argv.data(), cout_text, log,
                                     false, &stop);
  EXPECT_EQ(code, 130) << log.str();
  EXPECT_NE(log.str().find("interrupted after iteration 0"), std::string::npos) << log.str();
  EXPECT_EQ(model::load_trained_model(out, model::kLatestCheckpoint).iteration, 0);  // checked before the first step
  ASSERT_EQ(sigaction(SIGINT, nullptr, &int_after), 0);
  ASSERT_EQ(sigaction(SIGTERM, nullptr, &term_after), 0);
  EXPECT_EQ(int_after.sa_handler, int_before.sa_handler);
  EXPECT_EQ(term_after.sa_handler, term_before.sa_handler);
}

// train.threads reaches the model's layers; the process's default (nn::set_num_threads, the
// executables' to set) is left as it was.
TEST_F(TrainerTest, TrainingLeavesTheProcessThreadCountAlone) {
  const nn::ScopedThreadCount two(2);
  testing::TempDir dir;
  const config::Config config = tiny_config(Task::kMotion, dir.file("run"), 10);
  ASSERT_EQ(config.train.threads, 1);
  EXPECT_EQ(run(config, Task::kMotion).iterations, 10);
  EXPECT_EQ(nn::num_threads(), 2);
}

TEST_F(TrainerTest, ResumeReproducesTheUninterruptedCurve) {
  testing::TempDir dir;
  const std::string whole = dir.file("whole"), parts = dir.file("parts");
  config::Config config = tiny_config(Task::kSpeech, whole, 60);
  config.optim.kind = nn::OptimizerKind::kAdam;  // optimiser state must be restored too
  config.optim.learning_rate = 0.01;
  const TrainResult uninterrupted = run(config, Task::kSpeech);

  // Interrupt in the middle of an evaluation period (after step 27), then resume.
  config.train.out = parts;
  util::StopFlag stop{false};
  EXPECT_THROW(run(config, Task::kSpeech, "", stop_after(27, stop)), Interrupted);
  EXPECT_EQ(model::load_trained_model(parts, model::kLatestCheckpoint).iteration, 27);
  EXPECT_EQ(read_log(parts).size(), 2u);
  const TrainResult resumed = run(config, Task::kSpeech, parts);
  EXPECT_EQ(resumed.iterations, 60);
  EXPECT_EQ(curve(resumed.records), curve(uninterrupted.records));
  EXPECT_EQ(curve(read_log(parts)), curve(uninterrupted.records));

  // An incompatible resume (another model size) is refused and leaves the run's config alone.
  const std::string config_before = read_file(parts + "/config.json");
  config::Config other = config;
  other.model.hidden = 20;
  EXPECT_THROW(run(other, Task::kSpeech, parts), DataError);
  EXPECT_EQ(read_file(parts + "/config.json"), config_before);

  // The final weights are bit-identical.
  const model::Checkpoint a = model::read_checkpoint(whole + "/" + model::kLatestCheckpoint);
  const model::Checkpoint b = model::read_checkpoint(parts + "/" + model::kLatestCheckpoint);
  ASSERT_EQ(a.tensors.size(), b.tensors.size());
  for (std::size_t i = 0; i < a.tensors.size(); ++i) {
    EXPECT_EQ(a.tensors[i].values, b.tensors[i].values) << a.tensors[i].name;
  }
}

TEST_F(TrainerTest, DivergenceNamesTheIteration) {
  testing::TempDir dir;
  config::Config config = tiny_config(Task::kMotion, dir.file("run"), 40);
  config.optim.learning_rate = 1e30;
  config.optim.clip_global_norm = 0;
  try {
    run(config, Task::kMotion);
    FAIL() << "no divergence detected";
  } catch (const RuntimeFailure& e) {
    const std::string message = e.what();
    EXPECT_NE(message.find("diverged at iteration "), std::string::npos) << message;
    EXPECT_NE(message.find("no checkpoint was written yet"), std::string::npos) << message;
  }
  // Diverging after the first evaluation keeps its checkpoint.
  config.train.out = dir.file("later");
  config.optim.learning_rate = 0.05;
  // A finite run first, then a resume with a rate that diverges.
  config.train.iterations = 10;
  run(config, Task::kMotion);
  config.train.iterations = 40;
  config.optim.learning_rate = 1e30;
  config.optim.clip_global_norm = 0;
  try {
    run(config, Task::kMotion, config.train.out);
    FAIL() << "no divergence detected";
  } catch (const RuntimeFailure& e) {
    const std::string message = e.what();
    EXPECT_NE(message.find("diverged at iteration 1"), std::string::npos) << message;  // 11 or later
    EXPECT_NE(message.find(model::kLatestCheckpoint), std::string::npos) << message;
    EXPECT_NE(message.find("iteration 10)"), std::string::npos) << message;
  }
  EXPECT_EQ(model::load_trained_model(config.train.out, model::kLatestCheckpoint).iteration, 10);
}

TEST_F(TrainerTest, InitDecoderCopiesAndFreezeKeepsTheDecoder) {
  testing::TempDir dir;
  const std::string pretrain = dir.file("pretrain");
  run(tiny_config(Task::kMotion, pretrain, 20), Task::kMotion);
  const model::TrainedModel pretrained = model::load_trained_model(pretrain);

  // Deep speech model, decoder from pretraining, frozen.
  config::Config config = tiny_config(Task::kSpeech, dir.file("frozen"), 20);
  config.model.arrangement = nn::Arrangement::kSpeechDeep;
  config.train.init_decoder = pretrain;
  config.train.freeze = {"decoder"};
  run(config, Task::kSpeech);
  const model::TrainedModel frozen = model::load_trained_model(config.train.out, model::kLatestCheckpoint);
  int decoder_tensors = 0, changed_others = 0;
  for (const auto& t : frozen.checkpoint.tensors) {
    if (t.name.rfind("param/", 0) != 0) continue;
    const model::TensorData* before = pretrained.checkpoint.find(t.name);
    if (t.name.rfind("param/decoder.", 0) == 0) {
      ASSERT_NE(before, nullptr) << t.name;
      EXPECT_EQ(t.values, before->values) << t.name << " changed although frozen";
      ++decoder_tensors;
    } else {
      ++changed_others;
    }
  }
  EXPECT_GE(decoder_tensors, 6);   // GRU (4) + output projection (2)
  EXPECT_GE(changed_others, 8);    // encoder and middle GRUs were trained
  // The speech run took over the pretrained representation and motion statistics.
  EXPECT_EQ(frozen.motion_normalizer.to_json(), pretrained.motion_normalizer.to_json());
  EXPECT_EQ(frozen.representation->to_json(), pretrained.representation->to_json());

  // Not frozen: copied at the start, then trained (differs from the pretrained weights).
  config::Config unfrozen = tiny_config(Task::kSpeech, dir.file("unfrozen"), 10);
  unfrozen.train.init_decoder = pretrain;
  run(unfrozen, Task::kSpeech);
  const model::TrainedModel trained = model::load_trained_model(unfrozen.train.out, model::kLatestCheckpoint);
  EXPECT_NE(trained.checkpoint.find("param/decoder.out.W")->values,
            pretrained.checkpoint.find("param/decoder.out.W")->values);

  // Incompatible: other hidden size, other representation options.
  config::Config wider = tiny_config(Task::kSpeech, dir.file("wider"), 10);
  wider.model.hidden = 16;
  wider.train.init_decoder = pretrain;
  EXPECT_THROW(run(wider, Task::kSpeech), DataError);
  config::Config other_rep = tiny_config(Task::kSpeech, dir.file("other-rep"), 10);
  other_rep.motion.root_position = "none";
  other_rep.train.init_decoder = pretrain;
  try {
    run(other_rep, Task::kSpeech);
    FAIL() << "different representation accepted";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("motion.root_position"), std::string::npos) << e.what();
  }
  config::Config missing = tiny_config(Task::kSpeech, dir.file("missing"), 10);
  missing.train.init_decoder = dir.file("no-such-run");
  EXPECT_THROW(run(missing, Task::kSpeech), DataError);
}

TEST_F(TrainerTest, ResumeFromACheckpointWithHeaderFieldsOfTheWrongTypeIsBadData) {
  testing::TempDir dir;
  config::Config config = tiny_config(Task::kMotion, dir.file("run"), 10);
  run(config, Task::kMotion);
  const std::string latest = config.train.out + "/" + model::kLatestCheckpoint;
  const std::string good = read_file(latest);
  config.train.iterations = 20;
  // Each edit keeps the checksum valid (the checkpoint is written again), so only the header's
  // interpretation can reject it. nlohmann::json's type_error / out_of_range must not escape.
  const std::vector<std::pair<std::string, std::function<void(json&)>>> edits = {
      {"task is a number", [](json& h) { h["task"] = 3; }},
      {"no optimizer", [](json& h) { h.erase("optimizer"); }},
      {"optimizer kind is a number", [](json& h) { h["optimizer"]["kind"] = 1; }},
      {"step_count is a string", [](json& h) { h["optimizer"]["step_count"] = "ten"; }},
      {"rng state is a number", [](json& h) { h["rng"]["train"] = 5; }},
      {"no progress", [](json& h) { h.erase("progress"); }},
      {"iteration is a string", [](json& h) { h["iteration"] = "ten"; }},
      {"hidden beyond int", [](json& h) { h["model"]["hidden"] = 1099511627788ULL; }},
  };
  for (const auto& [name, edit] : edits) {
    model::Checkpoint c = model::decode_checkpoint(good, latest);
    edit(c.header);
    model::write_checkpoint(latest, c);
    try {
      run(config, Task::kMotion, config.train.out);
      ADD_FAILURE() << name << ": resumed";
    } catch (const DataError& e) {
      EXPECT_NE(std::string(e.what()).find(latest), std::string::npos) << name << ": " << e.what();
    } catch (const std::exception& e) {
      ADD_FAILURE() << name << ": not a DataError: " << e.what();
    }
  }
  write_file_atomically(latest, good);
  EXPECT_EQ(run(config, Task::kMotion, config.train.out).iterations, 20);
}

TEST_F(TrainerTest, ConfigProblemsStopBeforeTraining) {
  testing::TempDir dir;
  // Unwritable output: a file where the folder should be.
  const std::string blocker = dir.file("file");
  std::ofstream(blocker) << "x";
  config::Config config = tiny_config(Task::kMotion, blocker + "/run", 10);
  try {
    run(config, Task::kMotion);
    FAIL() << "unwritable run folder accepted";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("train.out"), std::string::npos) << e.what();
  }
  // Wrong arrangement for the task, speech without audio.
  config::Config wrong = tiny_config(Task::kMotion, dir.file("wrong"), 10);
  EXPECT_THROW(run(wrong, Task::kSpeech), ConfigError);
  config::Config no_audio = tiny_config(Task::kSpeech, dir.file("no-audio"), 10);
  no_audio.corpus.audio = false;
  EXPECT_THROW(run(no_audio, Task::kSpeech), ConfigError);
}

}  // namespace
}  // namespace gesturegru::train

namespace gesturegru::train {
namespace {

// nn.flush_denormals: during training every thread of the model's OpenMP team runs with FTZ + DAZ
// (its arithmetic flushes subnormals), and with the key off none does; the caller's mode is
// restored afterwards.
TEST_F(TrainerTest, EveryWorkerThreadFlushesSubnormalsDuringTraining) {
  if (!nn::float_mode_supported()) GTEST_SKIP() << "no MXCSR on this CPU: nothing to set";
  for (const bool flush : {true, false}) {
    SCOPED_TRACE(flush ? "nn.flush_denormals true" : "nn.flush_denormals false");
    const testing::TempDir dir;
    config::ConfigLayers layers(task_defaults(Task::kSpeech));
    layers.add_json(config::config_to_json(tiny_config(Task::kSpeech, dir.file("run"), 4)), "tiny");
    layers.set("train.threads", 2, "test");
    layers.set("nn.flush_denormals", flush, "test");
    const nn::FloatMode before = nn::float_mode();
    int checked = 0;
    TrainHooks hooks;
    hooks.after_step = [&](long long) {
      const std::vector<nn::FloatMode> modes = nn::team_float_modes(2);
      const std::vector<bool> flushes = nn::team_flushes_subnormals(2);
      ASSERT_EQ(modes.size(), 2u);
      for (std::size_t t = 0; t < modes.size(); ++t) {
        EXPECT_EQ(modes[t].flushing(), flush) << "thread " << t;
        EXPECT_EQ(flushes[t], flush) << "thread " << t;
      }
      ++checked;
    };
    run(layers.resolve(), Task::kSpeech, "", hooks);
    EXPECT_EQ(checked, 4);
    EXPECT_EQ(nn::float_mode(), before);
  }
}

}  // namespace
}  // namespace gesturegru::train

namespace gesturegru::train {
namespace {

// train.chain_windows: speech training only; a chain of K windows needs Te + (K-1) To frames of a
// take (the 12 s takes hold 599 frames at 50 fps: 30 + 94*6 = 594 fits, 96 windows (600) do not).
TEST_F(TrainerTest, ChainedWindowsNeedSpeechAndTakesLongEnoughForTheChain) {
  const testing::TempDir dir;
  {
    config::ConfigLayers layers(task_defaults(Task::kMotion));
    layers.add_json(config::config_to_json(tiny_config(Task::kMotion, dir.file("motion"), 2)), "tiny");
    layers.set("train.chain_windows", 2, "test");
    try {
      run(layers.resolve(), Task::kMotion);
      FAIL() << "motion pretraining accepted train.chain_windows";
    } catch (const ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find("train.chain_windows"), std::string::npos) << e.what();
    }
  }
  for (const int K : {95, 96}) {
    config::ConfigLayers layers(task_defaults(Task::kSpeech));
    layers.add_json(config::config_to_json(tiny_config(Task::kSpeech, dir.file("speech" + std::to_string(K)), 2)), "tiny");
    layers.set("train.chain_windows", K, "test");
    layers.set("train.eval_every", 1, "test");
    if (K == 95) {
      const TrainResult result = run(layers.resolve(), Task::kSpeech);
      ASSERT_EQ(result.records.size(), 2u);
      EXPECT_TRUE(std::isfinite(result.records.back()["train_mse"].get<double>()));
    } else {
      EXPECT_THROW(run(layers.resolve(), Task::kSpeech), DataError) << "a chain longer than every take";
    }
  }
}

// The training keys beyond the paper (docs/realism.md): train.best_by whole_takes chooses
// checkpoint-best by the validation takes predicted whole (every record carries their numbers and
// the criterion), train.fixed_validation evaluates the same windows every time, and
// train.rest_windows / train.velocity_loss change the training (not the validation windows).
TEST_F(TrainerTest, WholeTakeChoiceFixedValidationRestWindowsAndVelocityLoss) {
  const testing::TempDir dir;
  auto config = [&](const std::string& name, const json& overrides) {
    config::ConfigLayers layers(task_defaults(Task::kSpeech));
    layers.add_json(config::config_to_json(tiny_config(Task::kSpeech, dir.file(name), 40)), "tiny");
    for (auto it = overrides.begin(); it != overrides.end(); ++it) layers.set(it.key(), it.value(), "test");
    return layers.resolve();
  };
  const TrainResult whole = run(config("whole", {{"train.best_by", "whole_takes"}, {"train.fixed_validation", true}}),
                                Task::kSpeech);
  ASSERT_EQ(whole.records.size(), 4u);
  double lowest = std::numeric_limits<double>::infinity();
  long long lowest_at = 0;
  for (const json& r : whole.records) {
    ASSERT_TRUE(r.contains("validation_whole_takes")) << r.dump();
    const json& w = r["validation_whole_takes"];
    const double score = w["score"].get<double>();
    EXPECT_NEAR(score, w["speed_hellinger"].get<double>() + 10 * (1 - w["in_range_rate"].get<double>()), 1e-12);
    EXPECT_EQ(r["best_criterion"].get<double>(), score);
    if (score < lowest) {
      lowest = score;
      lowest_at = r["iteration"].get<long long>();
    }
  }
  EXPECT_EQ(whole.best_iteration, lowest_at);
  EXPECT_EQ(model::load_trained_model(dir.file("whole")).iteration, lowest_at);
  // Fixed validation: a model that does not change (learning rate 1e-30) scores the same windows alike.
  const TrainResult still = run(config("still", {{"train.fixed_validation", true}, {"optim.learning_rate", 1e-30}}),
                                Task::kSpeech);
  ASSERT_EQ(still.records.size(), 4u);
  for (const json& r : still.records) {
    EXPECT_EQ(r["validation_mse"].get<double>(), still.records[0]["validation_mse"].get<double>());
    EXPECT_FALSE(r.contains("validation_whole_takes"));
  }
  const TrainResult drawn = run(config("drawn", {{"optim.learning_rate", 1e-30}}), Task::kSpeech);
  EXPECT_NE(drawn.records[0]["validation_mse"].get<double>(), drawn.records[1]["validation_mse"].get<double>())
      << "windows drawn anew should differ between evaluations";
  // Rest windows and the velocity term change the training curve, not the first validation.
  const TrainResult plain = run(config("plain", {}), Task::kSpeech);
  const TrainResult rest = run(config("rest", {{"train.rest_windows", 0.5}}), Task::kSpeech);
  const TrainResult velocity = run(config("velocity", {{"train.velocity_loss", 50.0}}), Task::kSpeech);
  for (const TrainResult* other : {&rest, &velocity}) {
    ASSERT_EQ(other->records.size(), plain.records.size());
    EXPECT_NE(other->records.back()["train_mse"].get<double>(), plain.records.back()["train_mse"].get<double>());
    EXPECT_TRUE(std::isfinite(other->records.back()["train_mse"].get<double>()));
  }
}


// train.adversarial_loss: the critic is trained beside the model (its scores in every record),
// changes the model's training, and a resumed run
// continues the critic and its Adam state exactly; a checkpoint without a critic is refused.
TEST_F(TrainerTest, AdversarialCriticTrainsResumesAndIsRequiredOnResume) {
  testing::TempDir dir;
  config::Config config = tiny_config(Task::kSpeech, dir.file("plain"), 60);
  config.optim.kind = nn::OptimizerKind::kAdam;
  config.optim.learning_rate = 0.01;
  const TrainResult plain = run(config, Task::kSpeech);
  config.train.adversarial_loss = 1.0;
  config.train.critic_hidden = 8;
  config.train.critic_learning_rate = 0.01;
  config.train.out = dir.file("whole");
  const TrainResult adversarial = run(config, Task::kSpeech);
  ASSERT_EQ(adversarial.records.size(), plain.records.size());
  EXPECT_NE(adversarial.records.back()["train_mse"].get<double>(), plain.records.back()["train_mse"].get<double>());
  EXPECT_FALSE(plain.records.back().contains("critic_recorded_score"));
  const json& last = adversarial.records.back();
  ASSERT_TRUE(last.contains("critic_recorded_score")) << last.dump();
  EXPECT_TRUE(std::isfinite(last["critic_recorded_score"].get<double>())) << last.dump();
  EXPECT_NE(last["critic_recorded_score"].get<double>(), last["critic_predicted_score"].get<double>()) << last.dump();

  config.train.out = dir.file("parts");
  util::StopFlag stop{false};
  EXPECT_THROW(run(config, Task::kSpeech, "", stop_after(27, stop)), Interrupted);
  const TrainResult resumed = run(config, Task::kSpeech, dir.file("parts"));
  EXPECT_EQ(curve(resumed.records), curve(adversarial.records));
  const model::Checkpoint a = model::read_checkpoint(dir.file("whole") + "/" + model::kLatestCheckpoint);
  const model::Checkpoint b = model::read_checkpoint(dir.file("parts") + "/" + model::kLatestCheckpoint);
  ASSERT_NE(a.find("critic/param/critic.gru.W_hh"), nullptr);
  ASSERT_EQ(a.tensors.size(), b.tensors.size());
  for (std::size_t i = 0; i < a.tensors.size(); ++i) {
    EXPECT_EQ(a.tensors[i].values, b.tensors[i].values) << a.tensors[i].name;
  }

  // Continuing a run trained without the critic, with it, would start an untrained critic midway.
  config::Config without = config;
  without.train.adversarial_loss = 0;
  without.train.out = dir.file("without");
  without.train.iterations = 30;
  run(without, Task::kSpeech);
  config.train.out = dir.file("without");
  try {
    run(config, Task::kSpeech, dir.file("without"));
    ADD_FAILURE() << "expected DataError";
  } catch (const DataError& e) {
    EXPECT_NE(std::string(e.what()).find("has no critic"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace gesturegru::train
