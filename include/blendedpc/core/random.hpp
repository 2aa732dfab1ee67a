#pragma once
// Deterministic pseudo-random values for generated weights (tiny test models,
// full-size bench models): splitmix64 (Steele, Lea & Flood 2014) is small,
// fast and gives the same stream on every platform, unlike <random>'s
// distributions.
#include <cstddef>
#include <cstdint>
#include <string_view>

namespace bpc {

// splitmix64's increment (the golden ratio in 64 bits) and its output mixer.
inline constexpr uint64_t kSplitMix64Gamma = 0x9E3779B97F4A7C15ull;
inline uint64_t splitmix64_mix(uint64_t z) {
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

struct SplitMix64 {
  uint64_t state = 0;
  uint64_t next() { return splitmix64_mix(state += kSplitMix64Gamma); }
  // Uniform in [lo, hi) with 24 random bits.
  float uniform(float lo, float hi) { return lo + (hi - lo) * float(double(next() >> 40) * (1.0 / 16777216.0)); }
};

// 64-bit FNV-1a of a string.
inline uint64_t fnv1a(std::string_view s) {
  uint64_t h = 1469598103934665603ull;
  for (unsigned char c : s) h = (h ^ c) * 1099511628211ull;
  return h;
}

// A seed for the stream named `key` under `seed`: the key's FNV-1a (made odd) times
// the splitmix64 increment added to the seed, through splitmix64's mixer.
inline uint64_t keyed_seed(uint64_t seed, std::string_view key) {
  return splitmix64_mix(seed + kSplitMix64Gamma * (fnv1a(key) | 1));
}

// The values of one named tensor: uniform with the given mean and standard
// deviation (half-width sqrt(3) sd), from the stream seeded with
// seed ^ fnv1a(name), so a tensor's values do not depend on which others exist.
inline void fill_uniform(float* out, size_t n, std::string_view name, uint64_t seed, float mean, float sd) {
  SplitMix64 g{seed ^ fnv1a(name)};
  const float a = 1.7320508f * sd * 2.f / 16777216.f;
  for (size_t i = 0; i < n; ++i) out[i] = mean + (float(g.next() >> 40) - 8388608.f) * a;
}

}  // namespace bpc
