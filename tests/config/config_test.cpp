#include "gesturegru/config/config.h"

#include <gtest/gtest.h>

#include <fstream>
#include <sstream>

#include "common/test_util.h"
#include "gesturegru/util/error.h"

namespace gesturegru::config {
namespace {

using nlohmann::json;

void write_text(const std::string& path, const std::string& text) {
  std::ofstream out(path);
  out << text;
}

// Runs `f` and returns the ConfigError message ("" when nothing or something else was thrown).
template <class F>
std::string config_error(F&& f) {
  try {
    f();
  } catch (const ConfigError& e) {
    return e.what();
  } catch (const std::exception& e) {
    return std::string("other exception: ") + e.what();
  }
  return "";
}

TEST(Config, EveryKeyHasHelpAndRoundTripsItsDefault) {
  const Config defaults;
  ASSERT_FALSE(config_keys().empty());
  for (const auto& spec : config_keys()) {
    EXPECT_FALSE(spec.help.empty()) << spec.key;
    EXPECT_NE(spec.key.find('.'), std::string::npos) << spec.key;
    const json value = spec.get(defaults);
    EXPECT_NO_THROW(check_value(spec, value, "test")) << spec.key << " default " << value.dump();
  }
  // Writing the defaults and reading them back gives the same JSON.
  EXPECT_EQ(config_to_json(config_from_json(config_to_json(defaults), "round trip")), config_to_json(defaults));
}

TEST(Config, PrecedenceDefaultsFilesSetFlags) {
  testing::TempDir dir;
  const std::string first = dir.file("first.json"), second = dir.file("second.json");
  write_text(first, R"({"comment": "doc", "train": {"iterations": 500, "batch_size": 4, "eval_every": 7}})");
  write_text(second, R"({"train.iterations": 600, "train": {"seed": 9}})");

  const Config defaults;
  ConfigLayers layers(json{{"train", {{"eval_windows", 3}}}});
  EXPECT_EQ(layers.resolve().train.eval_windows, 3);  // task defaults over struct defaults
  layers.add_file(first);
  layers.add_file(second);
  layers.add_assignment("train.batch_size=5");
  layers.add_assignment("train.seed = 11");
  layers.set("train.seed", 12, "--seed");
  const Config c = layers.resolve();
  EXPECT_EQ(c.train.iterations, 600);  // later file wins
  EXPECT_EQ(c.train.batch_size, 5);    // --set over files
  EXPECT_EQ(c.train.eval_every, 7);    // from the first file only
  EXPECT_EQ(c.train.seed, 12);         // typed flag over --set
  EXPECT_EQ(c.train.eval_windows, 3);
  EXPECT_EQ(c.optim.clip_global_norm, defaults.optim.clip_global_norm);
}

TEST(Config, SetParsesEachType) {
  ConfigLayers layers;
  layers.add_assignment("train.quiet=true");
  layers.add_assignment("optim.clip_global_norm=2.5");
  layers.add_assignment("train.freeze=decoder, encoder");
  layers.add_assignment("motion.joints=[\"Hips\",\"Spine\"]");
  layers.add_assignment("train.out=/tmp/a=b");  // only the first '=' separates
  layers.add_assignment("optim.kind=adam");
  layers.add_assignment("model.arrangement=speech_deep");
  const Config c = layers.resolve();
  EXPECT_TRUE(c.train.quiet);
  EXPECT_DOUBLE_EQ(c.optim.clip_global_norm, 2.5);
  EXPECT_EQ(c.train.freeze, (std::vector<std::string>{"decoder", "encoder"}));
  EXPECT_EQ(c.motion.joints, (std::vector<std::string>{"Hips", "Spine"}));
  EXPECT_EQ(c.train.out, "/tmp/a=b");
  EXPECT_EQ(c.optim.kind, nn::OptimizerKind::kAdam);
  EXPECT_EQ(c.model.arrangement, nn::Arrangement::kSpeechDeep);
  EXPECT_EQ(config_to_json(c)["optim"]["kind"], "adam");
}

TEST(Config, CrossKeyChecks) {
  ConfigLayers layers;
  layers.add_assignment("train.freeze=middle");
  EXPECT_THROW(layers.resolve(), ConfigError);  // the shallow model has no middle GRU
  layers.add_assignment("model.arrangement=speech_deep");
  EXPECT_NO_THROW(layers.resolve());
  layers.add_assignment("audio.low_hz=9000");  // above high_hz: the audio module's own check
  EXPECT_THROW(layers.resolve(), ConfigError);
}

// Each module checks its own struct against the ranges it registered: the same bound refuses a
// value set in code (no config file involved) and names the config key.
TEST(Config, ModulesCheckTheirRegisteredRanges) {
  corpus::CorpusOptions corpus_options;
  corpus_options.folder = "takes";
  EXPECT_NO_THROW(corpus_options.validate());
  corpus_options.fps = 0.5;  // registered [1, 1000]
  EXPECT_NE(config_error([&] { corpus_options.validate(); }).find("'corpus.fps'"), std::string::npos);

  nn::Seq2SeqConfig model = nn::Seq2SeqConfig::paper(nn::Arrangement::kSpeechShallow);
  EXPECT_NO_THROW(model.validate());
  model.hidden = 20000;  // registered [1, 16384]
  EXPECT_NE(config_error([&] { model.validate(); }).find("'model.hidden'"), std::string::npos);

  TrainOptions train;
  EXPECT_NO_THROW(train.validate());
  train.batch_size = 0;
  EXPECT_NE(config_error([&] { train.validate(); }).find("'train.batch_size'"), std::string::npos);
  train = TrainOptions{};
  train.freeze = {"decoder", "decoder"};
  EXPECT_NE(config_error([&] { train.validate(); }).find("listed twice"), std::string::npos);

  PredictOptions predict;
  EXPECT_NO_THROW(predict.validate());
  predict.fps = -1;
  EXPECT_NE(config_error([&] { predict.validate(); }).find("'predict.fps'"), std::string::npos);
  predict = PredictOptions{};
  predict.format = "fbx";
  EXPECT_NE(config_error([&] { predict.validate(); }).find("'predict.format'"), std::string::npos);

  motion::RepresentationOptions representation;
  EXPECT_NO_THROW(util::check_options(representation));
  representation.root_position = "up";
  EXPECT_NE(config_error([&] { util::check_options(representation); }).find("'motion.root_position'"),
            std::string::npos);
}

// The arrangement key offers exactly the enum's names, each of which parses back.
TEST(Config, ArrangementChoicesAreTheEnumNames) {
  const KeySpec* spec = find_key("model.arrangement");
  ASSERT_NE(spec, nullptr);
  EXPECT_EQ(spec->bounds.choices, nn::arrangement_names());
  ASSERT_EQ(spec->bounds.choices.size(), 3u);
  for (const auto& name : spec->bounds.choices) EXPECT_EQ(nn::to_string(nn::parse_arrangement(name)), name);
}

TEST(Config, UnknownKeyNamesKeyAndFile) {
  testing::TempDir dir;
  const std::string path = dir.file("bad.json");
  write_text(path, R"({"train": {"iteratoins": 5}})");
  ConfigLayers layers;
  const std::string message = config_error([&] { layers.add_file(path); });
  EXPECT_NE(message.find("train.iteratoins"), std::string::npos) << message;
  EXPECT_NE(message.find(path), std::string::npos) << message;
  EXPECT_NE(message.find("did you mean 'train.iterations'"), std::string::npos) << message;

  const std::string set_message = config_error([&] { layers.add_assignment("nope.key=1"); });
  EXPECT_NE(set_message.find("nope.key"), std::string::npos) << set_message;
  // A nested comment is not a documented place for comments: it is an unknown key.
  EXPECT_NE(config_error([&] { layers.add_json(json::parse(R"({"train": {"comment": "x"}})"), "j"); }), "");
}

TEST(Config, RangeAndTypeErrorsNameTheKey) {
  ConfigLayers layers;
  for (const std::string bad : {"train.batch_size=0", "train.batch_size=1.5", "train.batch_size=12abc",
                                "optim.lr_decay=2", "optim.clip_global_norm=nan", "optim.kind=rmsprop", "train.quiet=maybe",
                                "train.freeze=decoder,wings", "predict.format=mp4"}) {
    const std::string message = config_error([&] { layers.add_assignment(bad); });
    const std::string key = bad.substr(0, bad.find('='));
    EXPECT_NE(message.find("'" + key + "'"), std::string::npos) << bad << " -> " << message;
  }
  testing::TempDir dir;
  const std::string path = dir.file("typed.json");
  write_text(path, R"({"train": {"iterations": "many"}})");
  const std::string message = config_error([&] { layers.add_file(path); });
  EXPECT_NE(message.find("train.iterations"), std::string::npos) << message;
  EXPECT_NE(message.find(path), std::string::npos) << message;
  // An integral float is an integer.
  EXPECT_EQ(config_error([&] { layers.add_json(json::parse(R"({"train.iterations": 1e5})"), "j"); }), "");
  EXPECT_EQ(layers.resolve().train.iterations, 100000);
}

TEST(Config, FileErrors) {
  testing::TempDir dir;
  ConfigLayers layers;
  const std::string missing = dir.file("missing.json");
  EXPECT_NE(config_error([&] { layers.add_file(missing); }).find(missing), std::string::npos);
  const std::string broken = dir.file("broken.json");
  write_text(broken, "{\"train\": {\"iterations\": 5,}}");
  const std::string message = config_error([&] { layers.add_file(broken); });
  EXPECT_NE(message.find(broken), std::string::npos) << message;
  EXPECT_NE(message.find("byte"), std::string::npos) << message;
  const std::string array = dir.file("array.json");
  write_text(array, "[1, 2]");
  EXPECT_NE(config_error([&] { layers.add_file(array); }).find("object"), std::string::npos);
}

TEST(Config, HelpListsEveryKeyWithDefault) {
  Config defaults;
  defaults.train.iterations = 4242;
  const std::string help = config_help_text(defaults);
  for (const auto& spec : config_keys()) EXPECT_NE(help.find(spec.key), std::string::npos) << spec.key;
  EXPECT_NE(help.find("4242"), std::string::npos);
  const std::string table = config_markdown_table(defaults);
  EXPECT_NE(table.find("`train.iterations`"), std::string::npos);
}

}  // namespace
}  // namespace gesturegru::config

