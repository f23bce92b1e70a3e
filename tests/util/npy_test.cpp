#include "gesturegru/util/npy.h"

#include <gtest/gtest.h>

#include "common/test_util.h"
#include "gesturegru/util/atomic_file.h"
#include "gesturegru/util/error.h"

namespace gesturegru {
namespace {

TEST(Npy, HeaderIsNumpyVersion1WithAlignedData) {
  const float data[6] = {1, 2, 3, 4, 5, 6};
  const std::string bytes = format_npy(data, {2, 3});
  ASSERT_GE(bytes.size(), 10u);
  EXPECT_EQ(bytes.substr(0, 6), std::string("\x93NUMPY"));
  EXPECT_EQ(bytes[6], 1);
  EXPECT_EQ(bytes[7], 0);
  const std::size_t header_len = static_cast<unsigned char>(bytes[8]) | (static_cast<unsigned char>(bytes[9]) << 8);
  EXPECT_EQ((10 + header_len) % 64, 0u);
  EXPECT_EQ(bytes.size(), 10 + header_len + 6 * 4);
  const std::string header = bytes.substr(10, header_len);
  EXPECT_NE(header.find("'descr': '<f4'"), std::string::npos);
  EXPECT_NE(header.find("'fortran_order': False"), std::string::npos);
  EXPECT_NE(header.find("'shape': (2, 3)"), std::string::npos);
  EXPECT_EQ(header.back(), '\n');
  EXPECT_NE(format_npy(data, {6}).find("'shape': (6,)"), std::string::npos);
}

TEST(Npy, RoundTripThroughAFile) {
  testing::TempDir dir;
  std::vector<float> v(24);
  for (int i = 0; i < 24; ++i) v[i] = 0.5f * i - 3;
  const std::string path = dir.file("x.npy");
  write_npy(path, v.data(), {2, 3, 4});
  const NpyArray a = read_npy(path);
  EXPECT_EQ(a.shape, (std::vector<std::int64_t>{2, 3, 4}));
  EXPECT_EQ(a.data, v);
  EXPECT_THROW(npy_matrix_shape(a, path), DataError);
  write_npy(path, v.data(), {0, 5});
  EXPECT_EQ(read_npy(path).count(), 0);
}

TEST(Npy, ReadsFloat64AndRejectsOtherDtypes) {
  // A float64 file as numpy writes it (np.save of np.array([1.5, -2.0])).
  std::string dict = "{'descr': '<f8', 'fortran_order': False, 'shape': (2,), }";
  dict.append((64 - (10 + dict.size() + 1) % 64) % 64, ' ');
  dict += '\n';
  std::string bytes = std::string("\x93NUMPY\x01\x00", 8);
  bytes += static_cast<char>(dict.size());
  bytes += '\0';
  bytes += dict;
  const double values[2] = {1.5, -2.0};
  bytes.append(reinterpret_cast<const char*>(values), 16);
  const NpyArray a = parse_npy(bytes, "f8.npy");
  EXPECT_EQ(a.data, (std::vector<float>{1.5f, -2.0f}));

  std::string int_file = bytes;
  int_file.replace(int_file.find("<f8"), 3, "<i8");
  EXPECT_THROW(parse_npy(int_file, "i8.npy"), DataError);
  std::string fortran = bytes;
  fortran.replace(fortran.find("False"), 5, "True ");
  EXPECT_THROW(parse_npy(fortran, "f.npy"), DataError);
  EXPECT_THROW(parse_npy(bytes.substr(0, bytes.size() - 3), "short.npy"), DataError);
  try {
    parse_npy("PK\x03\x04 not npy", "zip.npy");
    FAIL();
  } catch (const DataError& e) {
    EXPECT_NE(std::string(e.what()).find("zip.npy"), std::string::npos);
  }
}

TEST(Npy, SidecarBesideTheArray) {
  testing::TempDir dir;
  EXPECT_EQ(npy_sidecar_path("/a/b/out.npy"), "/a/b/out.json");
  EXPECT_EQ(npy_sidecar_path("/a/b/out.bin"), "/a/b/out.bin.json");
  const std::string path = dir.file("f.npy");
  write_npy_sidecar(path, {{"columns", {"a", "b"}}, {"fps", 50.0}});
  const nlohmann::json j = read_npy_sidecar(path);
  EXPECT_EQ(j["columns"][1], "b");
  EXPECT_EQ(j["fps"], 50.0);
  write_file_atomically(dir.file("g.json"), std::string("{nope"));
  EXPECT_THROW(read_npy_sidecar(dir.file("g.npy")), DataError);
  // out_of_range 406 (a number beyond double) is a DataError naming the sidecar as well.
  write_file_atomically(dir.file("h.json"), std::string("{\"fps\": 1e400}"));
  try {
    read_npy_sidecar(dir.file("h.npy"));
    ADD_FAILURE() << "expected DataError";
  } catch (const DataError& e) {
    EXPECT_NE(std::string(e.what()).find(dir.file("h.json")), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace gesturegru
