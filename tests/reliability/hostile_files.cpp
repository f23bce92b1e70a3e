#include "hostile_files.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iterator>
#include <limits>
#include <random>
#include <sstream>
#include <stdexcept>

#include "gesturegru/motion/c3d.h"

namespace gesturegru::testing::hostile {

namespace {

void put_u16(std::string& b, std::size_t at, unsigned v) {
  b.at(at) = static_cast<char>(v & 0xff);
  b.at(at + 1) = static_cast<char>((v >> 8) & 0xff);
}

void put_f32(std::string& b, std::size_t at, float v) {
  std::uint32_t u;
  std::memcpy(&u, &v, 4);
  for (int i = 0; i < 4; ++i) b.at(at + i) = static_cast<char>((u >> (8 * i)) & 0xff);
}

void append_u16(std::string& b, unsigned v) {
  b += static_cast<char>(v & 0xff);
  b += static_cast<char>((v >> 8) & 0xff);
}

void append_u32(std::string& b, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) b += static_cast<char>((v >> (8 * i)) & 0xff);
}

BrokenFile bvh_case(std::string name, std::string bytes, int line) {
  return {std::move(name), std::move(bytes), "line " + std::to_string(line)};
}

}  // namespace

// ------------------------------------------------------------------------------------ BVH

std::string valid_bvh(int frames) {
  std::ostringstream s;
  s << "HIERARCHY\n"                                                                    // 1
       "ROOT Hips\n"                                                                    // 2
       "{\n"                                                                            // 3
       "  OFFSET 0 0 0\n"                                                               // 4
       "  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n"     // 5
       "  JOINT Spine\n"                                                                // 6
       "  {\n"                                                                          // 7
       "    OFFSET 0 10 0\n"                                                            // 8
       "    CHANNELS 3 Zrotation Xrotation Yrotation\n"                                 // 9
       "    JOINT Head\n"                                                               // 10
       "    {\n"                                                                        // 11
       "      OFFSET 0 5 0\n"                                                           // 12
       "      CHANNELS 3 Zrotation Xrotation Yrotation\n"                               // 13
       "      End Site\n"                                                               // 14
       "      {\n"                                                                      // 15
       "        OFFSET 0 3 0\n"                                                         // 16
       "      }\n"                                                                      // 17
       "    }\n"                                                                        // 18
       "  }\n"                                                                          // 19
       "}\n"                                                                            // 20
       "MOTION\n"                                                                       // 21
       "Frames: "
    << frames << "\n"                                                                   // 22
                 "Frame Time: 0.02\n";                                                  // 23
  for (int f = 0; f < frames; ++f) {                                                    // 24...
    for (int c = 0; c < kBvhChannels; ++c) s << (c ? " " : "") << (f * 0.5 + c * 1.25 - 3.0);
    s << "\n";
  }
  return s.str();
}

std::string deeply_nested_bvh(int depth) {
  std::string s = "HIERARCHY\nROOT J0\n{\nOFFSET 0 0 0\nCHANNELS 3 Zrotation Xrotation Yrotation\n";
  for (int d = 1; d <= depth; ++d) s += "JOINT J" + std::to_string(d) + "\n{\nOFFSET 0 1 0\n";
  for (int d = 0; d <= depth; ++d) s += "}\n";
  s += "MOTION\nFrames: 1\nFrame Time: 0.02\n0 0 0\n";
  return s;
}

