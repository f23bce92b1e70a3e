// Config layers, value checking and the help/doc renderings. The keys themselves are registered in
// config_keys.cpp.
#include "gesturegru/config/config.h"

#include <algorithm>
#include <iomanip>
#include <sstream>

#include "gesturegru/util/atomic_file.h"
#include "gesturegru/util/error.h"

namespace gesturegru::config {

using nlohmann::json;

const KeySpec* find_key(const std::string& key) {
  const auto& keys = config_keys();
  auto it = std::lower_bound(keys.begin(), keys.end(), key,
                             [](const KeySpec& spec, const std::string& k) { return spec.key < k; });
  if (it == keys.end() || it->key != key) return nullptr;
  return &*it;
}

namespace {

std::size_t edit_distance(const std::string& a, const std::string& b) {
  std::vector<std::size_t> row(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    std::size_t diagonal = row[0];
    row[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t above = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diagonal + (a[i - 1] == b[j - 1] ? 0 : 1)});
      diagonal = above;
    }
  }
  return row[b.size()];
}

// The key's spec; ConfigError for an unknown key, with the nearest known one.
const KeySpec& known_key(const std::string& key, const std::string& source) {
  if (const KeySpec* spec = find_key(key)) return *spec;
  std::string best;
  std::size_t best_distance = 4;  // suggest only near misses
  for (const auto& spec : config_keys()) {
    const std::size_t d = edit_distance(key, spec.key);
    if (d < best_distance) {
      best_distance = d;
      best = spec.key;
    }
  }
  std::string message = source + ": unknown config key '" + key + "'";
  if (!best.empty()) message += " (did you mean '" + best + "'?)";
  message += "; --help lists every key";
  throw ConfigError(message);
}

std::string trim(const std::string& s) {
  const auto begin = s.find_first_not_of(" \t");
  if (begin == std::string::npos) return "";
  const auto end = s.find_last_not_of(" \t");
  return s.substr(begin, end - begin + 1);
}

void flatten_into(const json& object, const std::string& prefix, const std::string& source,
                  std::map<std::string, json>& out) {
  for (auto it = object.begin(); it != object.end(); ++it) {
    const std::string key = prefix.empty() ? it.key() : prefix + "." + it.key();
    if (prefix.empty() && key == "comment") continue;
    if (!find_key(key) && it.value().is_object()) {
      flatten_into(it.value(), key, source, out);  // a section: {"model": {"hidden": 64}}
    } else {
      out[key] = check_value(known_key(key, source), it.value(), source);
    }
  }
}

struct HelpRow {
  std::string key, type, value, range, help;
};
std::vector<HelpRow> help_rows(const Config& defaults) {
  std::vector<HelpRow> rows;
  for (const auto& spec : config_keys()) {
    rows.push_back({spec.key, util::option_type_name(spec.type), spec.get(defaults).dump(),
                    util::bounds_text(spec.type, spec.bounds), spec.help});
  }
  return rows;
}

}  // namespace

json check_value(const KeySpec& spec, const json& value, const std::string& source) {
  return util::check_option_value(spec.key, spec.type, spec.bounds, value, source);
}

json parse_value_text(const KeySpec& spec, const std::string& text, const std::string& source) {
  const std::string t = trim(text);
  switch (spec.type) {
    case util::OptionType::kBool:
      if (t == "true" || t == "1" || t == "yes" || t == "on") return json(true);
      if (t == "false" || t == "0" || t == "no" || t == "off") return json(false);
      check_value(spec, json(text), source);  // throws: not a bool
      return json();
    case util::OptionType::kInt:
    case util::OptionType::kNumber: {
      // Strict: the whole text must be a number ("12abc" is an error, not 12).
      const json parsed = json::parse(t, nullptr, /*allow_exceptions=*/false);
      return check_value(spec, parsed.is_number() ? parsed : json(text), source);  // the text throws
    }
    case util::OptionType::kString:
      return check_value(spec, json(text), source);
    case util::OptionType::kStringList: {
      if (!t.empty() && t.front() == '[') {
        const json parsed = json::parse(t, nullptr, false);
        return check_value(spec, parsed.is_discarded() ? json(text) : parsed, source);  // the text throws
      }
      json list = json::array();
      std::string item;
      std::istringstream in(t);
      while (std::getline(in, item, ',')) {
        item = trim(item);
        if (!item.empty()) list.push_back(item);
      }
      return check_value(spec, list, source);
    }
  }
  return json(text);
}

