// The project's one pseudo-random generator: SplitMix64 (Steele, Lea and Flood, "Fast
// splittable pseudorandom number generators", OOPSLA 2014). 2^64 period per stream; mix64 is
// its finaliser, a bijection whose every output bit depends on every input bit, so nearby
// inputs (consecutive seeds, vertices, chunks) give unrelated outputs, and it is the project's
// hash for deriving seeds.
#pragma once

#include <cstdint>

namespace prt {

inline constexpr std::uint64_t kSplitMixGamma = 0x9e3779b97f4a7c15ull;  // 2^64 / golden ratio

constexpr std::uint64_t mix64(std::uint64_t z) {
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
  return z ^ (z >> 31);
}

// SplitMix64's output for state z, SplitMix64(z).next(): a stream's value as a function of its
// position, for streams that are walked by hashing (state = splitmix64(state)).
constexpr std::uint64_t splitmix64(std::uint64_t z) { return mix64(z + kSplitMixGamma); }

class SplitMix64 {
 public:
  explicit constexpr SplitMix64(std::uint64_t seed) : state_(seed) {}
  constexpr std::uint64_t next() {
    state_ += kSplitMixGamma;
    return mix64(state_);
  }
  // Uniform in [0, 1): the top 53 bits.
  constexpr double uniform() { return static_cast<double>(next() >> 11) * 0x1.0p-53; }

 private:
  std::uint64_t state_;
};

}  // namespace prt
