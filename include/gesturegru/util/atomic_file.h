// Writing files so that a crash, a kill or a full disk never leaves a partial file under the final
// name: the content goes to "<path>.tmp-<pid>" and is renamed over <path> only after it is complete
// and flushed to disk.
#pragma once

#include <functional>
#include <ostream>
#include <string>

#include <nlohmann/json.hpp>

namespace gesturegru {

// Calls write(stream) on a temporary file beside `path`, checks the stream, fsyncs it and renames
// it to `path`. On any failure the temporary file is removed and RuntimeFailure is thrown naming
// `path`; an existing file at `path` is left untouched.
void write_file_atomically(const std::string& path, const std::function<void(std::ostream&)>& write);

// Same for content already in memory.
void write_file_atomically(const std::string& path, const std::string& content);

// Reads a whole file; DataError naming the path when it cannot be opened or read.
std::string read_file(const std::string& path);

// Reads and parses a JSON file: read_file's errors, then DataError "<label>: not valid JSON at byte
// N: ..." for a syntax error or "<label>: not valid JSON (expected <expected>): ..." for a value
// JSON cannot hold (a number too large for a double, "1e400"). `label` is "'<path>'" when empty.
nlohmann::json read_json_file(const std::string& path, const std::string& expected, std::string label = "");

}  // namespace gesturegru