std::vector<BrokenFile> broken_bvh() {
  const std::string good = valid_bvh(4);
  const int first = kBvhFirstFrameLine;
  std::string twelve_values;
  for (int c = 0; c < kBvhChannels; ++c) twelve_values += (c ? " 1" : "1");
  auto frame_with = [&](int column, const std::string& value) {
    std::string line;
    for (int c = 0; c < kBvhChannels; ++c) line += (c ? " " : "") + (c == column ? value : std::string("1"));
    return line;
  };
  std::vector<BrokenFile> out;
  out.push_back(bvh_case("empty file", "", 1));
  {
    std::string garbage;
    for (int i = 0; i < 256; ++i) garbage += static_cast<char>(i);
    out.push_back(bvh_case("binary garbage", garbage, 1));
  }
  out.push_back(bvh_case("no HIERARCHY keyword", with_line(good, 1, "HIERARCHIE"), 1));
  out.push_back(bvh_case("missing '}' of the root", with_line(good, 20, ""), 21));
  out.push_back(bvh_case("missing '{' of Spine", with_line(good, 7, ""), 8));
  out.push_back(bvh_case("missing '{' of the End Site", with_line(good, 15, ""), 16));
  out.push_back(bvh_case("extra '}' after the hierarchy", with_line(good, 20, "} }"), 20));
  out.push_back(bvh_case("hierarchy cut after Spine's OFFSET", good.substr(0, good.find("    CHANNELS 3")), 9));
  out.push_back(bvh_case("channel count 7", with_line(good, 9, "CHANNELS 7 Zrotation Xrotation Yrotation"), 9));
  out.push_back(bvh_case("channel count -1", with_line(good, 9, "CHANNELS -1"), 9));
  out.push_back(bvh_case("channel count 3 with two names", with_line(good, 9, "CHANNELS 3 Zrotation Xrotation"), 10));
  out.push_back(bvh_case("unknown channel name", with_line(good, 13, "CHANNELS 3 Zrotation Wrotation Yrotation"), 13));
  out.push_back(bvh_case("channel listed twice", with_line(good, 13, "CHANNELS 3 Zrotation Zrotation Yrotation"), 13));
  out.push_back(bvh_case("NaN in an OFFSET", with_line(good, 8, "OFFSET 0 nan 0"), 8));
  out.push_back(bvh_case("inf in an End Site OFFSET", with_line(good, 16, "OFFSET 0 inf 0"), 16));
  out.push_back(bvh_case("OFFSET with two numbers", with_line(good, 12, "OFFSET 0 5"), 13));
  out.push_back(bvh_case("a second ROOT", with_line(good, 21, "ROOT Other"), 21));
  out.push_back(bvh_case("no MOTION section", with_line(good, 21, "MOTIONS"), 21));
  out.push_back(bvh_case("Frames: 10^9 in a small file", with_line(good, 22, "Frames: 1000000000"), 22));
  out.push_back(bvh_case("Frames: 10^20 (overflows 64 bits)", with_line(good, 22, "Frames: 100000000000000000000"), 22));
  out.push_back(bvh_case("Frames: -3", with_line(good, 22, "Frames: -3"), 22));
  out.push_back(bvh_case("Frames: not a number", with_line(good, 22, "Frames: many"), 22));
  out.push_back(bvh_case("more frame lines than declared", with_line(good, 22, "Frames: 3"), first + 3));
  out.push_back(bvh_case("fewer frame lines than declared", with_line(good, 22, "Frames: 5"), first + 4));
  out.push_back(bvh_case("frame time 0", with_line(good, 23, "Frame Time: 0"), 23));
  out.push_back(bvh_case("negative frame time", with_line(good, 23, "Frame Time: -0.02"), 23));
  out.push_back(bvh_case("NaN frame time", with_line(good, 23, "Frame Time: nan"), 23));
  out.push_back(bvh_case("text after the frame time", with_line(good, 23, "Frame Time: 0.02 fps"), 23));
  out.push_back(bvh_case("frame with 11 values", with_line(good, first, frame_with(-1, "").substr(0, 21)), first));
  out.push_back(bvh_case("frame with 13 values", with_line(good, first + 1, twelve_values + " 1"), first + 1));
  out.push_back(bvh_case("nan in a frame", with_line(good, first + 2, frame_with(4, "nan")), first + 2));
  out.push_back(bvh_case("NaN in a frame", with_line(good, first + 2, frame_with(11, "NaN")), first + 2));
  out.push_back(bvh_case("inf in a frame", with_line(good, first + 1, frame_with(0, "inf")), first + 1));
  out.push_back(bvh_case("-infinity in a frame", with_line(good, first + 1, frame_with(3, "-infinity")), first + 1));
  out.push_back(bvh_case("1e999 in a frame", with_line(good, first + 3, frame_with(7, "1e999")), first + 3));
  out.push_back(bvh_case("word in a frame", with_line(good, first, frame_with(2, "abc")), first));
  out.push_back(bvh_case("number glued to text", with_line(good, first, frame_with(5, "1.5x")), first));
  out.push_back(bvh_case("1001 nested joints", deeply_nested_bvh(1001), 0));
  out.back().place = "1000 deep";
  return out;
}

// ------------------------------------------------------------------------------------ C3D

