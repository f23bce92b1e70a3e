#include "gesturegru/motion/c3d_markers.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <limits>
#include <memory>

#include "gesturegru/motion/representation.h"
#include "gesturegru/motion/resample.h"
#include "gesturegru/util/error.h"
#include "gesturegru/util/text.h"

namespace gesturegru::motion {

namespace c3d {

std::vector<int> fill_gaps(Eigen::MatrixXd& positions) {
  std::vector<int> never_valid;
  const Eigen::Index F = positions.rows();
  const Eigen::Index markers = positions.cols() / 3;
  for (Eigen::Index m = 0; m < markers; ++m) {
    auto block = positions.middleCols(3 * m, 3);  // F x 3
    auto valid = [&](Eigen::Index f) { return block.row(f).allFinite(); };
    Eigen::Index previous = -1;  // last valid frame seen
    for (Eigen::Index f = 0; f < F; ++f) {
      if (!valid(f)) continue;
      if (previous < 0) {
        for (Eigen::Index g = 0; g < f; ++g) block.row(g) = block.row(f);  // hold the first value
      } else if (f - previous > 1) {
        for (Eigen::Index g = previous + 1; g < f; ++g) {
          const double w = static_cast<double>(g - previous) / static_cast<double>(f - previous);
          block.row(g) = (1.0 - w) * block.row(previous) + w * block.row(f);
        }
      }
      previous = f;
    }
    if (previous < 0) {
      never_valid.push_back(static_cast<int>(m));
      continue;
    }
    for (Eigen::Index g = previous + 1; g < F; ++g) block.row(g) = block.row(previous);  // hold the last
  }
  return never_valid;
}

Eigen::MatrixXd resample_linear(const Eigen::MatrixXd& frames, double rate_in, double rate_out) {
  // The grid of resample.h, shared with the expmap representation, so that a BVH and a C3D take
  // of the same length give the same number of frames at the model's rate.
  const ResampleGrid grid = make_resample_grid(static_cast<int>(frames.rows()), rate_in, rate_out);
  return motion::resample_linear<double>(frames, grid);
}

namespace {
std::string after_colon(const std::string& s) {
  const auto colon = s.find_last_of(':');
  return colon == std::string::npos ? s : s.substr(colon + 1);
}
}  // namespace

int match_label(const std::vector<std::string>& labels, const std::string& wanted) {
  for (std::size_t i = 0; i < labels.size(); ++i) {
    if (same_name(labels[i], wanted)) return static_cast<int>(i);
  }
  const std::string short_wanted = after_colon(wanted);
  int found = -1;
  for (std::size_t i = 0; i < labels.size(); ++i) {
    if (same_name(after_colon(labels[i]), short_wanted)) {
      if (found >= 0) return -1;  // ambiguous: two subjects carry this marker
      found = static_cast<int>(i);
    }
  }
  return found;
}

}  // namespace c3d

namespace {

// Metres per unit for POINT:UNITS values seen in practice; 0 when unknown.
double metres_per_unit(std::string units) {
  units = lowercase(units);
  if (units == "mm") return 1e-3;
  if (units == "cm") return 1e-2;
  if (units == "m") return 1.0;
  return 0.0;
}

std::string joined(const std::vector<std::string>& labels) {
  std::string out;
  for (std::size_t i = 0; i < labels.size() && i < 60; ++i) out += (i ? ", " : "") + labels[i];
  if (labels.size() > 60) out += ", ...";
  return out;
}

class MarkerRepresentation final : public MotionRepresentation {
 public:
  // `markers`: the reference's labels the model sees; `root_marker`: "" for the centroid.
  MarkerRepresentation(std::vector<std::string> markers, std::string root_marker, RootPosition mode, std::string units,
                       std::string reference)
      : markers_(std::move(markers)), root_marker_(std::move(root_marker)), mode_(mode), units_(std::move(units)),
        reference_(std::move(reference)) {
    for (std::size_t i = 0; i < markers_.size(); ++i) {
      if (!root_marker_.empty() && c3d::same_name(markers_[i], root_marker_)) root_in_markers_ = static_cast<int>(i);
    }
    if (mode_ == RootPosition::kAbsolute) names_ = {"root:x", "root:y", "root:z"};
    if (mode_ == RootPosition::kVelocity) names_ = {"root:dx", "root:dy", "root:dz"};
    for (std::size_t i = 0; i < markers_.size(); ++i) {
      if (static_cast<int>(i) == root_in_markers_) continue;  // always zero relative to itself
      for (const char* axis : {":x", ":y", ":z"}) names_.push_back(markers_[i] + axis);
    }
  }

