// The configuration of every executable: one registry (config_keys()) lists every key of every
// module's options struct with its type, range and a one-line help, and fills the typed structs
// in Config once. Nothing deeper in the code looks a key up by name.
//
// Precedence, lowest first: struct defaults < task defaults (the executable's, e.g. 15 output
// frames for motion pretraining) < JSON config files (--config, repeatable, later wins) <
// --set key=value (repeatable, later wins) < typed flags (--iterations, ...).
//
// A JSON config file is an object; nested objects map to dotted keys ({"model": {"hidden": 64}}
// is "model.hidden"), and dotted names may also be written directly ({"model.hidden": 64}). A
// top-level "comment" (any JSON value) documents the file and is ignored.
#pragma once

#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "gesturegru/config/config_structs.h"
#include "gesturegru/util/options.h"

namespace gesturegru::config {

// One key ("model.hidden"): its type, help, bounds (util/options.h), and how to read the field
// from a Config / store an already checked value into it. Each options struct registers its own
// keys (register_options); config_keys.cpp lifts them to the Config's sections.
using KeySpec = util::OptionSpec<Config>;

// Every key, sorted by name.
const std::vector<KeySpec>& config_keys();
// nullptr when unknown.
const KeySpec* find_key(const std::string& key);

// Checks `value` against the key's type and range; returns it in canonical form (an integral
// number for kInt, an array for kStringList). ConfigError naming the key and `source`.
nlohmann::json check_value(const KeySpec& spec, const nlohmann::json& value, const std::string& source);

// Parses the text of --set key=value by the key's type: true/false/1/0 for bools, decimal
// numbers, the raw text for strings, comma-separated items (or a JSON array) for string lists.
nlohmann::json parse_value_text(const KeySpec& spec, const std::string& text, const std::string& source);

// Flattens a JSON config object into dotted keys. ConfigError (naming `source`) when it is not an
// object, when a key is unknown, or a value mistyped or out of range.
std::map<std::string, nlohmann::json> flatten_config(const nlohmann::json& object, const std::string& source);

// Accumulates layers in precedence order and resolves them into a Config.
class ConfigLayers {
 public:
  // Starts from the struct defaults overridden by `task_defaults` (flat or nested).
  explicit ConfigLayers(const nlohmann::json& task_defaults = nlohmann::json::object());

  // A JSON config file; ConfigError naming the file (and key) on any problem.
  void add_file(const std::string& path);
  // A JSON object from somewhere else (a resolved config.json, a checkpoint header).
  void add_json(const nlohmann::json& object, const std::string& source);
  // "key=value" from --set.
  void add_assignment(const std::string& assignment, const std::string& source = "--set");
  // One key (typed flags); `value` is checked.
  void set(const std::string& key, const nlohmann::json& value, const std::string& source);

  // Fills the typed structs, then checks cross-key constraints (validate_config).
  Config resolve() const;

 private:
  std::map<std::string, nlohmann::json> values_;
};

// Checks constraints between keys (e.g. output frames <= input frames for motion windows);
// ConfigError naming the keys.
void validate_config(const Config& config);

// The whole config as nested JSON ({"model": {"hidden": 1024, ...}, ...}), every key present.
nlohmann::json config_to_json(const Config& config);
// Strict inverse: struct defaults for missing keys, ConfigError for unknown/bad ones.
Config config_from_json(const nlohmann::json& object, const std::string& source);

// One line per key: name, type, default, range/choices, help; `defaults` gives the defaults
// shown (e.g. with an executable's task defaults applied).
std::string config_help_text(const Config& defaults);
// The same as a Markdown table (docs/training.md).
std::string config_markdown_table(const Config& defaults);

}  // namespace gesturegru::config