std::string valid_c3d(int frames, int points) {
  std::vector<std::string> labels;
  for (int p = 0; p < points; ++p) labels.push_back("MARKER" + std::to_string(p));
  Eigen::MatrixXd positions(frames, 3 * points);
  for (int f = 0; f < frames; ++f) {
    for (int c = 0; c < 3 * points; ++c) positions(f, c) = 100.0 * f + 3.0 * c - 50.0;
  }
  return motion::c3d::format_c3d(motion::c3d::make_point_file(labels, positions, 100.0));
}

namespace {

struct Record {
  std::size_t start = 0;      // first byte of the record
  std::size_t content = 0;    // after the next-record word
  bool is_group = false;
};

// Walks the Intel parameter section; returns the record of GROUP:NAME (or the group when `name`
// is empty).
Record find_record(const std::string& b, const std::string& group, const std::string& name) {
  auto u8 = [&](std::size_t at) { return static_cast<unsigned>(static_cast<unsigned char>(b.at(at))); };
  auto i8 = [&](std::size_t at) { return static_cast<int>(static_cast<signed char>(b.at(at))); };
  const std::size_t section = (u8(0) - 1) * 512;
  int group_id = 0;
  for (int pass = 0; pass < 2; ++pass) {
    std::size_t pos = section + 4;
    while (pos + 2 < b.size()) {
      const int length = std::abs(i8(pos));
      const int id = i8(pos + 1);
      if (length == 0 || id == 0) break;
      const std::string record_name = b.substr(pos + 2, length);
      const std::size_t offset_pos = pos + 2 + length;
      const unsigned next = u8(offset_pos) | (u8(offset_pos + 1) << 8);
      Record r{pos, offset_pos + 2, id < 0};
      if (pass == 0 && id < 0 && record_name == group) {
        if (name.empty()) return r;
        group_id = -id;
      }
      if (pass == 1 && id == group_id && record_name == name) return r;
      if (next == 0) break;
      pos = offset_pos + next;
    }
    if (group_id == 0) break;
  }
  throw std::runtime_error("test setup: no C3D parameter " + group + ":" + name);
}

BrokenFile c3d_case(std::string name, std::string bytes, std::size_t byte) {
  return {std::move(name), std::move(bytes), "byte " + std::to_string(byte)};
}

}  // namespace

std::size_t c3d_parameter_record(const std::string& bytes, const std::string& group, const std::string& name) {
  return find_record(bytes, group, name).start;
}

std::size_t c3d_parameter_data(const std::string& bytes, const std::string& group, const std::string& name) {
  const Record r = find_record(bytes, group, name);
  const int dims = static_cast<unsigned char>(bytes.at(r.content + 1));
  return r.content + 2 + dims;
}

