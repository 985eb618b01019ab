/// @file random.h
/// @brief Counter-based random numbers: a value is a pure function of (seed, stream, counter).
///
/// No generator state is carried between threads or processes, so a result depends only on the
/// run's seed and the index of the ray or photon that drew it, never on who computed it.
#pragma once

#include <cstdint>

namespace grin {

/// SplitMix64's finalizer: a bijective 64-bit mix with full avalanche.
constexpr std::uint64_t mix64(std::uint64_t z) {
  z += 0x9e3779b97f4a7c15ULL;
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

/// A stream of uniform numbers for one (seed, index): draw k is a hash of (seed, index, k).
class CounterRng {
 public:
  constexpr CounterRng(std::uint64_t seed, std::uint64_t index)
      : mKey(mix64(mix64(seed) ^ (index * 0xd1342543de82ef95ULL + 0x632be59bd9b4e019ULL))) {}
  /// Uniform in [0, 1) with 53 random bits.
  double uniform() { return static_cast<double>(next() >> 11) * 0x1.0p-53; }
  std::uint64_t next() { return mix64(mKey ^ mix64(++mCounter)); }

 private:
  std::uint64_t mKey;
  std::uint64_t mCounter = 0;
};

}  // namespace grin
