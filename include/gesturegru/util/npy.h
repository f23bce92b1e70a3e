// NumPy .npy files (float32, C order) for handing features and motion to other tools, with a JSON
// "sidecar" (OUT.json beside OUT.npy) that names the columns, the frame rate and the units.
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace gesturegru {

struct NpyArray {
  std::vector<std::int64_t> shape;  // C order; empty shape = a scalar (one value)
  std::vector<float> data;          // product(shape) values
  std::int64_t rows() const { return shape.empty() ? 1 : shape[0]; }
  std::int64_t count() const;       // product of shape
};

// Format version 1.0 (2.0 when the header exceeds 65535 bytes), dtype '<f4', fortran_order False.
std::string format_npy(const float* data, const std::vector<std::int64_t>& shape);
// Written atomically. For a row-major frames x columns matrix m: write_npy(path, m.data(), {rows, cols}).
void write_npy(const std::string& path, const float* data, const std::vector<std::int64_t>& shape);
// Reads versions 1.0 - 3.0, little-endian float32 or float64 (converted to float), C order.
// DataError naming the source and what was expected (magic, header key, dtype, size).
NpyArray parse_npy(std::string_view bytes, const std::string& source);
NpyArray read_npy(const std::string& path);
// Rows and columns of a 2-D array (a 1-D array is one column); DataError for other ranks.
// (Eigen-free on purpose: util builds without Eigen; callers map data with Eigen::Map.)
std::pair<std::int64_t, std::int64_t> npy_matrix_shape(const NpyArray& a, const std::string& source);

// "OUT.npy" -> "OUT.json" (any other name gets ".json" appended).
std::string npy_sidecar_path(const std::string& npy_path);
// Writes `meta` (pretty-printed) to npy_sidecar_path(npy_path), atomically.
void write_npy_sidecar(const std::string& npy_path, const nlohmann::json& meta);
// Reads the sidecar; DataError when missing or not JSON.
nlohmann::json read_npy_sidecar(const std::string& npy_path);

}  // namespace gesturegru
