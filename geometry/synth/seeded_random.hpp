#pragma once
// SplitMix64: the small, fast, seedable generator synthetic content is drawn from. Chosen over the
// <random> engines + distributions because its output is fixed by this code alone: the same seed
// gives byte-identical subjects with any standard library.
#include <cstdint>

namespace ctrlavatar::geometry {

// Advances `state` and returns the next 64 random bits.
inline uint64_t splitmix64_next(uint64_t& state) {
  uint64_t z = (state += 0x9E3779B97F4A7C15ull);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

// Uniform in [0, 1) from the top 53 bits.
inline double splitmix64_uniform(uint64_t& state) {
  return static_cast<double>(splitmix64_next(state) >> 11) * (1.0 / 9007199254740992.0);
}

}  // namespace ctrlavatar::geometry
