// The parameter section on its own: every data type, multi-dimensional arrays, string arrays,
// locked flags, and parameters stored before their group.
#include <gtest/gtest.h>

#include "gesturegru/motion/c3d.h"
#include "gesturegru/util/error.h"

namespace gesturegru::motion::c3d {
namespace {

Parameters typed_parameters() {
  Parameters params;
  Group& g = params.group("TEST", "every type");
  g.locked = true;
  Parameter bytes;
  bytes.name = "BYTES";
  bytes.type = ParameterType::kByte;
  bytes.dimensions = {2, 3};
  bytes.numbers = {1, -2, 3, -4, 5, 127};
  bytes.locked = true;
  bytes.description = "a 2 x 3 byte array";
  g.set(bytes);
  g.set(Parameter::make_int16("INTS", {-32768, -1, 0, 32767}));
  Parameter cube = Parameter::make_float("CUBE", {0.5, -1.25, 3e10, -4e-10, 5, 6, 7, 8});
  cube.dimensions = {2, 2, 2};
  g.set(cube);
  g.set(Parameter::make_float("SCALAR", {2.5}));
  g.set(Parameter::make_string("WORD", "hello"));
  g.set(Parameter::make_strings("WORDS", {"ab", "cde", ""}));
  return params;
}

Parameters round_trip(const Parameters& params) {
  ByteWriter out;
  params.write(out);
  ByteReader in(out.bytes(), "params");
  return Parameters::read(in, 0);
}

TEST(C3dParameters, EveryTypeRoundTrips) {
  const Parameters back = round_trip(typed_parameters());
  ASSERT_EQ(back.groups.size(), 1u);
  const Group& g = back.groups[0];
  EXPECT_EQ(g.name, "TEST");
  EXPECT_EQ(g.description, "every type");
  EXPECT_TRUE(g.locked);
  EXPECT_EQ(g.id, 1);
  const Parameter* bytes = back.find("test", "bytes");  // case-insensitive
  ASSERT_NE(bytes, nullptr);
  EXPECT_EQ(bytes->type, ParameterType::kByte);
  EXPECT_EQ(bytes->dimensions, (std::vector<int>{2, 3}));
  EXPECT_EQ(bytes->ints(), (std::vector<int>{1, -2, 3, -4, 5, 127}));
  EXPECT_TRUE(bytes->locked);
  EXPECT_EQ(bytes->description, "a 2 x 3 byte array");
  EXPECT_EQ(back.find("TEST", "INTS")->ints(), (std::vector<int>{-32768, -1, 0, 32767}));
  EXPECT_FALSE(back.find("TEST", "INTS")->locked);
  const Parameter* cube = back.find("TEST", "CUBE");
  EXPECT_EQ(cube->dimensions, (std::vector<int>{2, 2, 2}));
  EXPECT_EQ(cube->element_count(), 8u);
  EXPECT_EQ(cube->numbers[2], static_cast<double>(3e10f));
  EXPECT_EQ(cube->numbers[3], static_cast<double>(-4e-10f));
  EXPECT_TRUE(back.find("TEST", "SCALAR")->dimensions.empty());
  EXPECT_EQ(back.find("TEST", "SCALAR")->numbers, std::vector<double>{2.5});
  EXPECT_EQ(back.find("TEST", "WORD")->string(), "hello");
  EXPECT_EQ(back.find("TEST", "WORDS")->dimensions, (std::vector<int>{3, 3}));
  EXPECT_EQ(back.find("TEST", "WORDS")->strings(), (std::vector<std::string>{"ab", "cde", ""}));
  EXPECT_EQ(back.find("TEST", "MISSING"), nullptr);
}

TEST(C3dParameters, ThreeDimensionalCharArrayIsAFlatListOfStrings) {
  Parameters params;
  Parameter p;
  p.name = "GRID";
  p.type = ParameterType::kChar;
  p.dimensions = {2, 2, 3};
  p.chars = "a b c d e f ";
  params.set("G", p);
  EXPECT_EQ(round_trip(params).find("G", "GRID")->strings(),
            (std::vector<std::string>{"a", "b", "c", "d", "e", "f"}));
}

// A hand-made section: the parameter comes before its group (allowed by the C3D manual), the
// group's id is stored negated and its name length negated (locked).
TEST(C3dParameters, ParameterBeforeItsGroup) {
  ByteWriter out;
  out.u8(1);
  out.u8(0x50);
  out.u8(1);
  out.u8(84);
  // Parameter "RATE" of group 3: float scalar 60.
  out.i8(4);
  out.i8(3);
  out.chars("RATE");
  out.i16(2 + 1 + 1 + 4 + 1);  // offset: itself, type, ndims, value, description length
  out.i8(4);
  out.u8(0);
  out.f32(60.0f);
  out.u8(0);
  // Group 3 "POINT", locked.
  out.i8(-5);
  out.i8(-3);
  out.chars("POINT");
  out.i16(0);  // the last record
  out.u8(2);
  out.chars("3D");
  out.pad_to_block();
  ByteReader in(out.bytes(), "hand.c3d");
  const Parameters params = Parameters::read(in, 0);
  ASSERT_EQ(params.groups.size(), 1u);
  EXPECT_EQ(params.groups[0].id, 3);
  EXPECT_TRUE(params.groups[0].locked);
  EXPECT_EQ(params.groups[0].description, "3D");
  ASSERT_NE(params.find("POINT", "RATE"), nullptr);
  EXPECT_EQ(params.find("POINT", "RATE")->numbers, std::vector<double>{60.0});
  EXPECT_EQ(params.find("POINT", "RATE")->file_offset, 4u);
}

TEST(C3dParameters, DuplicateGroupIdIsAnError) {
  ByteWriter out;
  for (int v : {1, 0x50, 1, 84}) out.u8(static_cast<std::uint8_t>(v));
  for (const char* name : {"AAA", "BBB"}) {
    out.i8(3);
    out.i8(-1);
    out.chars(name);
    out.i16(std::string(name) == "AAA" ? 3 : 0);
    out.u8(0);
  }
  out.pad_to_block();
  ByteReader in(out.bytes(), "dup.c3d");
  try {
    Parameters::read(in, 0);
    FAIL() << "expected DataError";
  } catch (const DataError& e) {
    EXPECT_NE(std::string(e.what()).find("byte 13:"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("already used by group 'AAA'"), std::string::npos) << e.what();
  }
}

TEST(C3dParameters, WriterRejectsWhatTheFormatCannotHold) {
  Parameters params;
  Parameter p = Parameter::make_int16("BIG", std::vector<int>(300, 1));  // dimension > 255
  params.set("G", p);
  ByteWriter out;
  EXPECT_THROW(params.write(out), DataError);
  Parameters names;
  names.set("G", Parameter::make_int16(std::string(130, 'N'), {1}));
  ByteWriter out2;
  EXPECT_THROW(names.write(out2), DataError);
}

TEST(C3dBytes, FloatEncodings) {
  // 1.0f: IEEE 0x3F800000. VAX F stores 4x the IEEE bit pattern's value with words swapped:
  // 0x40800000 -> bytes 80 40 00 00.
  const unsigned char ieee_le[4] = {0x00, 0x00, 0x80, 0x3f};
  const unsigned char ieee_be[4] = {0x3f, 0x80, 0x00, 0x00};
  const unsigned char vax[4] = {0x80, 0x40, 0x00, 0x00};
  EXPECT_EQ(decode_ieee_le(ieee_le), 1.0f);
  EXPECT_EQ(decode_ieee_be(ieee_be), 1.0f);
  EXPECT_EQ(decode_vax_f(vax), 1.0f);
  const unsigned char vax_fraction[4] = {0x48, 0x43, 0x00, 0x00};  // 50.0 (IEEE bits of 200.0, words swapped)
  EXPECT_EQ(decode_vax_f(vax_fraction), 50.0f);
}

}  // namespace
}  // namespace gesturegru::motion::c3d

namespace gesturegru::motion::c3d {
namespace {

// An integer-storage file assembled from the section classes: 2 points, 3 frames, 1 unsigned
// analog channel with 2 samples per frame.
std::string integer_file(bool unsigned_analog) {
  Parameters params;
  params.set("POINT", Parameter::make_int16("USED", {2}));
  params.set("POINT", Parameter::make_float("SCALE", {0.5}));
  params.set("POINT", Parameter::make_float("RATE", {25.0}));
  params.set("POINT", Parameter::make_strings("LABELS", {"L1", "L2"}));
  params.set("ANALOG", Parameter::make_int16("USED", {1}));
  params.set("ANALOG", Parameter::make_float("RATE", {50.0}));
  params.set("ANALOG", Parameter::make_float("SCALE", {0.25}, true));
  params.set("ANALOG", Parameter::make_int16("OFFSET", {unsigned_analog ? -25536 : 100}, true));  // 40000 unsigned
  if (unsigned_analog) params.set("ANALOG", Parameter::make_string("FORMAT", "UNSIGNED"));
  ByteWriter probe;
  const int blocks = params.write(probe);

  Header h;
  h.num_points = 2;
  h.analog_words_per_frame = 2;
  h.analog_samples_per_frame = 2;
  h.first_frame = 1;
  h.last_frame = 3;
  h.scale = 0.5f;
  h.data_block = 2 + blocks;
  h.frame_rate = 25.0f;
  ByteWriter out;
  h.write(out);
  params.write(out);
  for (int f = 0; f < 3; ++f) {
    for (int p = 0; p < 2; ++p) {
      out.i16(static_cast<std::int16_t>(10 * f + p));
      out.i16(static_cast<std::int16_t>(-10 * f));
      out.i16(static_cast<std::int16_t>(100 + p));
      // Point 1 is invalid in frame 1; otherwise camera mask 0x05 and residual byte 7.
      out.i16(f == 1 && p == 1 ? std::int16_t(-1) : std::int16_t(0x0507));
    }
    for (int s = 0; s < 2; ++s) out.i16(static_cast<std::int16_t>(static_cast<std::uint16_t>(unsigned_analog ? 40000 + f * 2 + s : 100 + f * 2 + s)));
  }
  out.pad_to_block();
  return out.bytes();
}

TEST(C3dIntegerStorage, PointsResidualsAndSignedAnalog) {
  const File f = parse_c3d(integer_file(false), "int.c3d");
  ASSERT_EQ(f.num_frames(), 3);
  EXPECT_DOUBLE_EQ(f.points.position(2, 1).x(), 21 * 0.5);
  EXPECT_DOUBLE_EQ(f.points.position(2, 1).y(), -20 * 0.5);
  EXPECT_DOUBLE_EQ(f.points.position(2, 1).z(), 101 * 0.5);
  EXPECT_DOUBLE_EQ(f.points.residuals(0, 0), 7 * 0.5);
  EXPECT_EQ(f.points.camera_masks(0, 0), 0x05);
  EXPECT_FALSE(f.points.valid(1, 1));
  EXPECT_TRUE(f.points.position(1, 1).array().isNaN().all());
  EXPECT_TRUE(f.points.valid(1, 0));
  ASSERT_EQ(f.analogs.num_samples(), 6);
  for (int i = 0; i < 6; ++i) EXPECT_DOUBLE_EQ(f.analogs.values(i, 0), i * 0.25);  // (100 + i - 100) x 0.25
  EXPECT_DOUBLE_EQ(f.analog_rate, 50.0);
}

TEST(C3dIntegerStorage, UnsignedAnalog) {
  const File f = parse_c3d(integer_file(true), "uint.c3d");
  EXPECT_TRUE(f.analogs.unsigned_integers);
  EXPECT_DOUBLE_EQ(f.analogs.offsets[0], 40000.0);
  for (int i = 0; i < 6; ++i) EXPECT_DOUBLE_EQ(f.analogs.values(i, 0), i * 0.25);
  // Written as floats and read back: same values, FORMAT dropped.
  const File back = parse_c3d(format_c3d(f), "back.c3d");
  EXPECT_EQ(back.parameters.find("ANALOG", "FORMAT"), nullptr);
  EXPECT_EQ(back.analogs.values, f.analogs.values);
}

}  // namespace
}  // namespace gesturegru::motion::c3d
