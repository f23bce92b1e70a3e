#include "gesturegru/motion/c3d.h"

#include <cmath>
#include <ostream>
#include <limits>

#include "gesturegru/util/atomic_file.h"
#include "gesturegru/util/error.h"

namespace gesturegru::motion::c3d {

int File::find_point(std::string_view label) const {
  for (std::size_t i = 0; i < point_labels.size(); ++i) {
    if (same_name(point_labels[i], label)) return static_cast<int>(i);
  }
  return -1;
}

namespace {

// ------------------------------------------------------------------ typed parameter access

std::string qualified(const std::string& group, const std::string& name) { return group + ":" + name; }

bool is_numeric(const Parameter& p) { return p.type != ParameterType::kChar; }

// First value of a numeric parameter; DataError at the record when it is char or empty.
double scalar_value(const ByteReader& in, const Parameter& p, const std::string& group) {
  if (!is_numeric(p) || p.numbers.empty()) {
    in.fail(p.file_offset, "expected a numeric value for " + qualified(group, p.name) + ", found " +
                               parameter_type_name(p.type) + " with " + std::to_string(p.element_count()) +
                               " elements");
  }
  return p.numbers[0];
}

// Count parameters (USED) are int16 but counts above 32767 only make sense unsigned.
int count_value(const ByteReader& in, const Parameter& p, const std::string& group) {
  double v = scalar_value(in, p, group);
  if (p.type == ParameterType::kInt16 && v < 0) v += 65536.0;
  if (!(v >= 0) || v > 65535.0) in.fail(p.file_offset, "expected a count for " + qualified(group, p.name));
  return static_cast<int>(v);
}

// Part k of a list continued in numbered parameters: LABELS, LABELS2, LABELS3, ...
std::string numbered(const std::string& base, int k) { return k == 1 ? base : base + std::to_string(k); }

// The parts concatenated: a char array dimension is at most 255, so software with more than 255
// points (Vicon Nexus, Qualisys) continues in numbered parameters.
std::vector<std::string> numbered_strings(const Parameters& params, const std::string& group, const std::string& base) {
  std::vector<std::string> out;
  const Group* g = params.find(group);
  if (!g) return out;
  for (int k = 1;; ++k) {
    const Parameter* p = g->find(numbered(base, k));
    if (!p || p->type != ParameterType::kChar) break;
    for (auto& s : p->strings()) out.push_back(std::move(s));
  }
  return out;
}

// The first `count` strings, padded with `fill + index` (or "") when the file has fewer.
std::vector<std::string> first_n(std::vector<std::string> all, int count, const std::string& fill) {
  // ADTech AMASS (the C3D.org Sample01 files) writes POINT:LABELS with 48 entries for 26 used
  // points and ANALOG:LABELS with 32 for 16 channels: only the first USED belong to the data.
  if (static_cast<int>(all.size()) > count) all.resize(count);
  while (static_cast<int>(all.size()) < count) {
    all.push_back(fill.empty() ? std::string() : fill + std::to_string(all.size() + 1));
  }
  return all;
}

std::vector<double> per_channel(const ByteReader& in, const Parameters& params, const std::string& name, int channels,
                                double fallback) {
  const Parameter* p = params.find("ANALOG", name);
  if (!p) return std::vector<double>(channels, fallback);
  if (!is_numeric(*p) || static_cast<int>(p->numbers.size()) < channels) {
    in.fail(p->file_offset, "expected " + std::to_string(channels) + " numeric values in ANALOG:" + name +
                                " (one per channel of ANALOG:USED), found " + std::to_string(p->element_count()));
  }
  return std::vector<double>(p->numbers.begin(), p->numbers.begin() + channels);
}

// Frame count from TRIAL:ACTUAL_START_FIELD / ACTUAL_END_FIELD (two int16 words: low, high).
// Vicon Nexus writes these for takes longer than the header's 16-bit last frame can hold.
long long trial_field(const Parameter* p) {
  if (!p || !is_numeric(*p) || p->numbers.size() < 2) return -1;
  const auto low = static_cast<std::uint16_t>(static_cast<std::int16_t>(p->numbers[0]));
  const auto high = static_cast<std::uint16_t>(static_cast<std::int16_t>(p->numbers[1]));
  return static_cast<long long>(low) | (static_cast<long long>(high) << 16);
}

std::vector<Event> parameter_events(const ByteReader& in, const Parameters& params) {
  std::vector<Event> events;
  const Parameter* used = params.find("EVENT", "USED");
  const int n = used ? count_value(in, *used, "EVENT") : 0;
  if (n == 0) return events;
  const Parameter* times = params.find("EVENT", "TIMES");
  if (!times || !is_numeric(*times) || times->numbers.size() < 2 * static_cast<std::size_t>(n)) {
    in.fail(times ? times->file_offset : used->file_offset,
            "expected EVENT:TIMES with 2 x " + std::to_string(n) + " values (minutes, seconds) for EVENT:USED = " +
                std::to_string(n));
  }
  const auto labels = first_n(numbered_strings(params, "EVENT", "LABELS"), n, "");
  const auto contexts = first_n(numbered_strings(params, "EVENT", "CONTEXTS"), n, "");
  for (int e = 0; e < n; ++e) {
    events.push_back({labels[e], contexts[e], 60.0 * times->numbers[2 * e] + times->numbers[2 * e + 1]});
  }
  return events;
}

// Where the parameter section starts (its block number lives in the header, the processor that
// decides the byte order of the header's words in the section's fourth byte).
struct ParameterSection {
  int block = 0;
  std::size_t start = 0;
};

ParameterSection read_processor(ByteReader& in, File& file) {
  in.require(0, kBlockSize, "the 512-byte header");
  ParameterSection section;
  section.block = in.u8(Header::kParameterBlockByte, "parameter block number");
  if (section.block < 2) {
    in.fail(Header::kParameterBlockByte,
            "expected the parameter block number (>= 2, block 1 is the header), found " + std::to_string(section.block));
  }
  section.start = static_cast<std::size_t>(section.block - 1) * kBlockSize;
  if (section.start + 4 > in.size()) {
    in.fail(Header::kParameterBlockByte, "parameter block " + std::to_string(section.block) +
                                             ": its 4-byte section header at byte " + std::to_string(section.start) +
                                             " lies past the end of the file (" + std::to_string(in.size()) + " bytes)");
  }
  // Bytes 1-2 of the section (first block, key 0x50) are not checked: the Optotrak writer leaves
  // them 0 and readers ignore them.
  const int processor = in.u8(section.start + 3, "processor type");
  if (processor != 84 && processor != 85 && processor != 86) {
    in.fail(section.start + 3, "expected processor type 84 (Intel), 85 (DEC) or 86 (MIPS), found " +
                                   std::to_string(processor));
  }
  file.processor = static_cast<Processor>(processor);
  in.set_processor(file.processor);
  return section;
}

// POINT: scale, rate, units, labels and descriptions of the header's points.
void read_points(const ByteReader& in, File& file) {
  const Header& h = file.header;
  const Parameters& params = file.parameters;
  const int num_points = h.num_points;
  if (const Parameter* used = params.find("POINT", "USED")) {
    const int declared = count_value(in, *used, "POINT");
    if (declared != num_points) {
      // The header's count sets the frame layout, so it wins.
      file.warnings.push_back("'" + file.source + "': POINT:USED = " + std::to_string(declared) +
                              " but the header has " + std::to_string(num_points) + " points; using the header");
    }
  }
  file.point_scale = h.scale;
  std::size_t scale_offset = Header::kScaleByte;
  if (const Parameter* scale = params.find("POINT", "SCALE")) {
    file.point_scale = scalar_value(in, *scale, "POINT");
    scale_offset = scale->file_offset;
  }
  if (!std::isfinite(file.point_scale) || (file.point_scale == 0.0 && num_points > 0)) {
    in.fail(scale_offset, "expected a nonzero finite POINT:SCALE (< 0 float storage, > 0 integer storage)");
  }
  file.point_rate = h.frame_rate;
  if (const Parameter* rate = params.find("POINT", "RATE")) {
    const double r = scalar_value(in, *rate, "POINT");
    if (!std::isfinite(r) || r < 0.0) in.fail(rate->file_offset, "expected POINT:RATE >= 0, found " + std::to_string(r));
    if (r > 0.0) file.point_rate = r;  // 0 appears in analog-only files; the header rate stands
  }
  // Optotrak writes POINT:UNITS as one "mm" per point; the first entry is the unit.
  const Parameter* units = params.find("POINT", "UNITS");
  if (units && units->type == ParameterType::kChar) file.point_units = units->string();
  file.point_labels = first_n(numbered_strings(params, "POINT", "LABELS"), num_points, "POINT");
  file.point_descriptions = first_n(numbered_strings(params, "POINT", "DESCRIPTIONS"), num_points, "");
}

// ANALOG: channels and samples per frame (checked against the header's words per frame), the
// conversion of raw words, rate, labels, descriptions and units. Returns the conversion (values
// empty); its scales hold one entry per stored channel.
AnalogData read_analog(const ByteReader& in, File& file) {
  const Header& h = file.header;
  const Parameters& params = file.parameters;
  int analog_channels = 0;
  if (const Parameter* used = params.find("ANALOG", "USED")) analog_channels = count_value(in, *used, "ANALOG");
  int samples_per_frame = 0;
  if (h.analog_words_per_frame > 0) {
    if (analog_channels == 0) {
      in.fail(Header::kAnalogWordsByte, "header has " + std::to_string(h.analog_words_per_frame) +
                                            " analog words per frame but ANALOG:USED is missing or 0");
    }
    if (h.analog_words_per_frame % analog_channels != 0) {
      in.fail(Header::kAnalogWordsByte, "expected analog words per frame (" + std::to_string(h.analog_words_per_frame) +
                                            ") to be a multiple of ANALOG:USED (" + std::to_string(analog_channels) + ")");
    }
    samples_per_frame = h.analog_words_per_frame / analog_channels;
  } else {
    analog_channels = 0;  // channels described but no samples stored
  }
  AnalogData scaling;
  scaling.samples_per_frame = samples_per_frame;
  scaling.scales = per_channel(in, params, "SCALE", analog_channels, 1.0);
  scaling.offsets = per_channel(in, params, "OFFSET", analog_channels, 0.0);
  if (const Parameter* gen = params.find("ANALOG", "GEN_SCALE")) scaling.gen_scale = scalar_value(in, *gen, "ANALOG");
  if (const Parameter* format = params.find("ANALOG", "FORMAT")) {
    scaling.unsigned_integers = same_name(format->string(), "UNSIGNED");
  }
  if (scaling.unsigned_integers) {
    // Offsets of unsigned data are unsigned too (2048 fits either way, 40000 does not).
    for (double& o : scaling.offsets) {
      if (o < 0) o += 65536.0;
    }
  }
  file.analog_rate = file.point_rate * samples_per_frame;
  if (const Parameter* rate = params.find("ANALOG", "RATE"); rate && analog_channels > 0) {
    const double r = scalar_value(in, *rate, "ANALOG");
    if (!std::isfinite(r) || r <= 0.0) in.fail(rate->file_offset, "expected ANALOG:RATE > 0, found " + std::to_string(r));
    file.analog_rate = r;
  }
  file.analog_labels = first_n(numbered_strings(params, "ANALOG", "LABELS"), analog_channels, "CHANNEL");
  file.analog_descriptions = first_n(numbered_strings(params, "ANALOG", "DESCRIPTIONS"), analog_channels, "");
  file.analog_units = first_n(numbered_strings(params, "ANALOG", "UNITS"), analog_channels, "");
  return scaling;
}

// The data section's layout: the frame count (the header's, or TRIAL's for long takes), bounded by
// the frames the file holds, and the frame size of the points and analog channels read.
DataLayout data_layout(const ByteReader& in, File& file, const ParameterSection& section, const AnalogData& analog) {
  const Header& h = file.header;
  file.first_frame = h.first_frame;
  long long frames = h.frame_count();
  if (h.last_frame == 65535) {
    const Group* trial = file.parameters.find("TRIAL");
    const long long start = trial_field(trial ? trial->find("ACTUAL_START_FIELD") : nullptr);
    const long long end = trial_field(trial ? trial->find("ACTUAL_END_FIELD") : nullptr);
    if (start >= 1 && end >= start) {
      file.first_frame = static_cast<int>(start);
      frames = end - start + 1;
    }
  }

  DataLayout layout;
  layout.num_points = h.num_points;
  layout.analog_channels = static_cast<int>(analog.scales.size());
  layout.analog_samples_per_frame = analog.samples_per_frame;
  layout.float_storage = file.point_scale < 0.0 || (h.num_points == 0 && h.scale < 0.0f);
  layout.point_scale = file.point_scale;
  const std::size_t frame_bytes = layout.frame_bytes();
  if (frames > 0 && frame_bytes > 0) {
    if (h.data_block < 2) {
      in.fail(Header::kDataBlockByte, "expected the data block number (>= 2), found " + std::to_string(h.data_block));
    }
    const std::size_t data_start = static_cast<std::size_t>(h.data_block - 1) * kBlockSize;
    if (data_start < section.start + kBlockSize) {
      in.fail(Header::kDataBlockByte, "data block " + std::to_string(h.data_block) +
                                          " overlaps the parameter section (block " + std::to_string(section.block) + ")");
    }
    if (data_start >= in.size()) {
      in.fail(Header::kDataBlockByte, "data block " + std::to_string(h.data_block) + " starts at byte " +
                                          std::to_string(data_start) + ", past the end of the file (" +
                                          std::to_string(in.size()) + " bytes)");
    }
    layout.start = data_start;
    const long long available = static_cast<long long>((in.size() - data_start) / frame_bytes);
    if (available == 0) {
      in.fail(data_start, "expected " + std::to_string(frames) + " frames of " + std::to_string(frame_bytes) +
                              " bytes, but the file ends at byte " + std::to_string(in.size()) +
                              " before the first frame is complete");
    }
    if (frames > available) {
      // Optotrak (NDI) files claim more frames in the header and POINT:FRAMES than they store
      // (Optotrak.c3d: 1149 announced, 29 present); ezc3d and this reader keep the frames present.
      file.warnings.push_back("'" + file.source + "': header announces " + std::to_string(frames) + " frames (" +
                              std::to_string(h.first_frame) + ".." + std::to_string(h.last_frame) +
                              ") but the data section from byte " + std::to_string(data_start) + " holds only " +
                              std::to_string(available) + " frames of " + std::to_string(frame_bytes) +
                              " bytes; reading " + std::to_string(available));
      frames = available;
    }
  } else if (frames > 0) {
    frames = std::min<long long>(frames, 65535);  // nothing stored per frame: no memory at stake
  }
  layout.num_frames = static_cast<int>(std::max<long long>(frames, 0));
  return layout;
}

// EVENT parameters, or the header's events when there are none.
std::vector<Event> read_events(const ByteReader& in, const File& file) {
  std::vector<Event> events = parameter_events(in, file.parameters);
  if (events.empty()) {
    for (const auto& e : file.header.events) events.push_back({e.label, "", e.time, e.displayed});
  }
  return events;
}

}  // namespace

// The sections in file order, as ezc3d reads them: header, parameters, points, analogs, data, events.
File parse_c3d(std::string_view bytes, const std::string& path) {
  ByteReader in(bytes, path);
  File file;
  file.source = path;
  // The processor byte lives in the parameter section, and the header's words depend on it.
  const ParameterSection section = read_processor(in, file);
  file.header = Header::read(in);
  const std::size_t declared_data_start =
      static_cast<std::size_t>(file.header.data_block > 0 ? file.header.data_block - 1 : 0) * kBlockSize;
  file.parameters = Parameters::read(in, section.start,
                                     declared_data_start > section.start ? declared_data_start : in.size());
  read_points(in, file);
  const AnalogData scaling = read_analog(in, file);
  const DataLayout layout = data_layout(in, file, section, scaling);
  Data data = Data::read(in, layout, scaling);
  file.points = std::move(data.points);
  file.analogs = std::move(data.analogs);
  file.events = read_events(in, file);
  return file;
}

File read_c3d(const std::string& path) {
  return parse_c3d(read_file(path), path);
}

File parse_c3d(std::string_view bytes, const std::string& path, std::ostream& log) {
  File file = parse_c3d(bytes, path);
  for (const std::string& w : file.warnings) log << "warning: " << w << "\n";
  return file;
}

File read_c3d(const std::string& path, std::ostream& log) {
  return parse_c3d(read_file(path), path, log);
}

namespace {

// Writes LABELS, LABELS2, ... in chunks of at most 255 strings (the limit of one dimension).
void set_numbered_strings(Group& g, const std::string& base, const std::vector<std::string>& values) {
  // Drop what the source file had, however many parts.
  g.remove(base);
  for (int k = 2; g.find(numbered(base, k)); ++k) g.remove(numbered(base, k));
  constexpr std::size_t kChunk = 255;
  std::size_t done = 0;
  int part = 1;
  do {
    const std::size_t n = std::min(kChunk, values.size() - done);
    std::vector<std::string> chunk(values.begin() + done, values.begin() + done + n);
    g.set(Parameter::make_strings(numbered(base, part), chunk));
    done += n;
    ++part;
  } while (done < values.size());
}

void check_string_lengths(const std::vector<std::string>& values, const std::string& what) {
  for (const auto& v : values) {
    if (v.size() > 255) throw DataError("C3D writer: " + what + " '" + v.substr(0, 20) + "...' exceeds 255 characters");
  }
}

Parameters writer_parameters(const File& file, int data_block, int frames) {
  Parameters params = file.parameters;
  const int P = file.num_points();
  const int C = file.analogs.num_channels();
  if (P > 32767 || C > 32767) throw DataError("C3D writer: more than 32767 points or analog channels");
  if (static_cast<int>(file.point_labels.size()) != P) {
    throw DataError("C3D writer: " + std::to_string(file.point_labels.size()) + " point labels for " +
                    std::to_string(P) + " points");
  }
  if (static_cast<int>(file.analog_labels.size()) != C) {
    throw DataError("C3D writer: " + std::to_string(file.analog_labels.size()) + " analog labels for " +
                    std::to_string(C) + " channels");
  }
  check_string_lengths(file.point_labels, "point label");
  check_string_lengths(file.point_descriptions, "point description");
  check_string_lengths(file.analog_labels, "analog label");

  Group& point = params.group("POINT", "3-D point parameters");
  point.set(Parameter::make_int16("USED", {P}));
  if (frames <= 32767) {
    point.set(Parameter::make_int16("FRAMES", {frames}));
  } else {
    point.set(Parameter::make_float("FRAMES", {static_cast<double>(frames)}));
  }
  point.set(Parameter::make_float("SCALE", {-std::abs(file.point_scale)}));
  point.set(Parameter::make_float("RATE", {file.point_rate}));
  point.set(Parameter::make_int16("DATA_START", {data_block}));
  point.set(Parameter::make_string("UNITS", file.point_units));
  set_numbered_strings(point, "LABELS", file.point_labels);
  set_numbered_strings(point, "DESCRIPTIONS", first_n(file.point_descriptions, P, ""));

  Group& analog = params.group("ANALOG", "analog data parameters");
  analog.set(Parameter::make_int16("USED", {C}));
  analog.set(Parameter::make_float("RATE", {C > 0 ? file.analog_rate : file.point_rate}));
  analog.set(Parameter::make_float("GEN_SCALE", {file.analogs.gen_scale}));
  analog.set(Parameter::make_float("SCALE", file.analogs.scales, true));
  {
    // OFFSET is int16 in the C3D manual; the writer keeps offsets that are whole numbers that way.
    bool integral = true;
    for (double o : file.analogs.offsets) integral = integral && o == std::round(o) && std::abs(o) <= 32767;
    std::vector<int> as_int;
    for (double o : file.analogs.offsets) as_int.push_back(static_cast<int>(o));
    analog.set(integral ? Parameter::make_int16("OFFSET", as_int, true)
                        : Parameter::make_float("OFFSET", file.analogs.offsets, true));
  }
  analog.remove("FORMAT");  // float storage has no signed/unsigned integers
  set_numbered_strings(analog, "LABELS", file.analog_labels);
  set_numbered_strings(analog, "DESCRIPTIONS", first_n(file.analog_descriptions, C, ""));
  set_numbered_strings(analog, "UNITS", first_n(file.analog_units, C, ""));

  const long long last = static_cast<long long>(file.first_frame) + frames - 1;
  if (last > 65535) {
    // The Vicon convention for long takes (the header's last frame is 16-bit).
    Group& trial = params.group("TRIAL", "trial parameters");
    const long long first = file.first_frame;
    trial.set(Parameter::make_int16("ACTUAL_START_FIELD", {static_cast<std::int16_t>(first & 0xffff),
                                                           static_cast<std::int16_t>(first >> 16)}));
    trial.set(Parameter::make_int16("ACTUAL_END_FIELD", {static_cast<std::int16_t>(last & 0xffff),
                                                         static_cast<std::int16_t>(last >> 16)}));
  }
  return params;
}

}  // namespace

std::string format_c3d(const File& file) {
  const int frames = file.num_frames();
  if (!(file.point_rate > 0.0) || !std::isfinite(file.point_rate)) {
    throw DataError("C3D writer: point rate must be positive, found " + std::to_string(file.point_rate));
  }
  if (file.first_frame < 1 || file.first_frame > 65535) throw DataError("C3D writer: first frame must be in 1..65535");
  if (file.analogs.num_channels() > 0 && file.analogs.samples_per_frame < 1) {
    throw DataError("C3D writer: analog channels need samples_per_frame >= 1");
  }

  // The parameter section's size does not depend on DATA_START's value, so a first pass finds
  // the block count and the second writes the final section.
  ByteWriter probe;
  const int blocks = writer_parameters(file, 0, frames).write(probe);
  const int data_block = 2 + blocks;
  const Parameters params = writer_parameters(file, data_block, frames);

  Header h = file.header;
  h.parameter_block = 2;
  h.num_points = file.num_points();
  const long long analog_words = static_cast<long long>(file.analogs.num_channels()) * file.analogs.samples_per_frame;
  if (analog_words > 65535) throw DataError("C3D writer: more than 65535 analog samples per frame");
  h.analog_words_per_frame = static_cast<int>(analog_words);
  h.analog_samples_per_frame = file.analogs.num_channels() > 0 ? file.analogs.samples_per_frame : 0;
  h.first_frame = file.first_frame;
  h.last_frame = static_cast<int>(std::min<long long>(65535, static_cast<long long>(file.first_frame) + frames - 1));
  h.scale = static_cast<float>(-std::abs(file.point_scale));
  h.data_block = data_block;
  h.frame_rate = static_cast<float>(file.point_rate);
  h.label_range_key = 0;
  h.label_range_block = 0;

  ByteWriter out;
  h.write(out);
  params.write(out);
  Data data;
  data.points = file.points;
  data.analogs = file.analogs;
  data.write(out, h.scale);
  out.pad_to_block();
  return std::move(out.bytes());
}

void write_c3d(const std::string& path, const File& file) { write_file_atomically(path, format_c3d(file)); }

File make_point_file(const std::vector<std::string>& labels, const Eigen::MatrixXd& positions, double rate,
                     const std::string& units) {
  if (positions.cols() != 3 * static_cast<Eigen::Index>(labels.size())) {
    throw DataError("C3D: " + std::to_string(positions.cols()) + " position columns for " +
                    std::to_string(labels.size()) + " labels (expected 3 per label)");
  }
  File file;
  file.point_rate = rate;
  file.point_scale = -1.0;
  file.point_units = units;
  file.point_labels = labels;
  file.point_descriptions.assign(labels.size(), "");
  const int F = static_cast<int>(positions.rows());
  const int P = static_cast<int>(labels.size());
  file.points.resize(F, P);
  file.points.positions = positions;
  file.points.camera_masks.setZero();
  for (int f = 0; f < F; ++f) {
    for (int p = 0; p < P; ++p) {
      file.points.residuals(f, p) = positions.block<1, 3>(f, 3 * p).allFinite() ? 0.0 : -1.0;
    }
  }
  file.header.last_frame = F;
  file.header.frame_rate = static_cast<float>(rate);
  return file;
}

}  // namespace gesturegru::motion::c3d
