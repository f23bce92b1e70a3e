#include "gesturegru/model/checkpoint.h"

#include <cstdio>
#include <cstring>
#include <filesystem>

#include "gesturegru/util/atomic_file.h"
#include "gesturegru/util/error.h"

namespace gesturegru::model {

using nlohmann::json;

namespace {

constexpr std::size_t kMagicSize = 8;
constexpr std::size_t kPreambleSize = kMagicSize + 4 + 8;  // magic, version, header length
constexpr std::size_t kChecksumSize = 8;
// Floats are stored little-endian; such hosts copy them as they are.
#if defined(__BYTE_ORDER__) && __BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__
constexpr bool kLittleEndianHost = true;
#else
constexpr bool kLittleEndianHost = false;
#endif

template <class U>
void put_le(std::string& out, U value) {
  for (std::size_t i = 0; i < sizeof(U); ++i) out.push_back(static_cast<char>((value >> (8 * i)) & 0xff));
}

template <class U>
U get_le(const std::string& bytes, std::size_t at) {
  U value = 0;
  for (std::size_t i = 0; i < sizeof(U); ++i) {
    value |= static_cast<U>(static_cast<unsigned char>(bytes[at + i])) << (8 * i);
  }
  return value;
}

[[noreturn]] void bad(const std::string& source, const std::string& what) {
  throw DataError("checkpoint '" + source + "': " + what);
}

}  // namespace

const TensorData* Checkpoint::find(const std::string& name) const {
  for (const auto& t : tensors) {
    if (t.name == name) return &t;
  }
  return nullptr;
}

std::string encode_checkpoint(const Checkpoint& checkpoint) {
  json header = checkpoint.header;
  json table = json::array();
  std::uint64_t offset = 0;
  for (const auto& t : checkpoint.tensors) {
    if (t.values.size() != static_cast<std::size_t>(t.rows) * static_cast<std::size_t>(t.cols)) {
      throw RuntimeFailure("checkpoint tensor '" + t.name + "': " + std::to_string(t.values.size()) +
                           " values for shape " + std::to_string(t.rows) + "x" + std::to_string(t.cols));
    }
    table.push_back({{"name", t.name}, {"shape", {t.rows, t.cols}}, {"offset", offset}, {"count", t.values.size()}});
    offset += 4 * t.values.size();
  }
  header["tensors"] = table;
  const std::string header_text = header.dump();

  std::string out;
  out.reserve(kPreambleSize + header_text.size() + offset + kChecksumSize);
  out.append(kCheckpointMagic, kMagicSize);
  put_le<std::uint32_t>(out, kCheckpointVersion);
  put_le<std::uint64_t>(out, header_text.size());
  out += header_text;
  for (const auto& t : checkpoint.tensors) {
    if (kLittleEndianHost) {
      if (!t.values.empty()) out.append(reinterpret_cast<const char*>(t.values.data()), 4 * t.values.size());
      continue;
    }
    for (float v : t.values) {
      std::uint32_t bits;
      std::memcpy(&bits, &v, 4);
      put_le(out, bits);
    }
  }
  put_le<std::uint64_t>(out, fnv1a64(out.data(), out.size()));
  return out;
}

namespace {

// The bytes of the tensors a checked tensor table describes (each entry named, 2-D, at the
// offset where the one before ends); DataError naming `source` and the entry otherwise.
std::uint64_t tensor_table_bytes(const json& tensors, std::size_t file_size, const std::string& source) {
  std::uint64_t data_size = 0;
  for (const auto& entry : tensors) {
    const bool ok = entry.is_object() && entry.contains("name") && entry["name"].is_string() &&
                    entry.contains("shape") && entry["shape"].is_array() && entry["shape"].size() == 2 &&
                    entry["shape"][0].is_number_unsigned() && entry["shape"][1].is_number_unsigned() &&
                    entry.contains("offset") && entry["offset"].is_number_unsigned() && entry.contains("count") &&
                    entry["count"].is_number_unsigned();
    if (!ok) bad(source, "malformed tensor table entry " + entry.dump());
    const auto rows = entry["shape"][0].get<std::uint64_t>(), cols = entry["shape"][1].get<std::uint64_t>();
    const auto count = entry["count"].get<std::uint64_t>();
    // count <= file size / 4 keeps the running total from wrapping around 2^64 into a small size.
    if (count > file_size / 4 || rows * cols != count || entry["offset"].get<std::uint64_t>() != data_size || rows > INT32_MAX ||
        cols > INT32_MAX) {
      bad(source, "inconsistent tensor table entry " + entry.dump());
    }
    data_size += 4 * count;
  }
  return data_size;
}

// The tensors of a checked table, from byte `at` of `bytes` on.
void read_tensors(Checkpoint& checkpoint, const std::string& bytes, std::size_t at) {
  for (const auto& entry : checkpoint.header["tensors"]) {
    TensorData t;
    t.name = entry["name"].get<std::string>();
    t.rows = entry["shape"][0].get<int>();
    t.cols = entry["shape"][1].get<int>();
    t.values.resize(entry["count"].get<std::size_t>());
    if (kLittleEndianHost) {
      if (!t.values.empty()) std::memcpy(t.values.data(), bytes.data() + at, 4 * t.values.size());
    } else {
      for (std::size_t i = 0; i < t.values.size(); ++i) {
        const auto bits = get_le<std::uint32_t>(bytes, at + 4 * i);
        std::memcpy(&t.values[i], &bits, 4);
      }
    }
    at += 4 * t.values.size();
    checkpoint.tensors.push_back(std::move(t));
  }
}

}  // namespace

Checkpoint decode_checkpoint(const std::string& bytes, const std::string& source) {
  if (bytes.size() < kMagicSize || std::memcmp(bytes.data(), kCheckpointMagic, kMagicSize) != 0) {
    bad(source, "not a gesturegru checkpoint (the file does not start with \"GGRUCKPT\")");
  }
  if (bytes.size() < kPreambleSize) {
    bad(source, "truncated: " + std::to_string(bytes.size()) + " bytes, the preamble alone needs " +
                    std::to_string(kPreambleSize));
  }
  const auto version = get_le<std::uint32_t>(bytes, kMagicSize);
  if (version == 0 || version > kCheckpointVersion) {
    bad(source, "format version " + std::to_string(version) + " at byte 8; this build reads versions 1.." +
                    std::to_string(kCheckpointVersion) + " (written by a newer gesturegru?)");
  }
  const auto header_size = get_le<std::uint64_t>(bytes, kMagicSize + 4);
  if (header_size > bytes.size() - kPreambleSize) {
    bad(source, "truncated: the header length at byte 12 says " + std::to_string(header_size) +
                    " bytes but only " + std::to_string(bytes.size() - kPreambleSize) + " follow");
  }
  Checkpoint checkpoint;
  try {
    checkpoint.header = json::parse(bytes.begin() + kPreambleSize, bytes.begin() + kPreambleSize + header_size);
  } catch (const json::parse_error& e) {
    // A damaged header is reported as such; the checksum below would catch it too.
    bad(source, "header is not valid JSON at header byte " + std::to_string(e.byte) + " (corrupted?)");
  } catch (const json::exception& e) {
    // out_of_range 406: a number too large for a double
    bad(source, std::string("header is not valid JSON (corrupted?): ") + e.what());
  }
  if (!checkpoint.header.is_object() || !checkpoint.header.contains("tensors") ||
      !checkpoint.header["tensors"].is_array()) {
    bad(source, "header has no tensor table (\"tensors\" array)");
  }
  const std::size_t data_start = kPreambleSize + header_size;
  const std::uint64_t data_size = tensor_table_bytes(checkpoint.header["tensors"], bytes.size(), source);
  const std::uint64_t expected_size = data_start + data_size + kChecksumSize;
  if (bytes.size() < expected_size) {
    bad(source, "truncated: " + std::to_string(bytes.size()) + " bytes, the tensor table needs " +
                    std::to_string(expected_size));
  }
  if (bytes.size() > expected_size) {
    bad(source, std::to_string(bytes.size() - expected_size) + " unexpected bytes after the checksum at byte " +
                    std::to_string(expected_size - kChecksumSize));
  }
  const std::uint64_t stored = get_le<std::uint64_t>(bytes, expected_size - kChecksumSize);
  const std::uint64_t computed = fnv1a64(bytes.data(), expected_size - kChecksumSize);
  if (stored != computed) bad(source, "checksum mismatch (the file is corrupted)");

  read_tensors(checkpoint, bytes, data_start);
  checkpoint.header.erase("tensors");
  return checkpoint;
}

void write_checkpoint(const std::string& path, const Checkpoint& checkpoint) {
  write_file_atomically(path, encode_checkpoint(checkpoint));
}

Checkpoint read_checkpoint(const std::string& path) { return decode_checkpoint(read_file(path), path); }

void append_tensors(Checkpoint& checkpoint, const std::string& prefix,
                    const std::vector<nn::NamedTensor<float>>& views) {
  for (const auto& view : views) {
    TensorData t;
    t.name = prefix + view.name;
    t.rows = view.rows;
    t.cols = view.cols;
    t.values.assign(view.data, view.data + view.size());
    checkpoint.tensors.push_back(std::move(t));
  }
}

void restore_tensors(const Checkpoint& checkpoint, const std::string& prefix,
                     const std::vector<nn::NamedTensor<float>>& views, const std::string& source) {
  for (const auto& view : views) {
    const TensorData* t = checkpoint.find(prefix + view.name);
    if (!t) bad(source, "has no tensor '" + prefix + view.name + "' (a different model arrangement?)");
    if (t->rows != view.rows || t->cols != view.cols) {
      bad(source, "tensor '" + t->name + "' is " + std::to_string(t->rows) + "x" + std::to_string(t->cols) +
                      ", the model needs " + std::to_string(view.rows) + "x" + std::to_string(view.cols) +
                      " (different model dimensions)");
    }
    std::copy(t->values.begin(), t->values.end(), view.data);
  }
}

std::string periodic_checkpoint_name(long long iteration) {
  char name[64];
  std::snprintf(name, sizeof name, "checkpoint-%07lld.ckpt", iteration);
  return name;
}

std::string resolve_checkpoint(const std::string& run_or_file, const char* preferred) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (fs::is_directory(run_or_file, ec)) {
    const std::string path = (fs::path(run_or_file) / preferred).string();
    if (!fs::is_regular_file(path, ec)) {
      throw DataError("run folder '" + run_or_file + "' has no " + preferred);
    }
    return path;
  }
  if (!fs::exists(run_or_file, ec)) throw DataError("'" + run_or_file + "': no such run folder or checkpoint");
  return run_or_file;
}

}  // namespace gesturegru::model
