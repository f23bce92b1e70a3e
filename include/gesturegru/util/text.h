// Small text helpers shared by the modules.
#pragma once

#include <cctype>
#include <filesystem>
#include <string>

namespace gesturegru {

// ASCII lower case (file extensions, column and option names).
inline std::string lowercase(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

// A file name's extension with its dot, in lower case (".bvh"; "" when it has none).
inline std::string lower_extension(const std::string& path) {
  return lowercase(std::filesystem::path(path).extension().string());
}

}  // namespace gesturegru
