#include "blendedpc/geometry/fps.hpp"

#include <cmath>
#include <random>

#include "blendedpc/core/error.hpp"

// The roundings below are part of the contract (they decide near-ties): keep the compiler
// from fusing the multiply-adds we want unfused.
#pragma GCC optimize("fp-contract=off")

namespace bpc::geometry {

namespace {

// The fused multiply-adds need the FMA instruction to be inlined: without it (the x86-64
// baseline) std::fma is a libm call, and the libm calls here were 20 % of an eval row's time.
// Either clone rounds the same (a fused multiply-add is exact before its one rounding).
#if defined(__x86_64__)
#define BPC_FMA_CLONES __attribute__((target_clones("fma", "default")))
#else
#define BPC_FMA_CLONES
#endif

// cur[j] = (first ? d : min(cur[j], d)), d the squared distance of point j to point idx
// computed as upstream's sum of squares minus twice the dot product. The clouds are finite
// (io::validate), so the plain comparison gives np.minimum's value.
BPC_FMA_CLONES void update_distances(const float* p, const float* sq, float* cur, int64_t n, int64_t idx,
                                     bool first) {
  const float xi = p[3 * idx], yi = p[3 * idx + 1], zi = p[3 * idx + 2];
  const float sqi = sq[idx];
  for (int64_t j = 0; j < n; ++j) {
    // coords @ coords[idx] as the BLAS kernel rounds it
    const float dot = std::fma(p[3 * j + 2], zi, std::fma(p[3 * j + 1], yi, p[3 * j] * xi));
    const float sum = sq[j] + sqi;
    const float d = sum - 2.0f * dot;
    cur[j] = first || d < cur[j] ? d : cur[j];
  }
}

}  // namespace

std::vector<int> farthest_point_sample(const Coords& coords, int k, int64_t start_index) {
  const int64_t n = coords.rows();
  if (k < 0) throw InputError("farthest_point_sample", "k must be >= 0, got " + std::to_string(k));
  std::vector<int> indices;
  if (n <= k) {  // upstream: `if len(self.coords) <= num_points: return self`
    indices.resize(n);
    for (int64_t i = 0; i < n; ++i) indices[i] = int(i);
    return indices;
  }
  if (k == 0) return indices;
  if (start_index < 0 || start_index >= n)
    throw InputError("farthest_point_sample", "start index " + std::to_string(start_index) +
                                                  " out of range [0, " + std::to_string(n) + ")");
  const float* p = coords.data();
  std::vector<float> sq(n);
  for (int64_t i = 0; i < n; ++i) {
    const float x = p[3 * i], y = p[3 * i + 1], z = p[3 * i + 2];
    const float xx = x * x, yy = y * y, zz = z * z;
    const float s = xx + yy;
    sq[i] = s + zz;  // np.sum(coords**2, axis=-1)
  }
  std::vector<float> cur(n);
  indices.resize(k);
  indices[0] = int(start_index);
  update_distances(p, sq.data(), cur.data(), n, start_index, true);
  for (int i = 1; i < k; ++i) {
    int64_t best = 0;
    float best_v = cur[0];
    for (int64_t j = 1; j < n; ++j)
      if (cur[j] > best_v) { best_v = cur[j]; best = j; }  // np.argmax: first maximum wins
    indices[i] = int(best);
    update_distances(p, sq.data(), cur.data(), n, best, false);
  }
  return indices;
}

int64_t fps_start_index(int64_t n, uint64_t seed) {
  if (n <= 0) throw InputError("farthest_point_sample", "cannot pick a start in an empty cloud");
  std::mt19937_64 rng(seed);
  std::uniform_int_distribution<int64_t> dist(0, n - 1);
  return dist(rng);
}

}  // namespace bpc::geometry
