#include "gesturegru/util/options.h"

#include <algorithm>
#include <cmath>
#include <iomanip>
#include <iterator>
#include <sstream>

#include "gesturegru/util/error.h"

namespace gesturegru::util {

using nlohmann::json;

const char* option_type_name(OptionType type) {
  constexpr const char* kNames[] = {"bool", "int", "number", "string", "string list"};  // in OptionType order
  static_assert(std::size(kNames) == static_cast<std::size_t>(OptionType::kStringList) + 1, "one name per type");
  return kNames[static_cast<int>(type)];
}

void throw_config_error(const std::string& message) { throw ConfigError(message); }

namespace {

std::string format_number(double v) {
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  std::ostringstream out;
  out << std::setprecision(12) << v;
  return out.str();
}

bool numeric(OptionType type) { return type == OptionType::kInt || type == OptionType::kNumber; }

std::string expectation(OptionType type, const OptionBounds& bounds) {
  constexpr const char* kValues[] = {"true or false", "an integer", "a finite number", "a string",
                                     "an array of strings"};  // in OptionType order
  static_assert(std::size(kValues) == static_cast<std::size_t>(OptionType::kStringList) + 1, "one text per type");
  std::string text = kValues[static_cast<int>(type)];
  const std::string range = bounds_text(type, bounds);
  if (!range.empty()) text += (numeric(type) ? " in " : " out of ") + range;
  return text;
}

[[noreturn]] void bad_value(const std::string& key, OptionType type, const OptionBounds& bounds, const json& value,
                            const std::string& source) {
  throw ConfigError((source.empty() ? "" : source + ": ") + "config key '" + key + "': expected " +
                    expectation(type, bounds) + ", got " + value.dump());
}

void check_choice(const std::string& key, OptionType type, const OptionBounds& bounds, const std::string& s,
                  const json& value, const std::string& source) {
  const auto& c = bounds.choices;
  if (!c.empty() && std::find(c.begin(), c.end(), s) == c.end()) bad_value(key, type, bounds, value, source);
}

bool in_bounds(double v, const OptionBounds& b) {
  if (!std::isfinite(v)) return false;
  if (b.min_open ? !(v > b.min) : !(v >= b.min)) return false;
  if (b.max_open ? !(v < b.max) : !(v <= b.max)) return false;
  return true;
}

}  // namespace

std::string bounds_text(OptionType type, const OptionBounds& bounds) {
  if (numeric(type)) {
    // int fields carry their type's limits, which are not worth printing
    const bool has_min = std::isfinite(bounds.min) && bounds.min > -2147483648.0;
    const bool has_max = std::isfinite(bounds.max) && bounds.max < 2147483647.0;
    const std::string lo = format_number(bounds.min), hi = format_number(bounds.max);
    if (has_min && has_max) {
      return (bounds.min_open ? "(" : "[") + lo + ", " + hi + (bounds.max_open ? ")" : "]");
    }
    if (has_min) return (bounds.min_open ? "> " : ">= ") + lo;
    if (has_max) return (bounds.max_open ? "< " : "<= ") + hi;
    return "";
  }
  std::string text;
  for (const auto& c : bounds.choices) text += (text.empty() ? "" : "|") + c;
  return text;
}

json check_option_value(const std::string& key, OptionType type, const OptionBounds& bounds, const json& value,
                        const std::string& source) {
  switch (type) {
    case OptionType::kBool:
      if (!value.is_boolean()) bad_value(key, type, bounds, value, source);
      return value;
    case OptionType::kInt: {
      if (!value.is_number()) bad_value(key, type, bounds, value, source);
      const double v = value.get<double>();
      if (!std::isfinite(v) || std::floor(v) != v || !in_bounds(v, bounds)) bad_value(key, type, bounds, value, source);
      return json(static_cast<std::int64_t>(v));
    }
    case OptionType::kNumber:
      if (!value.is_number() || !in_bounds(value.get<double>(), bounds)) bad_value(key, type, bounds, value, source);
      return value;
    case OptionType::kString:
      if (!value.is_string()) bad_value(key, type, bounds, value, source);
      check_choice(key, type, bounds, value.get<std::string>(), value, source);
      return value;
    case OptionType::kStringList:
      if (!value.is_array()) bad_value(key, type, bounds, value, source);
      for (const auto& item : value) {
        if (!item.is_string()) bad_value(key, type, bounds, value, source);
        check_choice(key, type, bounds, item.get<std::string>(), value, source);
      }
      return value;
  }
  return value;
}

}  // namespace gesturegru::util
