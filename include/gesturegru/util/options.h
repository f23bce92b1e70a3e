// Options structs register their own config keys here, Kaldi-style: each struct S has
//   static constexpr const char* kSection = "audio";
//   static void register_options(util::OptionRegistry<S>& r);
// listing every field with its type, range (or choices), and a one-line help; the default is the
// member initialiser. The config registry (train/config_keys.cpp) collects these lists; the
// struct's validate() checks the same ranges with check_options() and adds only the checks that
// span several keys. A range is therefore stated once.
#pragma once

#include <functional>
#include <limits>
#include <string>
#include <type_traits>
#include <vector>

#include <nlohmann/json.hpp>

namespace gesturegru::util {

enum class OptionType { kBool, kInt, kNumber, kString, kStringList };

// "bool", "int", "number", "string", "string list".
const char* option_type_name(OptionType type);

// What a value may be: a range for numbers (each end inclusive unless marked open), a list of
// choices for strings (each element of a string list); empty choices: any string.
struct OptionBounds {
  double min = -std::numeric_limits<double>::infinity();
  double max = std::numeric_limits<double>::infinity();
  bool min_open = false;
  bool max_open = false;
  std::vector<std::string> choices;
};
inline OptionBounds at_least(double min) { return {min, std::numeric_limits<double>::infinity(), false, false, {}}; }
inline OptionBounds above(double min) { return {min, std::numeric_limits<double>::infinity(), true, false, {}}; }
// [min, max]
inline OptionBounds between(double min, double max) { return {min, max, false, false, {}}; }
// [min, max)
inline OptionBounds from_below(double min, double max) { return {min, max, false, true, {}}; }
// (min, max]
inline OptionBounds above_to(double min, double max) { return {min, max, true, false, {}}; }
inline OptionBounds one_of(std::vector<std::string> choices) {
  OptionBounds b;
  b.choices = std::move(choices);
  return b;
}

[[noreturn]] void throw_config_error(const std::string& message);

// "[1, 1000]", "[0, 1)", "> 0", ">= 0", "hamming|hann", or "" (no constraint).
std::string bounds_text(OptionType type, const OptionBounds& bounds);

// Checks `value` against the type and bounds; returns it in canonical form (an integral number
// for kInt, an array for kStringList). ConfigError "<source>: config key '<key>': expected ...,
// got ..." (no "<source>: " when `source` is empty).
nlohmann::json check_option_value(const std::string& key, OptionType type, const OptionBounds& bounds,
                                  const nlohmann::json& value, const std::string& source);

template <class S>
struct OptionSpec {
  std::string key;  // "audio.fps"
  OptionType type = OptionType::kString;
  std::string help;
  OptionBounds bounds;
  std::function<nlohmann::json(const S&)> get;
  std::function<void(S&, const nlohmann::json&)> set;  // stores an already checked value
};

template <class F>
constexpr OptionType option_type_of() {
  if constexpr (std::is_same_v<F, bool>) return OptionType::kBool;
  else if constexpr (std::is_integral_v<F>) return OptionType::kInt;
  else if constexpr (std::is_floating_point_v<F>) return OptionType::kNumber;
  else if constexpr (std::is_same_v<F, std::string>) return OptionType::kString;
  else {
    static_assert(std::is_same_v<F, std::vector<std::string>>, "unsupported option field type");
    return OptionType::kStringList;
  }
}

template <class S>
class OptionRegistry {
 public:
  explicit OptionRegistry(std::string section) : section_(std::move(section)) {}

  // A plain field; the key is "<section>.<name>". Integer fields are also bounded by their type.
  template <class F>
  void field(const std::string& name, F S::*member, const std::string& help, OptionBounds bounds = {}) {
    OptionSpec<S>& spec = add(name, option_type_of<F>(), help);
    if constexpr (std::is_integral_v<F> && !std::is_same_v<F, bool>) {
      if (bounds.min <= static_cast<double>(std::numeric_limits<F>::min())) {
        bounds.min = static_cast<double>(std::numeric_limits<F>::min());
        bounds.min_open = false;
      }
      if (bounds.max >= static_cast<double>(std::numeric_limits<F>::max())) {
        bounds.max = static_cast<double>(std::numeric_limits<F>::max());
        bounds.max_open = false;
      }
    }
    spec.bounds = std::move(bounds);
    spec.get = [member](const S& s) { return nlohmann::json(s.*member); };
    spec.set = [member](S& s, const nlohmann::json& v) { s.*member = v.get<F>(); };
  }

  // An enum stored by name: `names` lists the accepted strings, to_name/from_name convert.
  template <class E, class ToName, class FromName>
  void named_field(const std::string& name, E S::*member, const std::string& help, std::vector<std::string> names,
                   ToName to_name, FromName from_name) {
    OptionSpec<S>& spec = add(name, OptionType::kString, help);
    spec.bounds.choices = std::move(names);
    spec.get = [member, to_name](const S& s) { return nlohmann::json(to_name(s.*member)); };
    spec.set = [member, from_name](S& s, const nlohmann::json& v) { s.*member = from_name(v.get<std::string>()); };
  }

  const std::string& section() const { return section_; }
  const std::vector<OptionSpec<S>>& specs() const { return specs_; }

 private:
  OptionSpec<S>& add(const std::string& name, OptionType type, const std::string& help) {
    specs_.push_back({section_ + "." + name, type, help, {}, {}, {}});
    return specs_.back();
  }

  std::string section_;
  std::vector<OptionSpec<S>> specs_;
};

// S's registered options (built on each call: nothing global).
template <class S>
OptionRegistry<S> registered_options() {
  OptionRegistry<S> r(S::kSection);
  S::register_options(r);
  return r;
}

// Every registered field of `options` within its bounds; ConfigError naming the key otherwise.
template <class S>
void check_options(const S& options) {
  const auto registry = registered_options<S>();
  for (const auto& spec : registry.specs()) {
    check_option_value(spec.key, spec.type, spec.bounds, spec.get(options), "");
  }
}

// Every registered field of `options` by its name in the section ({"fps": 50, ...}).
template <class S>
nlohmann::json options_to_json(const S& options) {
  const auto registry = registered_options<S>();
  nlohmann::json out = nlohmann::json::object();
  for (const auto& spec : registry.specs()) out[spec.key.substr(registry.section().size() + 1)] = spec.get(options);
  return out;
}

// The fields named in `object` (a section of a config: {"fps": 50, ...}) over S's defaults, each
// checked against its registration; ConfigError naming "<section>.<name>" and `source` for an
// unknown key or a bad value. Checks that span keys are S::validate()'s.
template <class S>
S options_from_json(const nlohmann::json& object, const std::string& source) {
  const auto options = registered_options<S>();
  if (!object.is_object()) {
    throw_config_error(source + ": config section '" + options.section() + "': expected an object, got " +
                       object.type_name());
  }
  S out;
  for (auto it = object.begin(); it != object.end(); ++it) {
    const std::string key = options.section() + "." + it.key();
    const OptionSpec<S>* found = nullptr;
    for (const auto& spec : options.specs()) {
      if (spec.key == key) found = &spec;
    }
    if (!found) throw_config_error(source + ": unknown config key '" + key + "'");
    found->set(out, check_option_value(key, found->type, found->bounds, it.value(), source));
  }
  return out;
}

}  // namespace gesturegru::util