std::vector<BrokenFile> broken_c3d() {
  const std::string good = valid_c3d(4, 2);
  std::vector<BrokenFile> out;
  auto patched = [&](auto&& change) {
    std::string b = good;
    change(b);
    return b;
  };
  out.push_back(c3d_case("empty file", "", 0));
  out.push_back(c3d_case("100 bytes", good.substr(0, 100), 0));
  out.push_back(c3d_case("header only", good.substr(0, 512), 0));
  out.push_back(c3d_case("cut inside the parameter section", good.substr(0, 540), 0));
  out.back().place = "byte ";  // where the parameters or the header fields left without them fail
  out.push_back(c3d_case("parameter block past the end", patched([](std::string& b) { b[0] = static_cast<char>(200); }), 0));
  out.push_back(c3d_case("parameter block 0", patched([](std::string& b) { b[0] = 0; }), 0));
  out.push_back(c3d_case("parameter block 1 (the header)", patched([](std::string& b) { b[0] = 1; }), 0));
  out.push_back(c3d_case("unknown processor byte 83", patched([](std::string& b) { b[kC3dProcessorByte] = 83; }),
                         kC3dProcessorByte));
  out.push_back(c3d_case("processor byte 0", patched([](std::string& b) { b[kC3dProcessorByte] = 0; }),
                         kC3dProcessorByte));
  out.push_back(c3d_case("wrong key byte", patched([](std::string& b) { b[1] = 0x51; }), 1));
  out.push_back(c3d_case("frame rate 0", patched([](std::string& b) { put_f32(b, 20, 0.0f); }), 20));
  out.push_back(c3d_case("negative frame rate", patched([](std::string& b) { put_f32(b, 20, -100.0f); }), 20));
  out.push_back(c3d_case("NaN frame rate", patched([](std::string& b) {
                           put_f32(b, 20, std::numeric_limits<float>::quiet_NaN());
                         }),
                         20));
  out.push_back(c3d_case("infinite point scale", patched([](std::string& b) {
                           put_f32(b, 12, std::numeric_limits<float>::infinity());
                         }),
                         12));
  out.push_back(c3d_case("first frame 0", patched([](std::string& b) { put_u16(b, 6, 0); }), 6));
  out.push_back(c3d_case("last frame before the first", patched([](std::string& b) {
                           put_u16(b, 6, 10);
                           put_u16(b, 8, 3);
                         }),
                         8));
  out.push_back(c3d_case("data block past the end", patched([](std::string& b) { put_u16(b, 16, 60000); }), 16));
  out.push_back(c3d_case("data block inside the parameters", patched([](std::string& b) { put_u16(b, 16, 2); }), 16));
  out.push_back(c3d_case("99 header events", patched([](std::string& b) { put_u16(b, 300, 99); }), 300));
  out.push_back(c3d_case("65535 points in a small file", patched([](std::string& b) { put_u16(b, 2, 65535); }), 0));
  out.back().place = "byte ";
  {
    const std::size_t record = c3d_parameter_record(good, "POINT", "LABELS");
    const Record r = find_record(good, "POINT", "LABELS");
    out.push_back(c3d_case("POINT:LABELS dimensions pointing past the end", patched([&](std::string& b) {
                             b[r.content + 2] = static_cast<char>(255);
                             b[r.content + 3] = static_cast<char>(255);
                             b.resize(b.size() < 4096 ? b.size() : 4096);
                           }),
                           r.content + 4));
    out.back().place = "byte ";
    (void)record;
  }
  {
    const Record r = find_record(good, "POINT", "RATE");
    out.push_back(c3d_case("negative POINT:RATE", patched([&](std::string& b) {
                             put_f32(b, c3d_parameter_data(good, "POINT", "RATE"), -100.0f);
                           }),
                           r.start));
    out.push_back(c3d_case("unknown parameter type 3", patched([&](std::string& b) { b[r.content] = 3; }), r.content));
    out.push_back(c3d_case("8 dimensions", patched([&](std::string& b) { b[r.content + 1] = 8; }), r.content + 1));
  }
  {
    const Record r = find_record(good, "POINT", "SCALE");
    out.push_back(c3d_case("POINT:SCALE 0 with points", patched([&](std::string& b) {
                             put_f32(b, c3d_parameter_data(good, "POINT", "SCALE"), 0.0f);
                           }),
                           r.start));
    out.push_back(c3d_case("parameter in an undefined group", patched([&](std::string& b) { b[r.start + 1] = 99; }),
                           r.start + 1));
  }
  {
    // Record chain pointing past the end of the file.
    const Record r = find_record(good, "POINT", "LABELS");
    out.push_back(c3d_case("truncated inside POINT:LABELS", good.substr(0, r.content + 6), r.content));
    out.back().place = "byte ";
  }
  return out;
}

// ------------------------------------------------------------------------------------ WAV

std::string wav_bytes(const std::vector<float>& interleaved, const WavFields& w) {
  std::string data;
  for (float v : interleaved) {
    if (w.format == 3) {
      std::uint32_t u;
      std::memcpy(&u, &v, 4);
      append_u32(data, u);
    } else {
      const long q = std::lround(std::max(-1.0f, std::min(32767.0f / 32768.0f, v)) * 32768.0f);
      append_u16(data, static_cast<unsigned>(static_cast<std::uint16_t>(static_cast<std::int16_t>(q))));
    }
  }
  const int block_align = w.channels * w.bits / 8;
  std::string b = "RIFF";
  append_u32(b, static_cast<std::uint32_t>(w.riff_size >= 0 ? w.riff_size : 36 + data.size()));
  b += "WAVEfmt ";
  append_u32(b, 16);
  append_u16(b, static_cast<unsigned>(w.format));
  append_u16(b, static_cast<unsigned>(w.channels));
  append_u32(b, static_cast<std::uint32_t>(w.sample_rate));
  append_u32(b, static_cast<std::uint32_t>(w.sample_rate * block_align));
  append_u16(b, static_cast<unsigned>(block_align));
  append_u16(b, static_cast<unsigned>(w.bits));
  b += "data";
  append_u32(b, static_cast<std::uint32_t>(w.data_size >= 0 ? w.data_size : static_cast<long long>(data.size())));
  return b + data;
}

