#pragma once
// Helpers shared by the geometry and segment suites.
#include <cstdint>
#include <random>

#include "blendedpc/geometry/coords.hpp"

namespace bpc::geometry::test {

// n points with coordinates drawn from N(0, sigma^2) by std::mt19937_64(seed).
inline Coords random_points(int n, uint64_t seed, float sigma = 0.3f) {
  std::mt19937_64 g(seed);
  std::normal_distribution<float> d(0.0f, sigma);
  Coords p(n, 3);
  for (int i = 0; i < n; ++i)
    for (int c = 0; c < 3; ++c) p(i, c) = d(g);
  return p;
}

}  // namespace bpc::geometry::test
