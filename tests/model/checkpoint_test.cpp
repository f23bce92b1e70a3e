#include "gesturegru/model/checkpoint.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "common/test_util.h"
#include "gesturegru/util/atomic_file.h"
#include "gesturegru/util/error.h"

namespace gesturegru::model {
namespace {

Checkpoint sample_checkpoint() {
  Checkpoint c;
  c.header = {{"iteration", 1234}, {"config", {{"model", {{"hidden", 8}}}}}, {"rng", "1 2 3"}};
  c.tensors.push_back({"param/decoder.out.W", 2, 3, {1.5f, -2.25f, 3.0f, 1e-30f, -0.0f, 7.0f}});
  c.tensors.push_back({"param/decoder.out.b", 1, 3, {0.1f, 0.2f, 0.3f}});
  c.tensors.push_back({"optim/empty", 0, 0, {}});
  return c;
}

void write_bytes(const std::string& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

std::string data_error(const std::string& path) {
  try {
    read_checkpoint(path);
  } catch (const DataError& e) {
    return e.what();
  }
  return "";
}

TEST(Checkpoint, RoundTripIsExact) {
  testing::TempDir dir;
  const std::string path = dir.file("a.ckpt");
  const Checkpoint original = sample_checkpoint();
  write_checkpoint(path, original);
  const std::string bytes = read_file(path);
  ASSERT_EQ(bytes.substr(0, 8), "GGRUCKPT");
  EXPECT_EQ(static_cast<unsigned char>(bytes[8]), kCheckpointVersion);  // little-endian u32

  const Checkpoint back = read_checkpoint(path);
  EXPECT_EQ(back.header, original.header);
  ASSERT_EQ(back.tensors.size(), original.tensors.size());
  for (std::size_t i = 0; i < back.tensors.size(); ++i) {
    EXPECT_EQ(back.tensors[i].name, original.tensors[i].name);
    EXPECT_EQ(back.tensors[i].rows, original.tensors[i].rows);
    EXPECT_EQ(back.tensors[i].cols, original.tensors[i].cols);
    ASSERT_EQ(back.tensors[i].values.size(), original.tensors[i].values.size());
    for (std::size_t k = 0; k < back.tensors[i].values.size(); ++k) {
      // Bit-exact, including the sign of zero and denormal-range values.
      EXPECT_EQ(std::memcmp(&back.tensors[i].values[k], &original.tensors[i].values[k], 4), 0);
    }
  }
  ASSERT_NE(back.find("param/decoder.out.b"), nullptr);
  EXPECT_EQ(back.find("nope"), nullptr);
}

TEST(Checkpoint, RejectsWrongMagic) {
  testing::TempDir dir;
  const std::string path = dir.file("magic.ckpt");
  std::string bytes = encode_checkpoint(sample_checkpoint());
  bytes[0] = 'X';
  write_bytes(path, bytes);
  const std::string message = data_error(path);
  EXPECT_NE(message.find("GGRUCKPT"), std::string::npos) << message;
  EXPECT_NE(message.find(path), std::string::npos) << message;
}

TEST(Checkpoint, RejectsNewerVersion) {
  testing::TempDir dir;
  const std::string path = dir.file("newer.ckpt");
  std::string bytes = encode_checkpoint(sample_checkpoint());
  bytes[8] = static_cast<char>(kCheckpointVersion + 1);
  write_bytes(path, bytes);
  const std::string message = data_error(path);
  EXPECT_NE(message.find("version " + std::to_string(kCheckpointVersion + 1)), std::string::npos) << message;
  EXPECT_NE(message.find(path), std::string::npos) << message;
}

TEST(Checkpoint, RejectsEveryTruncation) {
  testing::TempDir dir;
  const std::string path = dir.file("short.ckpt");
  const std::string bytes = encode_checkpoint(sample_checkpoint());
  // Proper prefixes (all in the preamble, then every 17th) are rejected; the sizes say why.
  for (std::size_t keep = 0; keep < bytes.size(); keep += keep < 64 ? 1 : 17) {
    write_bytes(path, bytes.substr(0, keep));
    const std::string message = data_error(path);
    ASSERT_NE(message, "") << "prefix of " << keep << " bytes accepted";
    ASSERT_NE(message.find(path), std::string::npos) << message;
  }
  write_bytes(path, bytes.substr(0, bytes.size() - 3));
  EXPECT_NE(data_error(path).find("truncated"), std::string::npos) << data_error(path);
  write_bytes(path, bytes + "xx");
  EXPECT_NE(data_error(path).find("unexpected bytes"), std::string::npos) << data_error(path);
}

TEST(Checkpoint, RejectsCorruptedData) {
  testing::TempDir dir;
  const std::string path = dir.file("flip.ckpt");
  const std::string bytes = encode_checkpoint(sample_checkpoint());
  // One flipped bit in a tensor value: found by the checksum.
  std::string flipped = bytes;
  flipped[bytes.size() - 8 - 5] ^= 0x10;
  write_bytes(path, flipped);
  EXPECT_NE(data_error(path).find("checksum"), std::string::npos) << data_error(path);
  // Any single flipped byte anywhere is rejected.
  for (std::size_t at = 0; at < bytes.size(); at += 7) {
    std::string damaged = bytes;
    damaged[at] ^= 0x01;
    write_bytes(path, damaged);
    ASSERT_NE(data_error(path), "") << "byte " << at;
  }
}

TEST(Checkpoint, RestoreChecksShapes) {
  Checkpoint c = sample_checkpoint();
  std::vector<float> w(6), b(3);
  std::vector<nn::NamedTensor<float>> views = {{"decoder.out.W", "decoder", 2, 3, w.data()},
                                               {"decoder.out.b", "decoder", 1, 3, b.data()}};
  restore_tensors(c, "param/", views, "c.ckpt");
  EXPECT_EQ(w[1], -2.25f);
  EXPECT_EQ(b[2], 0.3f);

  std::vector<float> wrong(4);
  std::vector<nn::NamedTensor<float>> mismatched = {{"decoder.out.W", "decoder", 2, 2, wrong.data()}};
  try {
    restore_tensors(c, "param/", mismatched, "c.ckpt");
    FAIL() << "shape mismatch accepted";
  } catch (const DataError& e) {
    const std::string message = e.what();
    EXPECT_NE(message.find("c.ckpt"), std::string::npos) << message;
    EXPECT_NE(message.find("2x3"), std::string::npos) << message;
  }
  std::vector<nn::NamedTensor<float>> missing = {{"middle.gru.W_ih", "middle", 2, 3, wrong.data()}};
  EXPECT_THROW(restore_tensors(c, "param/", missing, "c.ckpt"), DataError);

  // append_tensors is the inverse.
  Checkpoint d;
  append_tensors(d, "param/", views);
  ASSERT_NE(d.find("param/decoder.out.W"), nullptr);
  EXPECT_EQ(d.find("param/decoder.out.W")->values, c.find("param/decoder.out.W")->values);
}

TEST(Checkpoint, ResolvesRunFolders) {
  testing::TempDir dir;
  EXPECT_THROW(resolve_checkpoint(dir.path().string()), DataError);
  write_checkpoint(dir.file(kBestCheckpoint), sample_checkpoint());
  EXPECT_EQ(resolve_checkpoint(dir.path().string()), dir.file(kBestCheckpoint));
  EXPECT_THROW(resolve_checkpoint(dir.path().string(), kLatestCheckpoint), DataError);
  EXPECT_EQ(resolve_checkpoint(dir.file(kBestCheckpoint)), dir.file(kBestCheckpoint));
  EXPECT_THROW(resolve_checkpoint(dir.file("nothing")), DataError);
  EXPECT_EQ(periodic_checkpoint_name(10000), "checkpoint-0010000.ckpt");
}

}  // namespace
}  // namespace gesturegru::model
