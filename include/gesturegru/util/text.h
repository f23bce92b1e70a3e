// Small text helpers shared by the modules.
#pragma once

#include <cctype>
#include <filesystem>
#include <string>
#include <string_view>

namespace gesturegru {

// ASCII lower case (file extensions, column and option names).
inline std::string lowercase(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

// ASCII case-insensitive equality (channel, parameter and marker names).
inline bool iequals(std::string_view a, std::string_view b) {
  if (a.size() != b.size()) return false;
  for (std::size_t i = 0; i < a.size(); ++i) {
    if (std::tolower(static_cast<unsigned char>(a[i])) != std::tolower(static_cast<unsigned char>(b[i]))) return false;
  }
  return true;
}

// A file name's extension with its dot, in lower case (".bvh"; "" when it has none).
inline std::string lower_extension(const std::string& path) {
  return lowercase(std::filesystem::path(path).extension().string());
}

}  // namespace gesturegru
