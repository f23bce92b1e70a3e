#include "gesturegru/config/cli.h"

#include <filesystem>
#include <ostream>

#include "gesturegru/util/atomic_file.h"
#include "gesturegru/util/error.h"
#include "gesturegru/nn/kernel_level.h"
#include "gesturegru/nn/tensor.h"

namespace gesturegru::config {

using nlohmann::json;

std::string version_text(const std::string& program) {
  return program + " (gesturegru " GESTUREGRU_VERSION "), " + nn::kernel_level_summary();
}

CommandLine::CommandLine(const std::string& name, const std::string& description, const json& task_defaults,
                         bool training_flags)
    : app_(description, name), task_defaults_(task_defaults) {
  app_.add_option("--config", config_files_, "JSON config file (repeatable; later files win)")
      ->type_name("FILE");
  app_.add_option("--set", assignments_, "config override key=value (repeatable; over --config)")
      ->type_name("KEY=VALUE");
  app_.add_flag("--dump-config", dump_config_, "print the merged config as JSON and exit");
  app_.set_version_flag("--version", [name] { return version_text(name); },
                        "print the version and the kernel level this CPU runs, and exit");
  // Hidden (empty group): regenerates the key table of docs/training.md.
  app_.add_flag("--config-markdown", markdown_, "print the config keys as a Markdown table and exit")->group("");
  if (training_flags) {
    add_key_flag("--out", "train.out", "");
    add_key_flag("--iterations", "train.iterations", "");
    add_key_flag("--seed", "train.seed", "");
    add_key_flag("--threads", "train.threads", "");
    add_key_flag("--batch-size", "train.batch_size", "");
    add_key_flag("--learning-rate", "optim.learning_rate", "");
    quiet_option_ = app_.add_flag("--quiet", quiet_, "no progress line (train.quiet)");
    app_.add_option("--resume", resume_, "continue the run in this folder from its checkpoint-latest")
        ->type_name("RUN");
  }
  // Every key with its default for this executable, after the options.
  app_.footer(config_help_text(ConfigLayers(task_defaults_).resolve()));
}

void CommandLine::add_key_flag(const std::string& flag, const std::string& key, const std::string& help,
                               std::function<json(const std::string&)> convert, CLI::App* on) {
  const KeySpec* spec = find_key(key);
  if (!spec) throw RuntimeFailure("flag " + flag + " bound to unregistered config key " + key);
  key_flags_.push_back({nullptr, key, "", std::move(convert)});
  // std::vector reallocation would move `text`: bind through an index instead of a pointer.
  const std::size_t index = key_flags_.size() - 1;
  key_flags_[index].option =
      (on ? *on : app_)
          .add_option_function<std::string>(flag, [this, index](const std::string& v) { key_flags_[index].text = v; },
                                            help.empty() ? spec->help + " (" + key + ")" : help)
          ->type_name(util::option_type_name(spec->type));
}

std::optional<int> CommandLine::parse(int argc, const char* const* argv, std::ostream& out, std::ostream& err) {
  try {
    app_.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    // Prints the help (0) or the usage error; CLI11's own error numbers become the usage code.
    return app_.exit(e, out, err) == 0 ? 0 : static_cast<int>(ExitCode::kUsage);
  }
  ConfigLayers layers(task_defaults_);
  if (!resume_.empty()) {
    layers.add_json(read_run_config(resume_), "'" + resume_ + "/config.json'");
    // The folder may have moved since: it is the run folder unless --out says otherwise.
    layers.set("train.out", resume_, "--resume");
  }
  for (const auto& file : config_files_) layers.add_file(file);
  for (const auto& assignment : assignments_) layers.add_assignment(assignment);
  for (const auto& flag : key_flags_) {
    if (flag.option->count() == 0) continue;
    const std::string source = flag.option->get_name();
    const json value = flag.convert ? flag.convert(flag.text) : parse_value_text(*find_key(flag.key), flag.text, source);
    layers.set(flag.key, value, source);
  }
  if (quiet_option_ && quiet_option_->count() > 0) layers.set("train.quiet", quiet_, "--quiet");
  config_ = layers.resolve();
  if (markdown_) {
    out << config_markdown_table(config_);
    return 0;
  }
  if (dump_config_) {
    out << config_to_json(config_).dump(2) << "\n";
    return 0;
  }
  return std::nullopt;
}

json read_run_config(const std::string& run_dir) {
  return read_json_file((std::filesystem::path(run_dir) / "config.json").string(), "the run's config object");
}

}  // namespace gesturegru::config
