#include "gesturegru/util/atomic_file.h"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "gesturegru/util/error.h"

namespace gesturegru {

namespace {

void fsync_path(const std::string& path) {
  int fd = ::open(path.c_str(), O_RDONLY);
  if (fd < 0) return;
  ::fsync(fd);
  ::close(fd);
}

}  // namespace

void write_file_atomically(const std::string& path,
                           const std::function<void(std::ostream&)>& write) {
  const std::string tmp = path + ".tmp-" + std::to_string(::getpid());
  try {
    {
      std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
      if (!out) {
        throw RuntimeFailure("cannot create '" + tmp + "': " + std::strerror(errno));
      }
      write(out);
      out.flush();
      if (!out) throw RuntimeFailure("writing '" + tmp + "' failed (disk full?)");
    }
    fsync_path(tmp);
    if (std::rename(tmp.c_str(), path.c_str()) != 0) {
      throw RuntimeFailure("cannot rename '" + tmp + "' to '" + path + "': " + std::strerror(errno));
    }
    const std::string parent = std::filesystem::path(path).parent_path().string();
    fsync_path(parent.empty() ? "." : parent);
  } catch (...) {
    std::remove(tmp.c_str());
    throw;
  }
}

void write_file_atomically(const std::string& path, const std::string& content) {
  write_file_atomically(path, [&](std::ostream& out) { out.write(content.data(), content.size()); });
}

std::string read_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw DataError("cannot open '" + path + "': " + std::strerror(errno));
  std::ostringstream buffer;
  buffer << in.rdbuf();
  if (in.bad()) throw DataError("cannot read '" + path + "'");
  return buffer.str();
}

nlohmann::json read_json_file(const std::string& path, const std::string& expected, std::string label) {
  const std::string text = read_file(path);
  if (label.empty()) label = "'" + path + "'";
  try {
    return nlohmann::json::parse(text);
  } catch (const nlohmann::json::parse_error& e) {
    throw DataError(label + ": not valid JSON at byte " + std::to_string(e.byte) + ": " + e.what());
  } catch (const nlohmann::json::exception& e) {
    throw DataError(label + ": not valid JSON (expected " + expected + "): " + e.what());  // out_of_range 406
  }
}

}  // namespace gesturegru
