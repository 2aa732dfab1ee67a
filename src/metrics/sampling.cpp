// numpy legacy RandomState draws (numpy 1.24 random/mtrand.pyx, _bounded_integers,
// distributions.c) and the metric subsampling rules.
#include "blendedpc/metrics/sampling.hpp"

#include <numeric>
#include <string>

#include "blendedpc/core/error.hpp"
#include "blendedpc/geometry/fps.hpp"

namespace bpc::metrics {

namespace {

// Smallest all-ones mask covering max (numpy gen_mask).
uint64_t gen_mask(uint64_t max) {
  uint64_t mask = max;
  mask |= mask >> 1;
  mask |= mask >> 2;
  mask |= mask >> 4;
  mask |= mask >> 8;
  mask |= mask >> 16;
  mask |= mask >> 32;
  return mask;
}

}  // namespace

uint64_t NumpyRandomState::random_interval(uint64_t max) {
  if (max == 0) return 0;
  const uint64_t mask = gen_mask(max);
  uint64_t value;
  if (max <= 0xffffffffull) {
    while ((value = (next_uint32() & mask)) > max) {
    }
  } else {
    // mt19937_next64: (hi << 32) | lo
    auto next64 = [this] {
      uint64_t hi = next_uint32();
      return (hi << 32) | next_uint32();
    };
    while ((value = (next64() & mask)) > max) {
    }
  }
  return value;
}

std::vector<int64_t> NumpyRandomState::permutation(int64_t n) {
  std::vector<int64_t> x(static_cast<size_t>(n));
  std::iota(x.begin(), x.end(), int64_t{0});
  for (int64_t i = n - 1; i >= 1; --i) {
    int64_t j = static_cast<int64_t>(random_interval(static_cast<uint64_t>(i)));
    std::swap(x[i], x[j]);
  }
  return x;
}

std::vector<int64_t> NumpyRandomState::randint(int64_t low, int64_t high, int64_t size) {
  if (high <= low) throw InputError("randint", "high (" + std::to_string(high) + ") must exceed low (" + std::to_string(low) + ")");
  // _rand_int64 -> random_bounded_uint64_fill(off = low, rng = high - low - 1, use_masked = true)
  const uint64_t rng = static_cast<uint64_t>(high - low - 1);
  std::vector<int64_t> out(static_cast<size_t>(size));
  for (auto& v : out) {
    uint64_t r;
    if (rng == 0) {
      r = 0;
    } else if (rng <= 0xffffffffull) {
      if (rng == 0xffffffffull) {
        r = next_uint32();
      } else {
        const uint64_t mask = gen_mask(rng);
        while ((r = (next_uint32() & mask)) > rng) {
        }
      }
    } else {
      r = random_interval(rng);  // same masked rejection on 64-bit draws
    }
    v = low + static_cast<int64_t>(r);
  }
  return out;
}

std::vector<int64_t> NumpyRandomState::choice(int64_t pop_size, int64_t size, bool replace) {
  if (pop_size < 1) throw InputError("choice", "population must be non-empty");
  if (size < 0) throw InputError("choice", "negative sample size");
  if (replace) return randint(0, pop_size, size);
  if (size > pop_size)
    throw InputError("choice", "cannot take a larger sample (" + std::to_string(size) +
                                   ") than the population (" + std::to_string(pop_size) + ") without replacement");
  auto p = permutation(pop_size);
  p.resize(static_cast<size_t>(size));
  return p;
}

std::vector<int64_t> uniform_subsample_indices(int64_t n_points, int64_t n_samples, uint32_t seed) {
  NumpyRandomState rs(seed);
  return rs.choice(n_points, n_samples, n_samples > n_points);
}

io::Coords uniform_subsample(const io::Coords& coords, int64_t n_samples, uint32_t seed) {
  return gather_rows(coords, uniform_subsample_indices(coords.rows(), n_samples, seed));
}

std::vector<int> fps_downsample_indices(const io::Coords& coords, int n, uint64_t seed) {
  if (coords.rows() < 1) throw InputError("fps_downsample", "empty cloud");
  return geometry::farthest_point_sample(coords, n, geometry::fps_start_index(coords.rows(), seed));
}

io::Coords fps_downsample(const io::Coords& coords, int n, uint64_t seed) {
  if (coords.rows() <= n) return coords;
  return gather_rows(coords, fps_downsample_indices(coords, n, seed));
}

}  // namespace bpc::metrics
