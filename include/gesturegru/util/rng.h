// Deterministic random numbers for initialisation, batch sampling and noise (the model's
// initial weights, training windows, seed noise). Built on
// std::mt19937_64 (whose output sequence the C++ standard fixes) with our own conversions to
// uniform / normal / integer values, so that a seed gives the same numbers with every standard
// library. The full state serialises to a string for checkpoints.
#pragma once

#include <cstdint>
#include <random>
#include <string>

namespace gesturegru {

class Rng {
 public:
  explicit Rng(std::uint64_t seed = 0);

  std::uint64_t next_u64() { return engine_(); }
  // Uniform in [0, 1) with 53 random bits.
  double uniform01();
  // Uniform in [low, high).
  double uniform(double low, double high) { return low + (high - low) * uniform01(); }
  // Uniform integer in [0, n) without modulo bias (rejection); n > 0.
  std::uint64_t uniform_int(std::uint64_t n);
  // Standard normal (Box-Muller on two uniform01 draws; no cached second value so the state is
  // exactly the engine's).
  double normal();

  // Engine state as text (the standard's operator<< format of mt19937_64); set_state inverts it and
  // throws DataError when the text is not a valid state.
  std::string state() const;
  void set_state(const std::string& text);

 private:
  std::mt19937_64 engine_;
};

}  // namespace gesturegru