namespace gesturegru::config {
namespace {

// Every shipped config (paper and mini) is valid, and the paper configs carry the paper's numbers.
TEST(Config, ShippedConfigsResolve) {
  const std::string root = testing::source_dir() + "/configs/";
  int count = 0;
  for (const std::string name : {"pretrain-motion", "speech-shallow-pretrained", "speech-deep-pretrained",
                                 "speech-shallow-scratch", "speech-deep-scratch", "speech-deep-frozen"}) {
    for (const std::string folder : {"", "mini/"}) {
      ConfigLayers layers;
      ASSERT_NO_THROW(layers.add_file(root + folder + name + ".json")) << folder << name;
      const Config c = layers.resolve();
      ++count;
      EXPECT_EQ(c.model.arrangement == nn::Arrangement::kMotionPretrain, name == "pretrain-motion") << name;
      EXPECT_EQ(c.train.freeze.empty(), name != "speech-deep-frozen") << name;
      EXPECT_EQ(c.train.init_decoder.empty(), name.find("scratch") != std::string::npos || name == "pretrain-motion")
          << name;
      if (folder.empty()) {
        EXPECT_EQ(c.model.hidden, 1024);
        EXPECT_EQ(c.model.encoder_steps, 200);
        EXPECT_EQ(c.model.decoder_steps, name == "pretrain-motion" ? 15 : 20);
        EXPECT_EQ(c.corpus.fps, 50);
        EXPECT_EQ(c.optim.kind, nn::OptimizerKind::kSgd);
        EXPECT_DOUBLE_EQ(c.optim.learning_rate, 0.005);
        EXPECT_DOUBLE_EQ(c.optim.lr_decay, 0.95);
        EXPECT_EQ(c.optim.lr_decay_every, 10000);
        EXPECT_DOUBLE_EQ(c.optim.clip_global_norm, 5);
        EXPECT_EQ(c.train.batch_size, 16);
        EXPECT_EQ(c.train.iterations, 100000);
        EXPECT_EQ(c.train.eval_every, 1000);
        EXPECT_EQ(c.train.eval_windows, 8);
      }
    }
  }
  EXPECT_EQ(count, 12);
}

// The lively mini config is the recommended one plus the critic and the statistics term, key for
// key: a change to the recommended recipe must reach it too.
TEST(Config, LivelyConfigIsTheRecommendedOnePlusTheCritic) {
  const std::string root = testing::source_dir() + "/configs/mini/";
  auto resolved = [&](const std::string& name) {
    ConfigLayers layers;
    layers.add_file(root + name);
    return config_to_json(layers.resolve());
  };
  nlohmann::json recommended = resolved("recommended-speech-shallow.json");
  nlohmann::json lively = resolved("lively-speech-shallow.json");
  EXPECT_EQ(lively["train"]["adversarial_loss"], 1.0);
  EXPECT_EQ(lively["train"]["statistics_loss"], 1.0);
  EXPECT_EQ(lively["train"]["critic_learning_rate"], 0.001);
  EXPECT_EQ(recommended["train"]["adversarial_loss"], 0.0);
  for (const char* key : {"adversarial_loss", "statistics_loss", "critic_learning_rate"}) {
    lively["train"].erase(key);
    recommended["train"].erase(key);
  }
  EXPECT_EQ(lively, recommended);
}

// docs/training.md lists every key.
TEST(Config, DocumentationListsEveryKey) {
  const std::string text = testing::slurp(testing::source_dir() + "/docs/training.md");
  for (const auto& spec : config_keys()) EXPECT_NE(text.find("`" + spec.key + "`"), std::string::npos) << spec.key;
}

}  // namespace
}  // namespace gesturegru::config
