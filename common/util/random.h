// Portable, deterministic randomness for data that must come out the same,
// to the byte, on every machine: std::mt19937_64 is specified exactly, but the
// standard distributions and std::hash are not, so the pieces built on top of
// the raw 64-bit outputs live here. Pure functions; thread-safe.
#ifndef MOTIONSEARCH_COMMON_UTIL_RANDOM_H_
#define MOTIONSEARCH_COMMON_UTIL_RANDOM_H_

#include <cstdint>
#include <random>

#include "absl/strings/string_view.h"

namespace motionsearch {

// SplitMix64's finalizer: a bijection under which nearby inputs (seed,
// seed + 1) give unrelated outputs.
inline uint64_t Mix64(uint64_t x) {
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}

// FNV-1a of the bytes: a string hash that is the same everywhere.
inline uint64_t HashString(absl::string_view s) {
  uint64_t h = 0xcbf29ce484222325ULL;
  for (unsigned char c : s) h = (h ^ c) * 0x100000001b3ULL;
  return h;
}

// Uniform in [0, 1) from the top 53 bits of `bits`.
inline double UniformFromBits(uint64_t bits) { return static_cast<double>(bits >> 11) * 0x1.0p-53; }
inline double Uniform01(std::mt19937_64& rng) { return UniformFromBits(rng()); }

}  // namespace motionsearch

#endif  // MOTIONSEARCH_COMMON_UTIL_RANDOM_H_
