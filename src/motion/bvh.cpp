// BVH reader (the writer is in bvh_write.cpp) and the skeleton's lookups. The reader is a
// hand-rolled tokenizer over the whole text (no streams, no per-token allocation) so that long
// takes load quickly; numbers go through std::from_chars.
#include "gesturegru/motion/bvh.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <string>

#include "bvh_syntax.h"
#include "gesturegru/util/atomic_file.h"
#include "gesturegru/util/error.h"
#include "gesturegru/util/text.h"

namespace gesturegru::motion {

const char* channel_name(Channel c) {
  switch (c) {
    case Channel::kXposition: return "Xposition";
    case Channel::kYposition: return "Yposition";
    case Channel::kZposition: return "Zposition";
    case Channel::kXrotation: return "Xrotation";
    case Channel::kYrotation: return "Yrotation";
    case Channel::kZrotation: return "Zrotation";
  }
  return "?";
}

bool is_rotation(Channel c) {
  return c == Channel::kXrotation || c == Channel::kYrotation || c == Channel::kZrotation;
}

int Skeleton::num_channels() const {
  int n = 0;
  for (const Joint& j : joints) n += static_cast<int>(j.channels.size());
  return n;
}

int Skeleton::find(std::string_view name) const {
  for (size_t i = 0; i < joints.size(); ++i) {
    if (joints[i].name == name) return static_cast<int>(i);
  }
  return -1;
}

std::vector<int> Skeleton::children(int joint) const {
  std::vector<int> out;
  for (size_t i = 0; i < joints.size(); ++i) {
    if (joints[i].parent == joint) out.push_back(static_cast<int>(i));
  }
  return out;
}

namespace {

using detail::is_space;

std::string quoted(std::string_view token) {
  if (token.empty()) return "end of file";
  constexpr size_t kMax = 40;  // long garbage (a binary file) should not flood the message
  return "'" + std::string(token.substr(0, kMax)) + (token.size() > kMax ? "...'" : "'");
}

// Whitespace-separated tokens with the line each starts on.
class Tokenizer {
 public:
  Tokenizer(std::string_view text, const std::string& source) : text_(text), source_(source) {}

  // Next token, "" at end of input. line() is the token's line afterwards.
  std::string_view next() {
    skip_space();
    token_line_ = line_;
    size_t start = pos_;
    while (pos_ < text_.size() && !is_space(text_[pos_])) ++pos_;
    return text_.substr(start, pos_ - start);
  }
  int line() const { return token_line_; }
  size_t pos() const { return pos_; }
  int current_line() const { return line_; }

  [[noreturn]] void fail(int line, const std::string& what) const {
    throw DataError("'" + source_ + "' line " + std::to_string(line) + ": " + what);
  }
  void expect(std::string_view want, const char* context) {
    std::string_view t = next();
    if (t != want) {
      fail(line(), "expected '" + std::string(want) + "' " + context + ", found " + quoted(t));
    }
  }
  double number(const char* what) {
    std::string_view t = next();
    return parse_number(t, line(), what);
  }
  double parse_number(std::string_view t, int line, const char* what) const {
    double v = 0;
    const char* b = t.data();
    const char* e = t.data() + t.size();
    if (e - b >= 2 && *b == '+' && b[1] != '-') ++b;  // from_chars rejects '+'; some writers emit it
    auto [ptr, ec] = std::from_chars(b, e, v);
    if (t.empty() || ec != std::errc() || ptr != e) {
      if (ec == std::errc::result_out_of_range && ptr == e) {
        fail(line, std::string("value ") + quoted(t) + " for " + what + " is out of the range of a double");
      }
      fail(line, std::string("expected a number for ") + what + ", found " + quoted(t));
    }
    if (!std::isfinite(v)) fail(line, std::string("non-finite value ") + quoted(t) + " for " + what);
    return v;
  }
  long long integer(const char* what) {
    std::string_view t = next();
    long long v = 0;
    auto [ptr, ec] = std::from_chars(t.data(), t.data() + t.size(), v);
    if (t.empty() || ec != std::errc() || ptr != t.data() + t.size()) {
      fail(line(), std::string("expected an integer for ") + what + ", found " + quoted(t));
    }
    return v;
  }

 private:
  void skip_space() {
    while (pos_ < text_.size() && is_space(text_[pos_])) {
      if (text_[pos_] == '\n') ++line_;
      ++pos_;
    }
  }

