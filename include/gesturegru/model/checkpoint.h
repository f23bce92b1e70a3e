// Checkpoint files: everything needed to resume a run or to predict with it, in one versioned
// binary file: magic "GGRUCKPT", u32 version (kCheckpointVersion), u64 header length, the JSON
// header (the caller's fields plus the tensor table "tensors"), the raw float32 tensors in table
// order, a u64 FNV-1a 64 checksum of every byte before it; all little-endian (docs/training.md,
// "Checkpoint format"). Readers reject, with DataError naming the file: a wrong magic, a newer
// version, a truncated file, a checksum mismatch, a malformed header or tensor table.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "gesturegru/nn/tensor.h"
#include "gesturegru/util/hash.h"

namespace gesturegru::model {

inline constexpr char kCheckpointMagic[9] = "GGRUCKPT";
inline constexpr std::uint32_t kCheckpointVersion = 1;

struct TensorData {
  std::string name;  // "param/decoder.gru.W_hh", "optim/m/decoder.gru.W_hh", ...
  int rows = 0;
  int cols = 0;
  std::vector<float> values;  // rows * cols, row-major
};

struct Checkpoint {
  nlohmann::json header = nlohmann::json::object();  // "tensors" is filled in by the writer
  std::vector<TensorData> tensors;

  // nullptr when absent.
  const TensorData* find(const std::string& name) const;
};

// Serialises to bytes / parses bytes (`source` names the file in errors).
std::string encode_checkpoint(const Checkpoint& checkpoint);
Checkpoint decode_checkpoint(const std::string& bytes, const std::string& source);

// Written with write_file_atomically: a crash never leaves a partial checkpoint under `path`.
void write_checkpoint(const std::string& path, const Checkpoint& checkpoint);
Checkpoint read_checkpoint(const std::string& path);

// Copies views into tensors named prefix + view.name.
void append_tensors(Checkpoint& checkpoint, const std::string& prefix,
                    const std::vector<nn::NamedTensor<float>>& views);
// Copies tensors named prefix + view.name into the views. DataError naming `source` and the
// tensor when one is missing or its shape differs (an incompatible model).
void restore_tensors(const Checkpoint& checkpoint, const std::string& prefix,
                     const std::vector<nn::NamedTensor<float>>& views, const std::string& source);

// File names inside a run folder.
inline constexpr const char* kBestCheckpoint = "checkpoint-best.ckpt";
inline constexpr const char* kLatestCheckpoint = "checkpoint-latest.ckpt";
std::string periodic_checkpoint_name(long long iteration);  // "checkpoint-0010000.ckpt"

// A run folder resolves to the `preferred` file inside it (kLatestCheckpoint for --resume); a file
// path stays as it is. DataError naming the path when no such file exists.
std::string resolve_checkpoint(const std::string& run_or_file, const char* preferred = kBestCheckpoint);

}  // namespace gesturegru::model
