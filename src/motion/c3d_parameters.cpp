#include "gesturegru/motion/c3d_parameters.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <map>
#include <utility>

#include "gesturegru/util/error.h"
#include "gesturegru/util/text.h"

namespace gesturegru::motion::c3d {

const char* parameter_type_name(ParameterType t) {
  switch (t) {
    case ParameterType::kChar: return "char";
    case ParameterType::kByte: return "byte";
    case ParameterType::kInt16: return "int16";
    case ParameterType::kFloat: return "float";
  }
  return "unknown";
}

bool same_name(std::string_view a, std::string_view b) { return iequals(a, b); }

namespace {

// The element of `items` (parameters or groups) with this name (same_name), or null.
template <class V>
auto find_named(V& items, std::string_view name) -> decltype(&items.front()) {
  for (auto& item : items) {
    if (same_name(item.name, name)) return &item;
  }
  return nullptr;
}

// A numeric parameter: a scalar for one value unless `as_array`.
template <class V>
Parameter numeric_parameter(const std::string& name, ParameterType type, const std::vector<V>& values, bool as_array) {
  Parameter p;
  p.name = name;
  p.type = type;
  if (as_array || values.size() != 1) p.dimensions = {static_cast<int>(values.size())};
  p.numbers.assign(values.begin(), values.end());
  return p;
}
}  // namespace

// ---------------------------------------------------------------- Parameter

std::size_t Parameter::element_count() const {
  std::size_t n = 1;
  for (int d : dimensions) n *= static_cast<std::size_t>(d);
  return n;
}

std::vector<std::string> Parameter::strings() const {
  std::vector<std::string> out;
  if (type != ParameterType::kChar) return out;
  if (dimensions.size() <= 1) {
    out.push_back(trim_padding(chars));
    return out;
  }
  const std::size_t length = static_cast<std::size_t>(dimensions[0]);
  const std::size_t count = length == 0 ? 0 : chars.size() / length;
  // A zero length with a nonzero count still means that many (empty) strings.
  std::size_t declared = 1;
  for (std::size_t d = 1; d < dimensions.size(); ++d) declared *= static_cast<std::size_t>(dimensions[d]);
  // Such a parameter holds no bytes, so its count is not backed by the file: 0 x 255^6 would make
  // 2.7e14 strings. No count in a C3D file exceeds 65535 (16-bit USED words).
  if (length == 0) declared = std::min<std::size_t>(declared, 65535);
  out.reserve(declared);
  for (std::size_t i = 0; i < declared; ++i) {
    out.push_back(i < count ? trim_padding(chars.substr(i * length, length)) : std::string());
  }
  return out;
}

std::string Parameter::string() const {
  auto all = strings();
  return all.empty() ? std::string() : all.front();
}

std::vector<int> Parameter::ints() const {
  std::vector<int> out;
  out.reserve(numbers.size());
  for (double v : numbers) out.push_back(static_cast<int>(std::lround(v)));
  return out;
}

Parameter Parameter::make_int16(const std::string& name, const std::vector<int>& values, bool as_array) {
  return numeric_parameter(name, ParameterType::kInt16, values, as_array);
}

Parameter Parameter::make_float(const std::string& name, const std::vector<double>& values, bool as_array) {
  return numeric_parameter(name, ParameterType::kFloat, values, as_array);
}

Parameter Parameter::make_string(const std::string& name, const std::string& value) {
  Parameter p = make_strings(name, {value});
  p.dimensions.pop_back();  // one string: dimensions [length]
  return p;
}

Parameter Parameter::make_strings(const std::string& name, const std::vector<std::string>& values) {
  Parameter p;
  p.name = name;
  p.type = ParameterType::kChar;
  std::size_t length = 0;
  for (const auto& v : values) length = std::max(length, v.size());
  p.dimensions = {static_cast<int>(length), static_cast<int>(values.size())};
  for (const auto& v : values) p.chars += v + std::string(length - v.size(), ' ');
  return p;
}

// ---------------------------------------------------------------- Group

const Parameter* Group::find(std::string_view parameter_name) const { return find_named(parameters, parameter_name); }
Parameter* Group::find(std::string_view parameter_name) { return find_named(parameters, parameter_name); }

void Group::set(Parameter parameter) {
  if (Parameter* existing = find(parameter.name)) {
    if (parameter.description.empty()) parameter.description = existing->description;
    parameter.locked = parameter.locked || existing->locked;
    *existing = std::move(parameter);
  } else {
    parameters.push_back(std::move(parameter));
  }
}

void Group::remove(std::string_view parameter_name) {
  parameters.erase(std::remove_if(parameters.begin(), parameters.end(),
                                  [&](const Parameter& p) { return same_name(p.name, parameter_name); }),
                   parameters.end());
}

// ---------------------------------------------------------------- Parameters

const Group* Parameters::find(std::string_view group_name) const { return find_named(groups, group_name); }
Group* Parameters::find(std::string_view group_name) { return find_named(groups, group_name); }

const Parameter* Parameters::find(std::string_view group_name, std::string_view parameter) const {
  const Group* g = find(group_name);
  return g ? g->find(parameter) : nullptr;
}

Group& Parameters::group(const std::string& name, const std::string& description) {
  if (Group* g = find(name)) return *g;
  int next_id = 1;
  for (const auto& g : groups) next_id = std::max(next_id, g.id + 1);
  Group g;
  g.id = next_id;
  g.name = name;
  g.description = description;
  groups.push_back(std::move(g));
  return groups.back();
}

namespace {

// One group record from its description on (`content`: the byte after the next-record word).
Group read_group(const ByteReader& in, std::size_t pos, std::size_t content, int raw_length, int id,
                 const std::string& name) {
  Group g;
  g.id = -id;
  g.name = name;
  g.locked = raw_length < 0;
  g.file_offset = pos;
  const std::size_t desc_length = in.u8(content, "description length of group " + name);
  g.description = in.chars(content + 1, desc_length, "description of group " + name);
  return g;
}

// One parameter record from its data type on: type, dimensions, values, description.
Parameter read_parameter(const ByteReader& in, std::size_t pos, std::size_t content, int raw_length,
                         const std::string& name) {
  Parameter p;
  p.name = name;
  p.locked = raw_length < 0;
  p.file_offset = pos;
  const int type = in.i8(content, "data type of parameter " + name);
  if (type != -1 && type != 1 && type != 2 && type != 4) {
    in.fail(content, "expected data type -1 (char), 1 (byte), 2 (int16) or 4 (float) for parameter '" + name +
                         "', found " + std::to_string(type));
  }
  p.type = static_cast<ParameterType>(type);
  const int num_dims = in.u8(content + 1, "number of dimensions of parameter " + name);
  if (num_dims > 7) {
    in.fail(content + 1, "expected at most 7 dimensions for parameter '" + name + "', found " +
                             std::to_string(num_dims));
  }
  std::size_t count = 1;  // <= 255^7, fits in 64 bits
  for (int d = 0; d < num_dims; ++d) {
    const int dim = in.u8(content + 2 + d, "dimension of parameter " + name);
    p.dimensions.push_back(dim);
    count *= static_cast<std::size_t>(dim);
  }
  const std::size_t element_size = static_cast<std::size_t>(std::abs(type));
  const std::size_t data_pos = content + 2 + num_dims;
  // Checked against the file before anything is allocated: a corrupt dimension byte cannot
  // make us reserve more than the file holds.
  in.require(data_pos, count * element_size,
             std::to_string(count) + " " + parameter_type_name(p.type) + " values of parameter '" + name + "'");
  if (p.type == ParameterType::kChar) {
    p.chars = in.chars(data_pos, count, "char data");
  } else {
    p.numbers.resize(count);
    for (std::size_t i = 0; i < count; ++i) {
      const std::size_t at = data_pos + i * element_size;
      if (p.type == ParameterType::kByte) p.numbers[i] = in.i8(at, "byte value");
      else if (p.type == ParameterType::kInt16) p.numbers[i] = in.i16_at(at);
      else p.numbers[i] = in.f32_at(at);
    }
  }
  const std::size_t desc_pos = data_pos + count * element_size;
  const std::size_t desc_length = in.u8(desc_pos, "description length of parameter " + name);
  p.description = in.chars(desc_pos + 1, desc_length, "description of parameter " + name);
  return p;
}

}  // namespace

Parameters Parameters::read(const ByteReader& in, std::size_t section_start, std::size_t section_end) {
  Parameters out;
  in.require(section_start, 4, "the 4-byte parameter section header");
  out.declared_blocks = in.u8(section_start + 2, "number of parameter blocks");

  struct Pending {
    int group_id;
    Parameter parameter;
  };
  std::vector<Pending> pending;
  std::map<int, std::size_t> group_index;  // id -> index into out.groups

  std::size_t pos = section_start + 4;
  const std::size_t end = std::min(section_end, in.size());
  while (pos < end) {
    const int raw_length = in.i8(pos, "parameter/group name length");
    if (raw_length == 0) break;  // end of the section
    const int id = in.i8(pos + 1, "group id");
    if (id == 0) break;          // some writers end the list with a zeroed record
    const std::size_t name_length = static_cast<std::size_t>(std::abs(raw_length));
    const std::string name = in.chars(pos + 2, name_length, "a " + std::to_string(name_length) + "-character name");
    const std::size_t offset_pos = pos + 2 + name_length;
    // The manual calls this word signed, but a record longer than 32767 bytes (thousands of
    // labels) only works when it is read unsigned; a negative pointer would be meaningless.
    const std::size_t next_offset = in.u16(offset_pos, "offset to the next record of '" + name + "'");
    const std::size_t content = offset_pos + 2;
    if (id < 0) {
      Group g = read_group(in, pos, content, raw_length, id, name);
      if (group_index.count(g.id)) {
        in.fail(pos + 1, "group id " + std::to_string(g.id) + " of '" + name + "' is already used by group '" +
                             out.groups[group_index[g.id]].name + "'");
      }
      group_index[g.id] = out.groups.size();
      out.groups.push_back(std::move(g));
    } else {
      pending.push_back({id, read_parameter(in, pos, content, raw_length, name)});
    }
    if (next_offset == 0) break;  // the last record
    pos = offset_pos + next_offset;
  }

  // Parameters may precede their group in the file, so they are attached at the end.
  for (auto& item : pending) {
    auto it = group_index.find(item.group_id);
    if (it == group_index.end()) {
      in.fail(item.parameter.file_offset + 1, "parameter '" + item.parameter.name + "' belongs to group id " +
                                                  std::to_string(item.group_id) + ", which is not defined");
    }
    out.groups[it->second].set(std::move(item.parameter));
  }
  return out;
}

namespace {

std::string record_name(const Group& g, const Parameter* p) {
  return p ? g.name + ":" + p->name : g.name;
}

void check_name(const Group& g, const Parameter* p) {
  const std::string& name = p ? p->name : g.name;
  if (name.empty() || name.size() > 127) {
    throw DataError("C3D writer: name '" + record_name(g, p) + "' must have 1..127 characters");
  }
  const std::string& description = p ? p->description : g.description;
  if (description.size() > 255) {
    throw DataError("C3D writer: description of '" + record_name(g, p) + "' is longer than 255 characters");
  }
}

}  // namespace

int Parameters::write(ByteWriter& out) const {
  const std::size_t start = out.size();
  out.u8(1);     // first parameter block (unused by readers)
  out.u8(0x50);  // key
  out.u8(0);     // number of blocks, patched below
  out.u8(static_cast<std::uint8_t>(Processor::kIntel));

  std::size_t previous_offset_pos = 0;
  bool have_previous = false;
  auto begin_record = [&](bool locked, const std::string& name, int id) {
    const std::size_t record_start = out.size();
    if (have_previous) {
      const std::size_t distance = record_start - previous_offset_pos;
      if (distance > 0xffff) throw DataError("C3D writer: parameter record before '" + name + "' exceeds 65535 bytes");
      out.patch_i16(previous_offset_pos, static_cast<std::int16_t>(static_cast<std::uint16_t>(distance)));
    }
    const int length = static_cast<int>(name.size());
    out.i8(static_cast<std::int8_t>(locked ? -length : length));
    out.i8(static_cast<std::int8_t>(id));
    out.chars(name);
    previous_offset_pos = out.size();
    have_previous = true;
    out.u16(0);  // offset to the next record; 0 marks the last one
  };

  for (const Group& g : groups) {
    check_name(g, nullptr);
    if (g.id < 1 || g.id > 127) throw DataError("C3D writer: group '" + g.name + "' needs an id in 1..127");
    begin_record(g.locked, g.name, -g.id);
    out.u8(static_cast<std::uint8_t>(g.description.size()));
    out.chars(g.description);
  }
  for (const Group& g : groups) {
    for (const Parameter& p : g.parameters) {
      check_name(g, &p);
      if (p.dimensions.size() > 7) throw DataError("C3D writer: '" + record_name(g, &p) + "' has more than 7 dimensions");
      for (int d : p.dimensions) {
        if (d < 0 || d > 255) throw DataError("C3D writer: '" + record_name(g, &p) + "' has a dimension outside 0..255");
      }
      const std::size_t count = p.element_count();
      if (p.type == ParameterType::kChar ? p.chars.size() != count : p.numbers.size() != count) {
        throw DataError("C3D writer: '" + record_name(g, &p) + "' holds a number of values that differs from its dimensions");
      }
      begin_record(p.locked, p.name, g.id);
      out.i8(static_cast<std::int8_t>(p.type));
      out.u8(static_cast<std::uint8_t>(p.dimensions.size()));
      for (int d : p.dimensions) out.u8(static_cast<std::uint8_t>(d));
      if (p.type == ParameterType::kChar) out.chars(p.chars);
      for (double v : p.numbers) {  // (a char parameter's numbers, if any, are not written)
        if (p.type == ParameterType::kByte) out.i8(static_cast<std::int8_t>(std::lround(v)));
        else if (p.type == ParameterType::kInt16) out.i16(static_cast<std::int16_t>(std::lround(v)));
        else if (p.type == ParameterType::kFloat) out.f32(static_cast<float>(v));
      }
      out.u8(static_cast<std::uint8_t>(p.description.size()));
      out.chars(p.description);
    }
  }
  out.pad_to_block();
  const std::size_t blocks = (out.size() - start) / kBlockSize;
  if (blocks > 255) throw DataError("C3D writer: parameter section needs more than 255 blocks");
  out.patch_u8(start + 2, static_cast<std::uint8_t>(blocks));
  return static_cast<int>(blocks);
}

}  // namespace gesturegru::motion::c3d