std::string valid_wav(int frames, int sample_rate) {
  std::vector<float> s(static_cast<std::size_t>(frames));
  for (int i = 0; i < frames; ++i) s[i] = 0.5f * std::sin(0.01f * static_cast<float>(i) * (1 + i % 7));
  WavFields w;
  w.sample_rate = sample_rate;
  return wav_bytes(s, w);
}

std::vector<BrokenFile> broken_wav() {
  std::vector<BrokenFile> out;
  const std::string good = valid_wav(800);
  out.push_back({"empty file", "", "empty file"});
  out.push_back({"12 bytes of RIFF header", good.substr(0, 12), "libsndfile"});
  out.push_back({"header cut inside fmt", good.substr(0, 30), "libsndfile"});
  out.push_back({"header only, no samples", wav_bytes({}), "no samples"});
  out.push_back({"garbage", std::string(400, '\x7f'), "libsndfile"});
  {
    WavFields w;
    w.channels = 0;
    out.push_back({"zero channels", wav_bytes(std::vector<float>(10, 0.1f), w), ""});
  }
  {
    WavFields w;
    w.sample_rate = 0;
    out.push_back({"sample rate 0", wav_bytes(std::vector<float>(10, 0.1f), w), ""});
  }
  {
    WavFields w;
    w.format = 3;
    w.bits = 32;
    std::vector<float> s(100, 0.25f);
    s[42] = std::numeric_limits<float>::quiet_NaN();
    out.push_back({"NaN sample in a float WAV", wav_bytes(s, w), "frame 42"});
    s[42] = 0.25f;
    s[77] = -std::numeric_limits<float>::infinity();
    out.push_back({"infinite sample in a float WAV", wav_bytes(s, w), "frame 77"});
  }
  return out;
}

std::vector<BrokenFile> unfeaturable_wav() {
  std::vector<BrokenFile> out;
  WavFields w;
  w.format = 3;
  w.bits = 32;
  // 0.5 s at 16 kHz; frame i's window is [320 i - 200, 320 i + 200).
  std::vector<float> s(8000);
  for (std::size_t i = 0; i < s.size(); ++i) s[i] = 0.3f * std::sin(0.05f * static_cast<float>(i));
  std::vector<float> garbage = s;
  for (std::size_t i = 4000; i < garbage.size(); ++i) garbage[i] = 1.9e26f;  // first reached by frame 12
  out.push_back({"float WAV with 1.9e26 samples from t = 0.25 s", wav_bytes(garbage, w), "log-mel frame 12 "});
  std::vector<float> loud = s;
  for (float& v : loud) v *= 1e20f;
  out.push_back({"float WAV of a sine with amplitude 3e19", wav_bytes(loud, w), "log-mel frame 0 "});
  WavFields stereo = w;
  stereo.channels = 2;
  std::vector<float> limit(2 * 4000, std::numeric_limits<float>::max());  // the mixdown is FLT_MAX
  out.push_back({"stereo float WAV at the float maximum", wav_bytes(limit, stereo), "log-mel frame 0 "});
  return out;
}

// ------------------------------------------------------------------------------------ damage

std::string truncated(const std::string& bytes, std::size_t size) { return bytes.substr(0, std::min(size, bytes.size())); }

std::string bit_flipped(const std::string& bytes, std::uint64_t seed, int flips) {
  std::string out = bytes;
  if (out.empty()) return out;
  std::mt19937_64 rng(seed);
  for (int i = 0; i < flips; ++i) {
    const std::size_t at = static_cast<std::size_t>(rng() % out.size());
    out[at] = static_cast<char>(out[at] ^ (1u << (rng() % 8)));
  }
  return out;
}

std::string with_line(const std::string& text, int line, const std::string& replacement) {
  std::size_t start = 0;
  for (int l = 1; l < line; ++l) {
    start = text.find('\n', start);
    if (start == std::string::npos) throw std::runtime_error("test setup: no line " + std::to_string(line));
    ++start;
  }
  std::size_t end = text.find('\n', start);
  if (end == std::string::npos) end = text.size();
  return text.substr(0, start) + replacement + text.substr(end);
}

void write_bytes(const std::string& path, const std::string& bytes) {
  std::ofstream f(path, std::ios::binary);
  f.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  if (!f) throw std::runtime_error("test setup: cannot write " + path);
}


}  // namespace gesturegru::testing::hostile