std::map<std::string, json> flatten_config(const json& object, const std::string& source) {
  if (!object.is_object()) {
    throw ConfigError(source + ": a config must be a JSON object, got " + std::string(object.type_name()));
  }
  std::map<std::string, json> out;
  flatten_into(object, "", source, out);
  return out;
}

ConfigLayers::ConfigLayers(const json& task_defaults) {
  const Config defaults;
  for (const auto& spec : config_keys()) values_[spec.key] = spec.get(defaults);
  add_json(task_defaults, "task defaults");
}

void ConfigLayers::add_file(const std::string& path) {
  std::string text;
  try {
    text = read_file(path);
  } catch (const DataError& e) {
    throw ConfigError(std::string("config file: ") + e.what());
  }
  json object;
  try {
    object = json::parse(text);
  } catch (const json::parse_error& e) {
    throw ConfigError("'" + path + "': not valid JSON at byte " + std::to_string(e.byte) + ": " + e.what());
  } catch (const json::exception& e) {
    // out_of_range 406: a number too large for a double ("1e400")
    throw ConfigError("'" + path + "': not valid JSON: " + e.what());
  }
  add_json(object, "'" + path + "'");
}

void ConfigLayers::add_json(const json& object, const std::string& source) {
  for (auto& [key, value] : flatten_config(object, source)) values_[key] = value;
}

void ConfigLayers::add_assignment(const std::string& assignment, const std::string& source) {
  const auto eq = assignment.find('=');
  if (eq == std::string::npos) {
    throw ConfigError(source + " '" + assignment + "': expected key=value");
  }
  const std::string key = trim(assignment.substr(0, eq));
  values_[key] = parse_value_text(known_key(key, source), assignment.substr(eq + 1), source + " " + key);
}

void ConfigLayers::set(const std::string& key, const json& value, const std::string& source) {
  values_[key] = check_value(known_key(key, source), value, source);
}

Config ConfigLayers::resolve() const {
  Config config;
  for (const auto& [key, value] : values_) find_key(key)->set(config, value);
  validate_config(config);
  return config;
}

json config_to_json(const Config& config) {
  json out = json::object();
  for (const auto& spec : config_keys()) {
    std::string pointer = "/" + spec.key;
    std::replace(pointer.begin(), pointer.end(), '.', '/');
    out[json::json_pointer(pointer)] = spec.get(config);
  }
  return out;
}

Config config_from_json(const json& object, const std::string& source) {
  ConfigLayers layers;
  layers.add_json(object, source);
  return layers.resolve();
}

std::string config_help_text(const Config& defaults) {
  const auto rows = help_rows(defaults);
  std::size_t key_w = 0, value_w = 0;
  for (const auto& r : rows) {
    key_w = std::max(key_w, r.key.size());
    value_w = std::max(value_w, std::min<std::size_t>(r.value.size(), 24));
  }
  std::ostringstream out;
  out << "Config keys (--config FILE.json, --set key=value; default shown):\n";
  for (const auto& r : rows) {
    out << "  " << std::left << std::setw(static_cast<int>(key_w)) << r.key << "  " << std::setw(static_cast<int>(value_w))
        << r.value << "  " << r.help;
    out << " (" << r.type << (r.range.empty() ? "" : ", " + r.range) << ")\n";
  }
  return out.str();
}

std::string config_markdown_table(const Config& defaults) {
  std::ostringstream out;
  out << "| key | type | default | range | meaning |\n| --- | --- | --- | --- | --- |\n";
  for (const auto& r : help_rows(defaults)) {
    std::string range = r.range;
    std::replace(range.begin(), range.end(), '|', ',');
    out << "| `" << r.key << "` | " << r.type << " | `" << r.value << "` | " << range << " | " << r.help << " |\n";
  }
  return out.str();
}

}  // namespace gesturegru::config
