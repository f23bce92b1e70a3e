// C3D parameter section: groups (POINT, ANALOG, EVENT, ...) holding typed parameters that are
// scalars or multi-dimensional arrays of char, byte, int16 or float. Names compare
// case-insensitively, as C3D software treats them.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "gesturegru/motion/c3d_bytes.h"

namespace gesturegru::motion::c3d {

enum class ParameterType : std::int8_t { kChar = -1, kByte = 1, kInt16 = 2, kFloat = 4 };
const char* parameter_type_name(ParameterType t);

class Parameter {
 public:
  std::string name;
  std::string description;
  bool locked = false;                // negative name length in the file
  ParameterType type = ParameterType::kInt16;
  std::vector<int> dimensions;        // empty: scalar; first dimension varies fastest
  std::vector<double> numbers;        // byte / int16 / float values (exact: floats widen losslessly)
  std::string chars;                  // char values; dimensions[0] characters per string
  std::size_t file_offset = 0;        // byte of the record in the file read (messages); 0 if built

  // Product of the dimensions (1 for a scalar).
  std::size_t element_count() const;
  // Char parameter as strings of dimensions[0] characters (one string for a scalar or 1-D array),
  // trailing spaces and NULs removed.
  std::vector<std::string> strings() const;
  // First string, "" when there is none.
  std::string string() const;
  // Values of a numeric parameter rounded to int.
  std::vector<int> ints() const;

  static Parameter make_int16(const std::string& name, const std::vector<int>& values, bool as_array = false);
  static Parameter make_float(const std::string& name, const std::vector<double>& values, bool as_array = false);
  static Parameter make_string(const std::string& name, const std::string& value);
  // Array of strings padded to the longest (dimensions [max_length, count]).
  static Parameter make_strings(const std::string& name, const std::vector<std::string>& values);
};

class Group {
 public:
  int id = 0;                          // positive; stored negated in the file
  std::string name;
  std::string description;
  bool locked = false;
  std::vector<Parameter> parameters;   // in file order
  std::size_t file_offset = 0;

  const Parameter* find(std::string_view parameter_name) const;
  Parameter* find(std::string_view parameter_name);
  // Replaces the parameter of the same name (keeping its description when the new one has none)
  // or appends it.
  void set(Parameter parameter);
  void remove(std::string_view parameter_name);
};

class Parameters {
 public:
  // `section_start` is the byte of the section's 4-byte header; the processor must already be set
  // on `in`. Records are read up to the end-of-list marker or `section_end` (the data section's
  // start: a last "next" pointer into the data ends the list). Every field is range-checked:
  // DataError names the byte offset and what was expected.
  static Parameters read(const ByteReader& in, std::size_t section_start,
                         std::size_t section_end = static_cast<std::size_t>(-1));
  // Intel format starting at a block boundary of `out`; padded to whole blocks. Returns blocks.
  int write(ByteWriter& out) const;

  int declared_blocks = 0;  // byte 3 of the section header in the file read
  std::vector<Group> groups;

  const Group* find(std::string_view group) const;
  Group* find(std::string_view group);
  const Parameter* find(std::string_view group, std::string_view parameter) const;
  // The group of that name, created with the next free id when absent.
  Group& group(const std::string& name, const std::string& description = "");
  void set(const std::string& group_name, Parameter parameter) { group(group_name).set(std::move(parameter)); }
};

// Case-insensitive name comparison (C3D names are upper-case by convention, not always in fact).
bool same_name(std::string_view a, std::string_view b);

}  // namespace gesturegru::motion::c3d
