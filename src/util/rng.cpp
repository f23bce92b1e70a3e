#include "gesturegru/util/rng.h"

#include "gesturegru/util/error.h"

#include <cmath>
#include <limits>
#include <sstream>

namespace gesturegru {

Rng::Rng(std::uint64_t seed) : engine_(seed) {}

double Rng::uniform01() {
  // Top 53 bits -> exactly representable multiples of 2^-53 in [0, 1).
  return static_cast<double>(engine_() >> 11) * (1.0 / 9007199254740992.0);
}

std::uint64_t Rng::uniform_int(std::uint64_t n) {
  if (n == 0) throw ConfigError("Rng::uniform_int: n must be positive");
  // Reject the top partial block so every value is equally likely.
  const std::uint64_t limit = std::numeric_limits<std::uint64_t>::max() -
                              std::numeric_limits<std::uint64_t>::max() % n;
  std::uint64_t v;
  do {
    v = engine_();
  } while (v >= limit);
  return v % n;
}

double Rng::normal() {
  const double pi = 3.14159265358979323846;
  double u1 = uniform01();
  const double u2 = uniform01();
  if (u1 <= 0) u1 = 1.0 / 9007199254740992.0;  // log(0) guard
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(2 * pi * u2);
}

std::string Rng::state() const {
  std::ostringstream out;
  out << engine_;
  return out.str();
}

void Rng::set_state(const std::string& text) {
  std::istringstream in(text);
  std::mt19937_64 engine;
  in >> engine;
  if (in.fail()) {
    throw DataError("random-number state: not a valid mt19937_64 state (" +
                    std::to_string(text.size()) + " characters)");
  }
  engine_ = engine;
}

}  // namespace gesturegru
