// C3D motion-capture files (https://www.c3d.org): reading all three processor formats with
// integer or float storage, and writing Intel float files. The sections are read by Header
// (c3d_header.h), Parameters (c3d_parameters.h) and Data (c3d_data.h); File adds the typed view
// (labels, rates, units, events) the rest of the toolkit uses. See docs/c3d.md.
#pragma once

#include <Eigen/Core>
#include <iosfwd>
#include <string>
#include <string_view>
#include <vector>

#include "gesturegru/motion/c3d_bytes.h"
#include "gesturegru/motion/c3d_data.h"
#include "gesturegru/motion/c3d_header.h"
#include "gesturegru/motion/c3d_parameters.h"

namespace gesturegru::motion::c3d {

struct Event {
  std::string label;
  std::string context;  // EVENT:CONTEXTS ("Left", "Right", ...); "" for header events
  double time = 0.0;    // seconds
  bool displayed = true;
};

class File {
 public:
  std::string source;                // path the file was read from (messages)
  // What the reader repaired, one message each, naming the file (e.g. a header that announces
  // more frames than the data section holds); empty for a consistent file.
  std::vector<std::string> warnings;
  Processor processor = Processor::kIntel;
  Header header;                     // as stored (frame count not capped)
  Parameters parameters;             // as stored (POINT:FRAMES not rewritten)

  // Typed view filled by the reader. The writer writes these back into the header and the
  // POINT / ANALOG groups, over what `parameters` holds.
  int first_frame = 1;               // 1-based number of data frame 0
  double point_rate = 0.0;           // Hz
  double point_scale = -1.0;         // POINT:SCALE: < 0 float storage; |scale| quantises residuals
  std::string point_units;           // POINT:UNITS (first entry when it is an array)
  std::vector<std::string> point_labels;        // one per point (LABELS, LABELS2, ...)
  std::vector<std::string> point_descriptions;  // one per point ("" when absent)
  double analog_rate = 0.0;          // Hz
  std::vector<std::string> analog_labels;
  std::vector<std::string> analog_descriptions;
  std::vector<std::string> analog_units;
  // EVENT group events when it defines any, else the header events (read view; the writer keeps
  // the EVENT group through `parameters` and the header events through `header.events`).
  std::vector<Event> events;

  PointData points;
  AnalogData analogs;

  int num_frames() const { return points.num_frames(); }
  int num_points() const { return points.num_points(); }
  // Index of the point with this label (exact, case-insensitive); -1 when absent.
  int find_point(std::string_view label) const;
};

// Parses a whole file held in memory; `path` names it in DataError messages, which also give the
// byte offset and what was expected. A frame count larger than the data section holds is reduced
// to the frames present, with a message in File::warnings; the overloads with `log` also write
// each as a "warning: ..." line to it.
File parse_c3d(std::string_view bytes, const std::string& path);
File read_c3d(const std::string& path);
File parse_c3d(std::string_view bytes, const std::string& path, std::ostream& log);
File read_c3d(const std::string& path, std::ostream& log);

// Intel processor, float storage. Header, parameters (all groups of `file.parameters`, with
// POINT and ANALOG rewritten from the typed fields) and data; the file is written atomically.
std::string format_c3d(const File& file);
void write_c3d(const std::string& path, const File& file);

// A file holding only points: positions F x 3P (NaN = invalid), residuals 0 for valid samples.
File make_point_file(const std::vector<std::string>& labels, const Eigen::MatrixXd& positions, double rate,
                     const std::string& units = "mm");

}  // namespace gesturegru::motion::c3d