  std::string kind() const override { return "markers"; }
  int dim() const override { return static_cast<int>(names_.size()); }
  const std::vector<std::string>& column_names() const override { return names_; }
  std::vector<std::string> formats() const override { return {"c3d"}; }

  FrameMatrix load(const std::string& path, double fps) const override {
    if (!(fps > 0.0) || !std::isfinite(fps)) throw ConfigError("frame rate must be positive, found " + std::to_string(fps));
    const c3d::File file = c3d::read_c3d(path);
    if (file.num_frames() < 2) {
      throw DataError("'" + path + "': " + std::to_string(file.num_frames()) + " frames, expected at least 2");
    }
    // Markers, then the root marker when it is not one of them.
    std::vector<std::string> wanted = markers_;
    if (!root_marker_.empty() && root_in_markers_ < 0) wanted.push_back(root_marker_);
    std::vector<int> index;
    for (const auto& w : wanted) {
      const int i = c3d::match_label(file.point_labels, w);
      if (i < 0) {
        throw DataError("'" + path + "': marker '" + w + "' not found (or ambiguous) among POINT:LABELS: " +
                        joined(file.point_labels));
      }
      index.push_back(i);
    }
    double to_reference_units = 1.0;
    if (!c3d::same_name(file.point_units, units_)) {
      const double from = metres_per_unit(file.point_units);
      const double to = metres_per_unit(units_);
      if (from == 0.0 || to == 0.0) {
        throw DataError("'" + path + "': POINT:UNITS \"" + file.point_units + "\" cannot be converted to the reference's \"" +
                        units_ + "\"");
      }
      to_reference_units = from / to;
    }

    const int F = file.num_frames();
    const int K = static_cast<int>(index.size());
    Eigen::MatrixXd positions(F, 3 * K);  // F x 3K, NaN where invalid
    for (int k = 0; k < K; ++k) {
      positions.middleCols(3 * k, 3) = file.points.positions.middleCols(3 * index[k], 3) * to_reference_units;
    }
    const auto never_valid = c3d::fill_gaps(positions);
    if (!never_valid.empty()) {
      throw DataError("'" + path + "': marker '" + file.point_labels[index[never_valid.front()]] +
                      "' has no valid sample in " + std::to_string(F) + " frames (residual < 0 throughout)");
    }
    const Eigen::MatrixXd resampled = c3d::resample_linear(positions, file.point_rate, fps);  // T x 3K
    return features(resampled);
  }

  void save(const FrameMatrix& frames, double fps, const std::string& path, const std::string& format) const override {
    if (!c3d::same_name(format, "c3d")) {
      throw ConfigError("the markers representation writes only \"c3d\", not \"" + format + "\" ('" + path + "')");
    }
    if (!(fps > 0.0) || !std::isfinite(fps)) throw ConfigError("frame rate must be positive, found " + std::to_string(fps));
    if (frames.cols() != dim()) {
      throw DataError("'" + path + "': " + std::to_string(frames.cols()) + " columns, the markers representation has " +
                      std::to_string(dim()));
    }
    const Eigen::Index T = frames.rows();
    const int M = static_cast<int>(markers_.size());
    const int root_cols = mode_ == RootPosition::kNone ? 0 : 3;
    std::vector<std::string> labels = markers_;
    if (!root_marker_.empty() && root_in_markers_ < 0) labels.push_back(root_marker_);
    Eigen::MatrixXd positions(T, 3 * static_cast<Eigen::Index>(labels.size()));  // T x 3L
    Eigen::RowVector3d root = Eigen::RowVector3d::Zero();
    for (Eigen::Index t = 0; t < T; ++t) {
      if (mode_ == RootPosition::kAbsolute) {
        root = frames.block<1, 3>(t, 0).cast<double>();
      } else if (mode_ == RootPosition::kVelocity && t > 0) {
        root += frames.block<1, 3>(t, 0).cast<double>();  // inverts root[t] - root[t-1]; root[0] at the origin
      }
      int column = root_cols;
      for (int m = 0; m < M; ++m) {
        if (m == root_in_markers_) {
          positions.block<1, 3>(t, 3 * m) = root;
          continue;
        }
        positions.block<1, 3>(t, 3 * m) = root + frames.block<1, 3>(t, column).cast<double>();
        column += 3;
      }
      if (!root_marker_.empty() && root_in_markers_ < 0) positions.block<1, 3>(t, 3 * M) = root;
    }
    c3d::write_c3d(path, c3d::make_point_file(labels, positions, fps, units_));
  }

  nlohmann::json to_json() const override {
    return {{"kind", "markers"},   {"markers", markers_}, {"root_marker", root_marker_},
            {"root_position", to_string(mode_)}, {"units", units_}, {"reference", reference_}};
  }

