// Small text helpers shared by the modules.
#pragma once

#include <cctype>
#include <string>

namespace gesturegru {

// ASCII lower case (file extensions, column and option names).
inline std::string lowercase(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

}  // namespace gesturegru
