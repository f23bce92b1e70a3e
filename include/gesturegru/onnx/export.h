// export-model's work: a trained model (a run folder or checkpoint) as an ONNX window graph
// (seq2seq_graph.h) and one JSON sidecar with everything a host needs to run it without this
// toolkit: the input features (log-mel options and normalisation; seed motion for pretraining),
// the output representation (columns, skeleton, reference pose, BVH header, normalisation), the
// window, hop and chaining, the seed pose, the silence that pads the first windows and the
// safeguards of predict that a host repeats. The sidecar's fields: docs/export.md.
#pragma once

#include <iosfwd>
#include <string>

#include <nlohmann/json.hpp>

#include "gesturegru/config/config.h"
#include "gesturegru/model/trained_model.h"

namespace gesturegru::onnx {

inline constexpr const char* kSidecarFormat = "gesturegru-onnx-sidecar";
// 2: safeguards.step_clamp (a host that does not know it must refuse the file, not skip the clamp).
inline constexpr int kSidecarVersion = 2;

struct ExportResult {
  std::string onnx_path;     // the graph written
  std::string sidecar_path;  // the sidecar written beside it
  std::int64_t onnx_bytes = 0;
  std::int64_t parameters = 0;
};

// The sidecar of `out` (OUT.onnx -> OUT.json; any other name gets ".json" appended).
std::string sidecar_path_for(const std::string& out);

// Loads `run_or_checkpoint` (DataError naming the file when it is unreadable, truncated or not a
// gesturegru checkpoint), builds the graph and the sidecar with `predict` (the predict.* keys:
// seed pose and safeguards as predict would run them), then writes the sidecar and the graph, each
// atomically; nothing is written when anything before fails. ConfigError for predict.hop other
// than 0 or the decoder steps (the sidecar describes windows chained without overlap) and for an
// `out` that names no file.
ExportResult export_model(const std::string& run_or_checkpoint, const std::string& out,
                          const config::PredictOptions& predict, std::ostream& log);

}  // namespace gesturegru::onnx