 private:
  // T x 3K positions (markers_ order, then the root marker when separate) -> T x dim.
  FrameMatrix features(const Eigen::MatrixXd& positions) const {
    const Eigen::Index T = positions.rows();
    const int M = static_cast<int>(markers_.size());
    Eigen::MatrixXd root(T, 3);  // T x 3
    if (root_marker_.empty()) {
      root.setZero();
      for (int m = 0; m < M; ++m) root += positions.middleCols(3 * m, 3);
      root /= static_cast<double>(M);
    } else {
      root = positions.middleCols(3 * (root_in_markers_ >= 0 ? root_in_markers_ : M), 3);
    }
    FrameMatrix out(T, dim());
    int column = mode_ == RootPosition::kNone ? 0 : 3;
    if (mode_ == RootPosition::kAbsolute) {
      out.leftCols(3) = root.cast<float>();
    } else if (mode_ == RootPosition::kVelocity) {
      out.block(0, 0, 1, 3).setZero();
      if (T > 1) out.block(1, 0, T - 1, 3) = (root.bottomRows(T - 1) - root.topRows(T - 1)).cast<float>();
    }
    for (int m = 0; m < M; ++m) {
      if (m == root_in_markers_) continue;
      out.middleCols(column, 3) = (positions.middleCols(3 * m, 3) - root).cast<float>();
      column += 3;
    }
    return out;
  }

  std::vector<std::string> markers_;
  std::string root_marker_;
  RootPosition mode_;
  std::string units_;
  std::string reference_;
  int root_in_markers_ = -1;
  std::vector<std::string> names_;
};

}  // namespace

std::unique_ptr<MotionRepresentation> make_marker_representation(const std::string& reference_c3d,
                                                                 const RepresentationOptions& options) {
  const RootPosition mode = parse_root_position(options.root_position);
  const c3d::File file = c3d::read_c3d(reference_c3d);
  std::vector<std::string> markers;
  if (options.markers.empty()) {
    markers = file.point_labels;
  } else {
    for (const auto& wanted : options.markers) {
      const int i = c3d::match_label(file.point_labels, wanted);
      if (i < 0) {
        throw ConfigError("motion.markers: '" + wanted + "' is not a marker of '" + reference_c3d +
                          "' (or matches several); it has: " + joined(file.point_labels));
      }
      markers.push_back(file.point_labels[i]);
    }
  }
  if (markers.empty()) throw ConfigError("motion.markers: '" + reference_c3d + "' has no markers");
  for (std::size_t i = 0; i < markers.size(); ++i) {
    for (std::size_t j = 0; j < i; ++j) {
      if (c3d::same_name(markers[i], markers[j])) throw ConfigError("motion.markers: '" + markers[i] + "' is selected twice");
    }
  }
  std::string root;
  if (!options.root_marker.empty()) {
    const int i = c3d::match_label(file.point_labels, options.root_marker);
    if (i < 0) {
      throw ConfigError("motion.root_marker: '" + options.root_marker + "' is not a marker of '" + reference_c3d +
                        "'; it has: " + joined(file.point_labels));
    }
    root = file.point_labels[i];
  }
  return std::make_unique<MarkerRepresentation>(std::move(markers), std::move(root), mode, file.point_units,
                                                reference_c3d);
}

std::unique_ptr<MotionRepresentation> marker_representation_from_json(const nlohmann::json& d) {
  const std::string where = "motion representation description (markers): ";
  if (!d.is_object()) throw DataError(where + "expected an object");
  auto string_field = [&](const char* key) -> std::string {
    if (!d.contains(key) || !d[key].is_string()) throw DataError(where + "expected a string \"" + key + "\"");
    return d[key].get<std::string>();
  };
  if (string_field("kind") != "markers") throw DataError(where + "\"kind\" must be \"markers\"");
  if (!d.contains("markers") || !d["markers"].is_array() || d["markers"].empty()) {
    throw DataError(where + "expected a non-empty array \"markers\"");
  }
  std::vector<std::string> markers;
  for (const auto& m : d["markers"]) {
    if (!m.is_string()) throw DataError(where + "\"markers\" must hold strings");
    markers.push_back(m.get<std::string>());
  }
  RootPosition mode;
  try {
    mode = parse_root_position(string_field("root_position"));
  } catch (const ConfigError& e) {
    throw DataError(where + e.what());
  }
  const std::string reference = d.contains("reference") && d["reference"].is_string() ? d["reference"].get<std::string>() : "";
  return std::make_unique<MarkerRepresentation>(std::move(markers), string_field("root_marker"), mode,
                                                string_field("units"), reference);
}

}  // namespace gesturegru::motion
