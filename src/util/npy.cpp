#include "gesturegru/util/npy.h"

#include <cstring>

#include "gesturegru/util/atomic_file.h"
#include "gesturegru/util/error.h"

namespace gesturegru {

namespace {

constexpr char kMagic[] = "\x93NUMPY";
constexpr std::size_t kMagicLength = 6;

std::string shape_text(const std::vector<std::int64_t>& shape) {
  std::string s = "(";
  for (std::size_t i = 0; i < shape.size(); ++i) {
    s += std::to_string(shape[i]);
    if (shape.size() == 1 || i + 1 < shape.size()) s += ",";
    if (i + 1 < shape.size()) s += " ";
  }
  return s + ")";
}

std::int64_t product(const std::vector<std::int64_t>& shape) {
  std::int64_t n = 1;
  for (auto d : shape) n *= d;
  return n;
}

bool host_is_little_endian() {
  const std::uint16_t one = 1;
  unsigned char first;
  std::memcpy(&first, &one, 1);
  return first == 1;
}

// The header is a Python dict literal; we only need three keys and accept any order and spacing.
std::string_view header_value(std::string_view header, std::string_view key, const std::string& source) {
  auto pos = header.find("'" + std::string(key) + "'");
  if (pos == std::string_view::npos) pos = header.find("\"" + std::string(key) + "\"");
  const std::size_t klen = key.size() + 2;  // with its quotes
  if (pos == std::string_view::npos) {
    throw DataError("'" + source + "': .npy header lacks the key '" + std::string(key) + "'");
  }
  auto colon = header.find(':', pos + klen);
  if (colon == std::string_view::npos) {
    throw DataError("'" + source + "': .npy header: expected ':' after '" + std::string(key) + "'");
  }
  std::size_t start = colon + 1;
  while (start < header.size() && header[start] == ' ') ++start;
  std::size_t end = start;
  if (start < header.size() && header[start] == '(') {
    end = header.find(')', start);
    if (end == std::string_view::npos) {
      throw DataError("'" + source + "': .npy header: unterminated shape tuple");
    }
    ++end;
  } else if (start < header.size() && (header[start] == '\'' || header[start] == '"')) {
    end = header.find(header[start], start + 1);
    if (end == std::string_view::npos) {
      throw DataError("'" + source + "': .npy header: unterminated string for '" + std::string(key) + "'");
    }
    ++end;
  } else {
    while (end < header.size() && header[end] != ',' && header[end] != '}') ++end;
  }
  return header.substr(start, end - start);
}

}  // namespace

std::int64_t NpyArray::count() const { return product(shape); }

std::string format_npy(const float* data, const std::vector<std::int64_t>& shape) {
  if (!host_is_little_endian()) throw RuntimeFailure("format_npy: big-endian hosts are not supported");
  for (auto d : shape) {
    if (d < 0) throw RuntimeFailure("format_npy: negative dimension in shape " + shape_text(shape));
  }
  std::string dict = "{'descr': '<f4', 'fortran_order': False, 'shape': " + shape_text(shape) + ", }";
  // Version 1.0 stores the header length in 2 bytes; fall back to 2.0 (4 bytes) for huge shapes.
  const bool v2 = dict.size() + 1 + 10 > 65535;
  const std::size_t prefix = kMagicLength + 2 + (v2 ? 4 : 2);
  std::size_t total = prefix + dict.size() + 1;
  const std::size_t pad = (64 - total % 64) % 64;  // data starts 64-byte aligned
  dict.append(pad, ' ');
  dict += '\n';
  const std::uint32_t header_len = static_cast<std::uint32_t>(dict.size());

  const std::int64_t n = product(shape);
  std::string out;
  out.reserve(prefix + dict.size() + static_cast<std::size_t>(n) * 4);
  out.append(kMagic, kMagicLength);
  out += static_cast<char>(v2 ? 2 : 1);
  out += static_cast<char>(0);
  for (int i = 0; i < (v2 ? 4 : 2); ++i) out += static_cast<char>((header_len >> (8 * i)) & 0xff);  // little-endian
  out += dict;
  out.append(reinterpret_cast<const char*>(data), static_cast<std::size_t>(n) * sizeof(float));
  return out;
}

void write_npy(const std::string& path, const float* data, const std::vector<std::int64_t>& shape) {
  write_file_atomically(path, format_npy(data, shape));
}

NpyArray parse_npy(std::string_view bytes, const std::string& source) {
  if (bytes.size() < kMagicLength + 4 || bytes.substr(0, kMagicLength) != std::string_view(kMagic, kMagicLength)) {
    throw DataError("'" + source + "': not a .npy file (expected the magic \\x93NUMPY at byte 0)");
  }
  const int major = static_cast<unsigned char>(bytes[6]);
  std::size_t header_len = 0, header_start = 0;
  auto byte = [&](std::size_t i) { return static_cast<std::size_t>(static_cast<unsigned char>(bytes[i])); };
  if (major == 1) {
    header_len = byte(8) | (byte(9) << 8);
    header_start = 10;
  } else if (major == 2 || major == 3) {
    if (bytes.size() < 12) throw DataError("'" + source + "': .npy header truncated at byte 8");
    header_len = byte(8) | (byte(9) << 8) | (byte(10) << 16) | (byte(11) << 24);
    header_start = 12;
  } else {
    throw DataError("'" + source + "': .npy format version " + std::to_string(major) +
                    " at byte 6 (expected 1, 2 or 3)");
  }
  if (header_start + header_len > bytes.size()) {
    throw DataError("'" + source + "': .npy header of " + std::to_string(header_len) +
                    " bytes runs past the end of the file (" + std::to_string(bytes.size()) + " bytes)");
  }
  const std::string_view header = bytes.substr(header_start, header_len);
  std::string_view descr = header_value(header, "descr", source);
  if (descr.size() >= 2) descr = descr.substr(1, descr.size() - 2);
  int item = 0;
  if (descr == "<f4" || (descr == "=f4") || descr == "f4") {
    item = 4;
  } else if (descr == "<f8" || descr == "=f8" || descr == "f8") {
    item = 8;
  } else {
    throw DataError("'" + source + "': .npy dtype '" + std::string(descr) +
                    "' (expected little-endian float32 '<f4' or float64 '<f8')");
  }
  const std::string_view order = header_value(header, "fortran_order", source);
  if (order != "False") {
    throw DataError("'" + source + "': .npy fortran_order " + std::string(order) + " (expected False: C order)");
  }
  std::string_view shape_str = header_value(header, "shape", source);
  if (shape_str.size() < 2 || shape_str.front() != '(') {
    throw DataError("'" + source + "': .npy shape '" + std::string(shape_str) + "' (expected a tuple)");
  }
  NpyArray a;
  std::string token;
  for (char c : shape_str.substr(1)) {
    if (c >= '0' && c <= '9') {
      token += c;
    } else if (c == ',' || c == ')') {
      if (!token.empty()) a.shape.push_back(std::stoll(token));
      token.clear();
    } else if (c != ' ' && c != 'L') {
      throw DataError("'" + source + "': .npy shape '" + std::string(shape_str) + "': unexpected '" +
                      std::string(1, c) + "'");
    }
  }
  const std::int64_t n = a.count();
  const std::size_t data_start = header_start + header_len;
  const std::size_t need = static_cast<std::size_t>(n) * item;
  if (bytes.size() - data_start < need) {
    throw DataError("'" + source + "': .npy data truncated: shape " + shape_text(a.shape) + " needs " +
                    std::to_string(need) + " bytes after byte " + std::to_string(data_start) + ", file has " +
                    std::to_string(bytes.size() - data_start));
  }
  if (!host_is_little_endian()) throw RuntimeFailure("parse_npy: big-endian hosts are not supported");
  a.data.resize(static_cast<std::size_t>(n));
  if (item == 4) {
    // An empty array leaves data() null, and memcpy from or to null is undefined even for 0 bytes.
    if (need > 0) std::memcpy(a.data.data(), bytes.data() + data_start, need);
  } else {
    for (std::int64_t i = 0; i < n; ++i) {
      double v;
      std::memcpy(&v, bytes.data() + data_start + static_cast<std::size_t>(i) * 8, 8);
      a.data[static_cast<std::size_t>(i)] = static_cast<float>(v);
    }
  }
  return a;
}

NpyArray read_npy(const std::string& path) {
  return parse_npy(read_file(path), path);
}

std::pair<std::int64_t, std::int64_t> npy_matrix_shape(const NpyArray& a, const std::string& source) {
  if (a.shape.size() != 1 && a.shape.size() != 2) {
    throw DataError("'" + source + "': expected a 1-D or 2-D array (frames x columns), got shape " +
                    shape_text(a.shape));
  }
  return {a.shape[0], a.shape.size() == 2 ? a.shape[1] : 1};
}

std::string npy_sidecar_path(const std::string& npy_path) {
  const std::string ext = ".npy";
  if (npy_path.size() > ext.size() && npy_path.compare(npy_path.size() - ext.size(), ext.size(), ext) == 0) {
    return npy_path.substr(0, npy_path.size() - ext.size()) + ".json";
  }
  return npy_path + ".json";
}

void write_npy_sidecar(const std::string& npy_path, const nlohmann::json& meta) {
  write_file_atomically(npy_sidecar_path(npy_path), meta.dump(2) + "\n");
}

nlohmann::json read_npy_sidecar(const std::string& npy_path) {
  return read_json_file(npy_sidecar_path(npy_path), "the object written beside a .npy file");
}

}  // namespace gesturegru