  std::string_view text_;
  const std::string& source_;
  size_t pos_ = 0;
  int line_ = 1;
  int token_line_ = 1;
};

bool parse_channel(std::string_view t, Channel* c) {
  for (int k = 0; k < kChannelCount; ++k) {
    if (iequals(t, channel_name(static_cast<Channel>(k)))) {
      *c = static_cast<Channel>(k);
      return true;
    }
  }
  return false;
}

Eigen::Vector3d parse_offset(Tokenizer& tok, const std::string& joint) {
  const std::string what = "OFFSET of " + joint;
  Eigen::Vector3d v;
  for (int i = 0; i < 3; ++i) v[i] = tok.number(what.c_str());
  return v;
}

// Parses the body of a ROOT/JOINT after its name: "{ OFFSET ... CHANNELS ... children }".
void parse_joint(Tokenizer& tok, Skeleton& skel, const std::string& name, int parent, int depth,
                 int* channel_cursor) {
  if (depth > 1000) tok.fail(tok.line(), "joints nested more than 1000 deep");
  const int open_line = tok.line();
  tok.expect("{", ("after joint name '" + name + "'").c_str());
  const int index = static_cast<int>(skel.joints.size());
  skel.joints.emplace_back();
  skel.joints[index].name = name;
  skel.joints[index].parent = parent;
  skel.joints[index].first_channel = *channel_cursor;

  bool have_offset = false, have_channels = false, have_children = false;
  for (;;) {
    std::string_view t = tok.next();
    const int line = tok.line();
    if (t == "OFFSET") {
      if (have_offset) tok.fail(line, "second OFFSET in joint '" + name + "'");
      skel.joints[index].offset = parse_offset(tok, name);
      have_offset = true;
    } else if (t == "CHANNELS") {
      if (have_channels) tok.fail(line, "second CHANNELS in joint '" + name + "'");
      if (have_children) tok.fail(line, "CHANNELS of joint '" + name + "' after its child joints (expected before)");
      const long long n = tok.integer(("the channel count of joint '" + name + "'").c_str());
      if (n < 0 || n > 6) {
        tok.fail(tok.line(), "channel count of joint '" + name + "' is " + std::to_string(n) +
                                 " (expected 0 to 6)");
      }
      std::vector<Channel>& channels = skel.joints[index].channels;
      for (long long i = 0; i < n; ++i) {
        std::string_view ct = tok.next();
        Channel c;
        if (!parse_channel(ct, &c)) {
          tok.fail(tok.line(), "expected a channel name (Xposition ... Zrotation) for joint '" + name +
                                   "' (" + std::to_string(n) + " declared), found " + quoted(ct));
        }
        if (std::find(channels.begin(), channels.end(), c) != channels.end()) {
          tok.fail(tok.line(), std::string("channel ") + channel_name(c) + " listed twice in joint '" + name + "'");
        }
        channels.push_back(c);
      }
      skel.joints[index].first_channel = *channel_cursor;
      *channel_cursor += static_cast<int>(n);
      have_channels = true;
    } else if (t == "JOINT") {
      if (!have_offset) tok.fail(line, "expected OFFSET in joint '" + name + "' before its children");
      std::string_view child = tok.next();
      if (child.empty() || child == "{" || child == "}") {
        tok.fail(tok.line(), "expected a joint name after JOINT, found " + quoted(child));
      }
      have_children = true;
      parse_joint(tok, skel, std::string(child), index, depth + 1, channel_cursor);
    } else if (t == "End") {
      tok.expect("Site", "after 'End'");
      if (skel.joints[index].has_end_site) tok.fail(line, "second End Site in joint '" + name + "'");
      tok.expect("{", "after 'End Site'");
      tok.expect("OFFSET", ("in the End Site of joint '" + name + "'").c_str());
      skel.joints[index].end_site = parse_offset(tok, name + " End Site");
      skel.joints[index].has_end_site = true;
      tok.expect("}", ("closing the End Site of joint '" + name + "'").c_str());
    } else if (t == "}") {
      if (!have_offset) tok.fail(line, "expected OFFSET in joint '" + name + "'");
      return;
    } else if (t.empty()) {
      tok.fail(line, "end of file inside joint '" + name + "' (its '{' at line " + std::to_string(open_line) +
                         " has no matching '}')");
    } else {
      tok.fail(line, "expected OFFSET, CHANNELS, JOINT, End Site or '}' in joint '" + name + "', found " +
                         quoted(t));
    }
  }
}

// "Hips:Xrotation" for a column of the frame matrix (error messages only).
std::string channel_name_of(const Skeleton& skel, int column) {
  for (const Joint& j : skel.joints) {
    const int k = column - j.first_channel;
    if (k >= 0 && k < static_cast<int>(j.channels.size())) return j.name + ":" + channel_name(j.channels[k]);
  }
  return "?";
}

// HIERARCHY: the one ROOT and its joints, through the MOTION keyword that ends them.
void parse_hierarchy(Tokenizer& tok, Skeleton& skel) {
  tok.expect("HIERARCHY", "at the start of a BVH file");
  std::string_view t = tok.next();
  if (t != "ROOT") tok.fail(tok.line(), "expected 'ROOT' after HIERARCHY, found " + quoted(t));
  const std::string_view name = tok.next();
  if (name.empty() || name == "{") tok.fail(tok.line(), "expected a joint name after ROOT, found " + quoted(name));
  int cursor = 0;
  parse_joint(tok, skel, std::string(name), -1, 0, &cursor);
  t = tok.next();
  if (t == "ROOT") {
    tok.fail(tok.line(), "a second ROOT: files with several skeletons are not supported (expected MOTION)");
  }
  if (t != "MOTION") {
    tok.fail(tok.line(), "expected 'MOTION' after the hierarchy of '" + skel.joints[0].name + "', found " + quoted(t));
  }
}

// "Frames: N" (also "Frames : N") and "Frame Time: T" into declared_frames and frame_time; the
// line of "Frames", which errors about the frame count point to.
int parse_motion_header(Tokenizer& tok, BvhMotion& motion) {
  std::string_view t = tok.next();
  const int frames_line = tok.line();
  if (t == "Frames") {
    tok.expect(":", "after 'Frames'");
  } else if (t != "Frames:") {
    tok.fail(frames_line, "expected 'Frames:' after MOTION, found " + quoted(t));
  }
  const long long declared = tok.integer("the frame count");
  if (declared < 0) tok.fail(tok.line(), "negative frame count " + std::to_string(declared));
  motion.declared_frames = declared;
  t = tok.next();
  if (t != "Frame") tok.fail(tok.line(), "expected 'Frame Time:' after the frame count, found " + quoted(t));
  t = tok.next();
  if (t == "Time") {
    tok.expect(":", "after 'Frame Time'");
  } else if (t != "Time:") {
    tok.fail(tok.line(), "expected 'Frame Time:', found 'Frame' " + quoted(t));
  }
  motion.frame_time = tok.number("the frame time");
  if (!(motion.frame_time > 0)) {
    tok.fail(tok.line(), "frame time must be positive, found " + std::to_string(motion.frame_time));
  }
  return frames_line;
}

// The frames to read: the declared count, or with frames_as_found the lines after the Frame Time
// line that hold anything; rejected when the rest of the text cannot hold them.
long long frame_count(std::string_view text, const Tokenizer& tok, const BvhMotion& motion, int frames_line,
                      const BvhReadOptions& options) {
  const long long declared = motion.declared_frames;
  const int C = motion.skeleton.num_channels();
  const size_t remaining = text.size() - tok.pos();
  long long frame_lines = declared;
  if (options.frames_as_found) {
    frame_lines = 0;
    const std::string_view rest = text.substr(tok.pos());
    const std::size_t first_break = rest.find('\n');
    bool content = false;
    for (std::size_t i = first_break == std::string_view::npos ? rest.size() : first_break + 1; i < rest.size(); ++i) {
      if (rest[i] == '\n') {
        frame_lines += content;
        content = false;
      } else if (!is_space(rest[i])) {
        content = true;
      }
    }
    frame_lines += content;
    if (C == 0) frame_lines = declared;  // frames without channels are empty lines
  }
  // Bound memory by the input: each value needs at least one character and one separator, so a
  // frame count the rest of the file cannot hold is rejected before anything is allocated.
  if (C > 0 && static_cast<unsigned long long>(frame_lines) > remaining / (2 * static_cast<size_t>(C)) + 1) {
    tok.fail(frames_line, "declares " + std::to_string(frame_lines) + " frames of " + std::to_string(C) +
                              " channels, but the remaining " + std::to_string(remaining) +
                              " bytes can hold at most " + std::to_string(remaining / (2 * C) + 1));
  }
  if (C == 0 && static_cast<unsigned long long>(frame_lines) > remaining + 1) {
    tok.fail(frames_line, "declares " + std::to_string(frame_lines) + " frames but only " +
                              std::to_string(remaining) + " bytes follow");
  }
  if (frame_lines > 0x7fffffff) {
    tok.fail(frames_line, "frame count " + std::to_string(frame_lines) + " exceeds the supported 2^31 - 1");
  }
  return frame_lines;
}

// The frame lines after the Frame Time line into motion.frames (F x C).
void parse_frames(std::string_view text, const Tokenizer& tok, BvhMotion& motion, long long F, int frames_line) {
  const int C = motion.skeleton.num_channels();
  // Frames are parsed row by row into a small block, then copied into the column-major matrix a
  // block at a time (writing each value straight to c * F + f would touch C pages per line).
  motion.frames.resize(F, C);
  constexpr int kBlock = 256;
  std::vector<double> block(static_cast<size_t>(kBlock) * C);
  long long block_start = 0;
  auto flush_block = [&](long long upto) {
    const long long rows = upto - block_start;
    for (int c = 0; c < C; ++c) {
      double* dst = motion.frames.data() + static_cast<size_t>(c) * F + block_start;
      for (long long r = 0; r < rows; ++r) dst[r] = block[static_cast<size_t>(r) * C + c];
    }
    block_start = upto;
  };
  const char* p = text.data() + tok.pos();
  const char* const end = text.data() + text.size();
  int line = tok.current_line();
  // Rest of the "Frame Time" line must be empty.
  for (; p < end && *p != '\n'; ++p) {
    if (!is_space(*p)) tok.fail(line, "unexpected text after the frame time: expected the end of the line");
  }
  long long f = 0;
  while (p < end) {
    ++p;  // past the '\n' that ended the previous line
    ++line;
    // One frame line: C numbers separated by spaces or tabs ('\r' before '\n' counts as space).
    int count = 0;
    for (;;) {
      while (p < end && (*p == ' ' || *p == '\t' || *p == '\r' || *p == '\v' || *p == '\f')) ++p;
      if (p >= end || *p == '\n') break;
      if (count == 0 && f >= F) {
        tok.fail(line, "more frame lines than the " + std::to_string(F) + " declared by 'Frames:' at line " +
                           std::to_string(frames_line));
      }
      const char* b = p + (*p == '+' && p + 1 < end && p[1] != '-');  // from_chars rejects '+'
      double v;
      auto [ptr, ec] = std::from_chars(b, end, v);
      if (ec != std::errc() || ptr == b || (ptr < end && !is_space(*ptr)) || !std::isfinite(v)) {
        const char* token_end = p;
        while (token_end < end && !is_space(*token_end)) ++token_end;
        const std::string_view token(p, static_cast<size_t>(token_end - p));
        const std::string where = "frame " + std::to_string(f) + ", channel " + std::to_string(count) + " (" +
                                  channel_name_of(motion.skeleton, count) + ")";
        tok.parse_number(token, line, where.c_str());  // throws with the precise reason
        tok.fail(line, "expected a number for " + where + ", found " + quoted(token));
      }
      if (count < C) block[static_cast<size_t>(f - block_start) * C + count] = v;
      ++count;
      p = ptr;
    }
    if (count == 0) continue;  // blank line
    if (count != C) {
      tok.fail(line, "frame " + std::to_string(f) + " has " + std::to_string(count) + " values, expected " +
                         std::to_string(C) + " (one per channel)");
    }
    ++f;
    if (f - block_start == kBlock) flush_block(f);
  }
  flush_block(f);
  if (C == 0) f = F;  // frames without channels are empty lines: nothing to count
  if (f < F) {
    tok.fail(line, "end of file after " + std::to_string(f) + " frame lines, but 'Frames:' at line " +
                       std::to_string(frames_line) + " declared " + std::to_string(F));
  }
}

}  // namespace

BvhMotion parse_bvh(std::string_view text, const std::string& source, const BvhReadOptions& options) {
  // A UTF-8 byte order mark is harmless; skip it.
  if (text.substr(0, 3) == "\xEF\xBB\xBF") text.remove_prefix(3);
  Tokenizer tok(text, source);
  BvhMotion motion;
  parse_hierarchy(tok, motion.skeleton);
  const int frames_line = parse_motion_header(tok, motion);
  const long long frames = frame_count(text, tok, motion, frames_line, options);
  parse_frames(text, tok, motion, frames, frames_line);
  return motion;
}

BvhMotion read_bvh(const std::string& path, const BvhReadOptions& options) {
  return parse_bvh(read_file(path), path, options);
}

}  // namespace gesturegru::motion
