// The command line shared by the executables (CLI11): config files, --set, --dump-config, the
// typed shortcut flags and --help listing every config key with its default. Executables add
// their own flags on app(), call parse(), and map exceptions to exit codes in main().
#pragma once

#include <functional>
#include <iosfwd>
#include <optional>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "gesturegru/config/config.h"

namespace gesturegru::config {

class CommandLine {
 public:
  // `task_defaults` (flat or nested JSON) override the struct defaults for this executable (e.g.
  // the motion pretraining window 200 -> 15). With `training_flags` the training shortcuts are
  // registered: --out --iterations --seed --threads --batch-size --learning-rate --quiet --resume.
  CommandLine(const std::string& name, const std::string& description,
              const nlohmann::json& task_defaults = nlohmann::json::object(), bool training_flags = true);

  // Flags capture `this`: not copyable or movable.
  CommandLine(const CommandLine&) = delete;
  CommandLine& operator=(const CommandLine&) = delete;

  CLI::App& app() { return app_; }

  // A typed flag that sets config `key` (highest precedence). The text is parsed by the key's
  // type unless `convert` maps it to a JSON value (e.g. --arch deep -> "speech_deep"). The flag
  // belongs to `on` (a subcommand of app()) when given. An empty `help` takes the key's registered
  // help (the one text of what the key means), followed by the key.
  void add_key_flag(const std::string& flag, const std::string& key, const std::string& help,
                    std::function<nlohmann::json(const std::string&)> convert = nullptr, CLI::App* on = nullptr);

  // Parses argv and resolves the config. Returns an exit code when the program should stop now
  // (--help, --version or --dump-config: 0 after printing to `out`; a malformed command line: 1
  // after printing the error to `err`), std::nullopt to go on. Config problems throw ConfigError
  // (naming key and file). The executable gives its streams (std::cout, std::cerr).
  std::optional<int> parse(int argc, const char* const* argv, std::ostream& out, std::ostream& err);

  const Config& config() const { return config_; }
  // --resume RUN ("" when absent). Its config.json is the lowest layer above the task defaults,
  // so a resumed run keeps its settings unless overridden (change only train.iterations to
  // reproduce the uninterrupted curve).
  const std::string& resume() const { return resume_; }

 private:
  struct KeyFlag {
    CLI::Option* option = nullptr;
    std::string key;
    std::string text;
    std::function<nlohmann::json(const std::string&)> convert;
  };

  CLI::App app_;
  nlohmann::json task_defaults_;
  std::vector<std::string> config_files_;
  std::vector<std::string> assignments_;
  bool dump_config_ = false;
  bool markdown_ = false;
  bool quiet_ = false;
  CLI::Option* quiet_option_ = nullptr;
  std::string resume_;
  std::vector<KeyFlag> key_flags_;
  Config config_;
};

// "<program> (gesturegru <version>), kernels <level> (...)": what --version prints.
std::string version_text(const std::string& program);

// Reads a run folder's resolved config.json (as written by the trainer); DataError naming it.
nlohmann::json read_run_config(const std::string& run_dir);

}  // namespace gesturegru::config
