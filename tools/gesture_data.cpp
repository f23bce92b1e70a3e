// gesture-data: shows what the toolkit's loaders see in a file, and converts between the motion
// and audio files and NumPy arrays (.npy float32 plus an OUT.json sidecar with the columns, the
// frame rate and the units), imports pose arrays (global positions + quaternions) to BVH and cuts
// paired recordings into corpus takes. Thin over the library; docs/tools.md.
#include <CLI/CLI.hpp>
#include <cmath>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <optional>

#include "gesturegru/audio/audio_file.h"
#include "gesturegru/audio/logmel.h"
#include "gesturegru/corpus/cut.h"
#include "gesturegru/motion/bvh.h"
#include "gesturegru/motion/c3d.h"
#include "gesturegru/motion/expmap_representation.h"
#include "gesturegru/motion/pose_import.h"
#include "gesturegru/motion/resample.h"
#include "gesturegru/config/cli.h"
#include "gesturegru/util/error.h"
#include "gesturegru/util/npy.h"
#include "gesturegru/util/text.h"

namespace {

using namespace gesturegru;
using nlohmann::json;

json bvh_info(const std::string& path) {
  const motion::BvhMotion m = motion::read_bvh(path);
  json joints = json::array();
  int end_sites = 0;
  for (const auto& j : m.skeleton.joints) {
    std::vector<std::string> channels;
    for (auto c : j.channels) channels.push_back(motion::channel_name(c));
    joints.push_back({{"name", j.name},
                      {"parent", j.parent < 0 ? json(nullptr) : json(m.skeleton.joints[j.parent].name)},
                      {"channels", channels},
                      {"offset", {j.offset.x(), j.offset.y(), j.offset.z()}}});
    end_sites += j.has_end_site ? 1 : 0;
  }
  return {{"type", "bvh"},
          {"path", path},
          {"frames", m.num_frames()},
          {"frame_time", m.frame_time},
          {"fps", m.fps()},
          {"duration_seconds", m.num_frames() * m.frame_time},
          {"channels", m.skeleton.num_channels()},
          {"num_joints", m.skeleton.joints.size()},
          {"end_sites", end_sites},
          {"joints", joints}};
}

json c3d_info(const std::string& path) {
  const motion::c3d::File f = motion::c3d::read_c3d(path);
  long long invalid = 0;
  for (int fr = 0; fr < f.num_frames(); ++fr) {
    for (int p = 0; p < f.num_points(); ++p) invalid += f.points.valid(fr, p) ? 0 : 1;
  }
  return {{"type", "c3d"},
          {"path", path},
          {"frames", f.num_frames()},
          {"first_frame", f.first_frame},
          {"point_rate", f.point_rate},
          {"duration_seconds", f.point_rate > 0 ? f.num_frames() / f.point_rate : 0.0},
          {"points", f.num_points()},
          {"point_units", f.point_units},
          {"point_labels", f.point_labels},
          {"invalid_samples", invalid},
          {"analog_channels", f.analogs.num_channels()},
          {"analog_rate", f.analog_rate},
          {"analog_labels", f.analog_labels},
          {"events", f.events.size()}};
}

json audio_info(const std::string& path) {
  const audio::AudioInfo a = audio::probe_audio(path);
  return {{"type", "audio"},
          {"path", path},
          {"format", a.format},
          {"sample_rate", a.sample_rate},
          {"channels", a.channels},
          {"frames", a.frames},
          {"duration_seconds", a.sample_rate > 0 ? static_cast<double>(a.frames) / a.sample_rate : 0.0}};
}

int cmd_info(const std::string& path) {
  const std::string e = lower_extension(path);
  // Not BVH or C3D: libsndfile decides what it can read; DataError otherwise.
  const json j = e == ".bvh" ? bvh_info(path) : e == ".c3d" ? c3d_info(path) : audio_info(path);
  std::cout << j.dump(2) << "\n";
  return 0;
}

int cmd_logmel(const std::string& in, const std::string& out, audio::LogMelOptions options) {
  options.validate();
  const audio::AudioClip clip = audio::read_audio(in);
  const audio::LogMelExtractor extractor(options, clip.sample_rate);
  const audio::FeatureMatrix f = extractor.compute(clip);  // DataError names the file
  write_npy(out, f.data(), {static_cast<std::int64_t>(f.rows()), static_cast<std::int64_t>(f.cols())});
  std::vector<std::string> columns;
  char buf[16];
  for (int b = 0; b < options.num_bands; ++b) {
    std::snprintf(buf, sizeof buf, "mel_%02d", b);
    columns.push_back(buf);
  }
  write_npy_sidecar(out, {{"columns", columns},
                          {"fps", options.fps},
                          {"units", "natural log of mel-filtered FFT magnitude (power " +
                                        std::to_string(options.power) + ")"},
                          {"shape", {f.rows(), f.cols()}},
                          {"source", in},
                          {"sample_rate", clip.sample_rate},
                          {"logmel", options.to_json()}});
  std::cerr << out << ": " << f.rows() << " frames x " << f.cols() << " bands at " << options.fps << " fps\n";
  return 0;
}

int cmd_bvh2npy(const std::string& in, const std::string& out, double fps, const motion::RepresentationOptions& o) {
  const motion::BvhMotion m = motion::read_bvh(in);
  const motion::ExpmapRepresentation rep(m, o, in);
  const double rate = fps > 0 ? fps : m.fps();
  const motion::FrameMatrix frames = rep.encode(m, rate, in);
  write_npy(out, frames.data(), {static_cast<std::int64_t>(frames.rows()), static_cast<std::int64_t>(frames.cols())});
  write_npy_sidecar(out, {{"columns", rep.column_names()},
                          {"fps", rate},
                          {"units", {{"position", "BVH file units (usually cm)"},
                                     {"rotation", "radians: exponential map (axis * angle)"}}},
                          {"shape", {frames.rows(), frames.cols()}},
                          {"source", in},
                          {"motion", {{"root_position", o.root_position}, {"joints", o.joints}}}});
  std::cerr << out << ": " << frames.rows() << " frames x " << frames.cols() << " columns at " << rate << " fps\n";
  return 0;
}

int cmd_npy2bvh(const std::string& in, const std::string& skeleton, const std::string& out, double fps,
                motion::RepresentationOptions o, bool options_given) {
  const NpyArray a = read_npy(in);
  const auto [rows, cols] = npy_matrix_shape(a, in);
  json side = json::object();
  const std::string side_path = npy_sidecar_path(in);
  if (std::ifstream(side_path).good()) side = read_npy_sidecar(in);
  double rate = fps;
  std::optional<std::vector<std::string>> side_columns;
  try {
    if (!side.is_object()) throw DataError("'" + side_path + "': expected a JSON object");
    if (!options_given && side.contains("motion") && side["motion"].is_object()) {
      o.root_position = side["motion"].value("root_position", o.root_position);
      o.joints = side["motion"].value("joints", o.joints);
    }
    if (rate <= 0 && side.contains("fps") && side["fps"].is_number()) rate = side["fps"].get<double>();
    if (side.contains("columns") && side["columns"].is_array()) {
      side_columns = side["columns"].get<std::vector<std::string>>();
    }
  } catch (const json::exception& e) {
    // e.g. "joints": [1, 2] or "columns": [null]
    throw DataError("'" + side_path + "': expected \"motion\" {root_position, joints} strings and \"columns\" " +
                    "strings: " + e.what());
  }
  if (rate <= 0) throw ConfigError("--fps: no frame rate given and '" + side_path + "' has none");
  const motion::BvhMotion ref = motion::read_bvh(skeleton);
  const motion::ExpmapRepresentation rep(ref, o, skeleton);
  if (cols != rep.dim()) {
    throw DataError("'" + in + "': " + std::to_string(cols) + " columns, but the skeleton '" + skeleton +
                    "' with these options has " + std::to_string(rep.dim()));
  }
  if (side_columns && *side_columns != rep.column_names()) {
    throw DataError("'" + side_path + "': columns differ from those of the skeleton '" + skeleton +
                    "' (different skeleton or --root-position/--joints?)");
  }
  rep.save(Eigen::Map<const motion::FrameMatrix>(a.data.data(), rows, cols), rate, out, "bvh");
  std::cerr << out << ": " << rows << " frames at " << rate << " fps\n";
  return 0;
}

int cmd_c3d2npy(const std::string& in, const std::string& out) {
  const motion::c3d::File f = motion::c3d::read_c3d(in);
  const int F = f.num_frames(), P = f.num_points();
  // Row-major F x 3P is F x P x 3; the reader leaves invalid samples NaN.
  const motion::FrameMatrix data = f.points.positions.cast<float>();
  write_npy(out, data.data(), {F, P, 3});
  write_npy_sidecar(out, {{"columns", f.point_labels},
                          {"axes", {"x", "y", "z"}},
                          {"fps", f.point_rate},
                          {"units", f.point_units},
                          {"shape", {F, P, 3}},
                          {"first_frame", f.first_frame},
                          {"invalid", "NaN"},
                          {"source", in}});
  std::cerr << out << ": " << F << " frames x " << P << " points at " << f.point_rate << " Hz\n";
  return 0;
}

// A BVH whose MOTION header lies (BEAT caches: "Frames: 7669", "Frame Time: 0.008333" over 957 rows
// kept at 15 fps): every frame line the file holds, written with the frame rate the user knows.
int cmd_fixbvh(const std::string& in, double fps, const std::string& out) {
  if (!(fps > 0) || !std::isfinite(fps)) throw ConfigError("fixbvh --fps: expected a positive frame rate");
  motion::BvhReadOptions options;
  options.frames_as_found = true;
  motion::BvhMotion m = motion::read_bvh(in, options);
  const double declared_fps = m.fps();
  m.frame_time = 1.0 / fps;
  motion::write_bvh(out, m);
  std::cerr << in << ": the header declares " << m.declared_frames << " frames at " << declared_fps
            << " fps; the file holds " << m.num_frames() << " frame lines\n"
            << out << ": " << m.num_frames() << " frames at " << fps << " fps (" << m.num_frames() / fps << " s)\n";
  return 0;
}

int cmd_resample(const std::string& in, double fps, const std::string& out) {
  const motion::BvhMotion m = motion::read_bvh(in);
  const motion::BvhMotion r = motion::resample_bvh(m, fps);
  motion::write_bvh(out, r);
  std::cerr << out << ": " << m.num_frames() << " frames at " << m.fps() << " fps -> " << r.num_frames() << " at "
            << fps << " fps\n";
  return 0;
}

int cmd_pose2bvh(const std::string& in, const std::string& out, const motion::PoseImportOptions& o) {
  const motion::BvhMotion m = motion::read_pose_array(in, o);
  motion::write_bvh(out, m);
  std::cerr << out << ": " << m.num_frames() << " frames of " << m.skeleton.joints.size() << " joints at " << o.fps
            << " fps\n";
  return 0;
}

int cmd_cut(const std::string& wav, const std::string& motion_path, const std::string& out_dir,
            const corpus::CutOptions& o) {
  const corpus::CutResult r = corpus::cut_paired_take(wav, motion_path, out_dir, o);
  std::cerr << out_dir << ": " << r.pieces.size() << " takes of " << r.pieces.front().seconds << " s (" << r.source_seconds
            << " s cut: " << r.pieces.front().name << " .. " << r.pieces.back().name << "); " << o.manifest_name << " lists "
            << r.manifest_takes.size() << " takes, the last " << r.validation << " for validation\n";
  return 0;
}

// Every subcommand's arguments (CLI11 binds them by reference).
struct Arguments {
  std::string in, out, skeleton, motion_in;
  double fps = 0;
  motion::PoseImportOptions pose;
  std::string quaternion_order = "xyzw";
  corpus::CutOptions cut_options;
};

struct Subcommands {
  CLI::App *info, *logmel, *bvh2npy, *npy2bvh, *c3d2npy, *fixbvh, *resample, *pose2bvh, *cut;
};

// info, logmel and the conversions between motion files and .npy.
void add_conversions(config::CommandLine& cli, Arguments& a, Subcommands& s) {
  CLI::App& app = cli.app();
  s.info = app.add_subcommand("info", "JSON summary of a sound file, BVH or C3D");
  s.info->add_option("FILE", a.in, "Input file")->required();

  s.logmel = app.add_subcommand("logmel", "Log-mel features of a sound file -> OUT.npy (frames x bands)");
  s.logmel->add_option("IN", a.in, "Sound file (WAV, FLAC, ...)")->required();
  s.logmel->add_option("OUT", a.out, "Output .npy")->required();
  cli.add_key_flag("--bands", "audio.num_bands", "Mel bands (audio.num_bands)", nullptr, s.logmel);
  cli.add_key_flag("--fps", "audio.fps", "Frames per second (audio.fps)", nullptr, s.logmel);
  cli.add_key_flag("--frame-ms", "audio.frame_ms", "Window length in ms (audio.frame_ms)", nullptr, s.logmel);
  cli.add_key_flag("--window", "audio.window", "hamming or hann (audio.window)", nullptr, s.logmel);
  cli.add_key_flag("--power", "audio.power", "Exponent on |FFT| (audio.power)", nullptr, s.logmel);
  cli.add_key_flag("--padding", "audio.padding", "zero or reflect (audio.padding)", nullptr, s.logmel);

  auto add_rep_options = [&](CLI::App* c) {
    cli.add_key_flag("--root-position", "motion.root_position", "absolute, velocity or none (motion.root_position)",
                     nullptr, c);
    cli.add_key_flag("--joints", "motion.joints", "Joints with exp maps (motion.joints; default all)", nullptr, c);
  };
  s.bvh2npy = app.add_subcommand("bvh2npy", "BVH -> OUT.npy: root position and exp map of every joint");
  s.bvh2npy->add_option("IN", a.in, "BVH file")->required();
  s.bvh2npy->add_option("OUT", a.out, "Output .npy")->required();
  s.bvh2npy->add_option("--fps", a.fps, "Resample to this rate first (default: the file's rate)");
  add_rep_options(s.bvh2npy);

  s.npy2bvh = app.add_subcommand("npy2bvh", "OUT.npy of bvh2npy's layout -> BVH on a reference skeleton");
  s.npy2bvh->add_option("IN", a.in, "Input .npy (frames x columns)")->required();
  s.npy2bvh->add_option("--skeleton", a.skeleton, "Reference BVH (skeleton and rest pose)")->required();
  s.npy2bvh->add_option("OUT", a.out, "Output BVH")->required();
  s.npy2bvh->add_option("--fps", a.fps, "Frame rate of IN (default: the sidecar's)");
  add_rep_options(s.npy2bvh);

  s.c3d2npy = app.add_subcommand("c3d2npy", "C3D -> OUT.npy (frames x points x 3, NaN where invalid)");
  s.c3d2npy->add_option("IN", a.in, "C3D file")->required();
  s.c3d2npy->add_option("OUT", a.out, "Output .npy")->required();
}

// fixbvh, resample, pose2bvh and cut: new BVH files and corpus takes.
void add_imports(CLI::App& app, Arguments& a, Subcommands& s) {
  s.fixbvh = app.add_subcommand("fixbvh", "BVH whose header lies -> every frame line it holds at --fps");
  s.fixbvh->add_option("IN", a.in, "BVH file")->required();
  s.fixbvh->add_option("--fps", a.fps, "The rows' true frame rate")->required();
  s.fixbvh->add_option("OUT", a.out, "Output BVH")->required();

  s.resample = app.add_subcommand("resample", "BVH at another frame rate (rotations by slerp)");
  s.resample->add_option("IN", a.in, "BVH file")->required();
  s.resample->add_option("--fps", a.fps, "Output frame rate")->required();
  s.resample->add_option("OUT", a.out, "Output BVH")->required();

  CLI::App* pose2bvh = s.pose2bvh =
      app.add_subcommand("pose2bvh", "T x J x 7 .npy of global positions + quaternions -> BVH");
  pose2bvh->add_option("IN", a.in, "Input .npy (frames x joints x 7: x y z, then the quaternion; float32/64)")->required();
  pose2bvh->add_option("OUT", a.out, "Output BVH")->required();
  pose2bvh->add_option("--parents", a.pose.parents, "Parent of each joint, -1 or itself for the root (0,0,1,2,...)")
      ->required()
      ->delimiter(',');
  pose2bvh->add_option("--fps", a.pose.fps, "Frame rate of IN")->required();
  pose2bvh->add_option("--names", a.pose.names, "Joint names (default joint_0, joint_1, ...)")->delimiter(',');
  pose2bvh->add_option("--position-scale", a.pose.position_scale, "Multiply positions by this (m -> cm: 100)");
  pose2bvh->add_option("--quaternion-order", a.quaternion_order, "xyzw (SciPy, ZEGGS) or wxyz");
  pose2bvh->add_option("--euler-order", a.pose.euler_order, "Rotation channels written for every joint");

  s.cut = app.add_subcommand("cut", "Paired WAV + BVH of one take -> OUTDIR/<stem>_<k>.wav/.bvh + corpus.json");
  s.cut->add_option("WAV", a.in, "Sound file of the take")->required();
  s.cut->add_option("MOTION", a.motion_in, "BVH of the same take")->required();
  s.cut->add_option("OUTDIR", a.out, "Corpus folder (created; its corpus.json is merged into)")->required();
  s.cut->add_option("--min-seconds", a.cut_options.min_seconds, "Shortest piece");
  s.cut->add_option("--max-seconds", a.cut_options.max_seconds, "Longest piece");
  s.cut->add_option("--validation", a.cut_options.validation_takes, "The last N takes of the manifest are validation");
}

// The chosen subcommand's run; -1 when none was given.
int run(const Subcommands& s, const config::Config& config, Arguments& a) {
  if (*s.info) return cmd_info(a.in);
  if (*s.logmel) return cmd_logmel(a.in, a.out, config.audio);
  if (*s.bvh2npy) return cmd_bvh2npy(a.in, a.out, a.fps, config.motion);
  if (*s.npy2bvh) {
    const bool given = s.npy2bvh->count("--root-position") > 0 || s.npy2bvh->count("--joints") > 0;
    return cmd_npy2bvh(a.in, a.skeleton, a.out, a.fps, config.motion, given);
  }
  if (*s.c3d2npy) return cmd_c3d2npy(a.in, a.out);
  if (*s.resample) return cmd_resample(a.in, a.fps, a.out);
  if (*s.fixbvh) return cmd_fixbvh(a.in, a.fps, a.out);
  if (*s.cut) {
    a.cut_options.max_length_difference = config.corpus.max_length_difference;
    return cmd_cut(a.in, a.motion_in, a.out, a.cut_options);
  }
  if (*s.pose2bvh) {
    a.pose.quaternion_order = motion::parse_quaternion_order(a.quaternion_order, "--quaternion-order");
    return cmd_pose2bvh(a.in, a.out, a.pose);
  }
  return -1;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    config::CommandLine cli("gesture-data",
                           "Show and convert what gesturegru's loaders see (WAV, BVH, C3D <-> .npy + JSON sidecar); "
                           "the audio.* and motion.* keys (--config, --set or the flags) shape logmel and bvh2npy",
                           json::object(), /*training_flags=*/false);
    CLI::App& app = cli.app();
    app.require_subcommand(0, 1);
    app.fallthrough();  // --config, --set and --dump-config also after the subcommand
    Arguments arguments;
    Subcommands subcommands;
    add_conversions(cli, arguments, subcommands);
    add_imports(app, arguments, subcommands);
    if (auto code = cli.parse(argc, argv, std::cout, std::cerr)) return *code;
    const int code = run(subcommands, cli.config(), arguments);
    if (code >= 0) return code;
    std::cerr << app.help() << "gesture-data: a subcommand is required\n";
    return static_cast<int>(ExitCode::kUsage);
  } catch (const std::exception& e) {
    std::cerr << "gesture-data: " << e.what() << "\n";
    return exit_code(e);
  }
}
