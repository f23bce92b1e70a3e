// Evaluation reports rendered as Markdown (the JSON fields: docs/evaluation.md), and the small
// formatting helpers that log lines share with them.
#pragma once

#include <initializer_list>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace gesturegru::metrics {

// A number with `precision` significant digits; "–" for null (non-finite) or a non-number.
std::string format_number(const nlohmann::json& value, int precision = 4);
// The value at a path of object keys; null when any key is missing.
const nlohmann::json& at_path(const nlohmann::json& j, std::initializer_list<const char*> keys);

// One evaluation report (evaluate's JSON) as Markdown: the headline tables.
std::string report_markdown(const nlohmann::json& report);
// Several reports side by side (one row per model; the paper grid's summary.md). `names` label
// the rows (empty: the model paths).
std::string summary_markdown(const std::vector<nlohmann::json>& reports, const std::vector<std::string>& names);

}  // namespace gesturegru::metrics
