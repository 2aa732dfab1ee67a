// ChangeIt3D Chamfer (GD) and the masked Chamfer of l-GD.
// The distances must not be contracted into FMAs: the oracle is the float32
// kernel's (dx*dx + dy*dy) + dz*dz, bit for bit.
#pragma GCC optimize("fp-contract=off")
#include "blendedpc/metrics/chamfer.hpp"

#include <cmath>
#include <limits>
#include <string>

#if defined(__AVX2__)
#include <immintrin.h>
#endif

#include "blendedpc/core/error.hpp"

namespace bpc::metrics {

namespace {

// Structure-of-arrays copy of a cloud, padded to a multiple of 8 with +inf
// coordinates (their distance is +inf, never a strict minimum).
struct Soa {
  std::vector<float> x, y, z;
  int n = 0;
  explicit Soa(const Coords& c) : n(static_cast<int>(c.rows())) {
    const int padded = (n + 7) / 8 * 8;
    const float inf = std::numeric_limits<float>::infinity();
    x.assign(padded, inf);
    y.assign(padded, inf);
    z.assign(padded, inf);
    for (int i = 0; i < n; ++i) {
      x[i] = c(i, 0);
      y[i] = c(i, 1);
      z[i] = c(i, 2);
    }
  }
};

// One query against all of `to`: strict '<' keeps the first minimum.
inline void nearest_scalar(float qx, float qy, float qz, const Soa& to, float* best_d, int32_t* best_i) {
  float best = std::numeric_limits<float>::infinity();
  int32_t bi = 0;
  for (int j = 0; j < to.n; ++j) {
    float dx = to.x[j] - qx, dy = to.y[j] - qy, dz = to.z[j] - qz;
    float d = dx * dx + dy * dy + dz * dz;
    if (d < best || j == 0) {
      best = d;
      bi = j;
    }
  }
  *best_d = best;
  *best_i = bi;
}

}  // namespace

NearestNeighbors nearest_squared(const Coords& from, const Coords& to) {
  if (to.rows() < 1) throw InputError("chamfer", "the cloud searched is empty");
  const Soa t(to);
  const int n = static_cast<int>(from.rows());
  NearestNeighbors out;
  out.dist.resize(n);
  out.idx.resize(n);
#if defined(__AVX2__)
  const int blocks = static_cast<int>(t.x.size()) / 8;
  const __m256i step = _mm256_set1_epi32(8);
  for (int i = 0; i < n; ++i) {
    const __m256 qx = _mm256_set1_ps(from(i, 0)), qy = _mm256_set1_ps(from(i, 1)), qz = _mm256_set1_ps(from(i, 2));
    __m256 best = _mm256_set1_ps(std::numeric_limits<float>::infinity());
    __m256i best_i = _mm256_setzero_si256();
    __m256i cur_i = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
    for (int b = 0; b < blocks; ++b) {
      __m256 dx = _mm256_sub_ps(_mm256_loadu_ps(&t.x[8 * b]), qx);
      __m256 dy = _mm256_sub_ps(_mm256_loadu_ps(&t.y[8 * b]), qy);
      __m256 dz = _mm256_sub_ps(_mm256_loadu_ps(&t.z[8 * b]), qz);
      // (dx*dx + dy*dy) + dz*dz, separate multiplies and adds (no FMA).
      __m256 d = _mm256_add_ps(_mm256_add_ps(_mm256_mul_ps(dx, dx), _mm256_mul_ps(dy, dy)), _mm256_mul_ps(dz, dz));
      __m256 lt = _mm256_cmp_ps(d, best, _CMP_LT_OQ);
      best = _mm256_blendv_ps(best, d, lt);
      best_i = _mm256_castps_si256(_mm256_blendv_ps(_mm256_castsi256_ps(best_i), _mm256_castsi256_ps(cur_i), lt));
      cur_i = _mm256_add_epi32(cur_i, step);
    }
    // Each lane holds its own first minimum; the answer is the lowest index
    // among the lanes holding the overall minimum.
    alignas(32) float bd[8];
    alignas(32) int32_t bix[8];
    _mm256_store_ps(bd, best);
    _mm256_store_si256(reinterpret_cast<__m256i*>(bix), best_i);
    float m = bd[0];
    int32_t mi = bix[0];
    for (int l = 1; l < 8; ++l)
      if (bd[l] < m || (bd[l] == m && bix[l] < mi)) {
        m = bd[l];
        mi = bix[l];
      }
    if (!(m < std::numeric_limits<float>::infinity())) {
      // Every distance is +inf or NaN (non-finite input): fall back to the
      // kernel's own loop, which keeps index 0's value.
      nearest_scalar(from(i, 0), from(i, 1), from(i, 2), t, &m, &mi);
    }
    out.dist[i] = m;
    out.idx[i] = mi;
  }
#else
  for (int i = 0; i < n; ++i) nearest_scalar(from(i, 0), from(i, 1), from(i, 2), t, &out.dist[i], &out.idx[i]);
#endif
  return out;
}

ChamferResult chamfer(const Coords& a, const Coords& b) {
  if (a.rows() < 1 || b.rows() < 1) throw InputError("chamfer", "both clouds must have at least one point");
  ChamferResult r;
  r.a_to_b = nearest_squared(a, b);
  r.b_to_a = nearest_squared(b, a);
  double sa = 0, sb = 0;
  for (float d : r.a_to_b.dist) sa += d;
  for (float d : r.b_to_a.dist) sb += d;
  const double na = double(a.rows()), nb = double(b.rows());
  r.mean_a = sa / na;
  r.mean_b = sb / nb;
  r.chamfer = static_cast<float>((sa + sb) / (na + nb));
  return r;
}

float chamfer_distance(const Coords& a, const Coords& b) { return chamfer(a, b).chamfer; }

double masked_chamfer(const Coords& a, const Coords& b, const std::vector<uint8_t>& mask_a,
                      const std::vector<uint8_t>& mask_b) {
  if (mask_a.size() != size_t(a.rows()) || mask_b.size() != size_t(b.rows()))
    throw InputError("masked chamfer", "a mask needs one entry per point (" + std::to_string(mask_a.size()) + " for " +
                                           std::to_string(a.rows()) + " points, " + std::to_string(mask_b.size()) +
                                           " for " + std::to_string(b.rows()) + ")");
  // a[~mask] = 10e6 (generic_metrics.py chamfer_dists_on_masked_pointclouds)
  constexpr float kFar = 10e6f;
  Coords ma = a, mb = b;
  int64_t wa = 0, wb = 0;
  for (Eigen::Index i = 0; i < ma.rows(); ++i) {
    if (mask_a[i]) ++wa; else ma.row(i).setConstant(kFar);
  }
  for (Eigen::Index i = 0; i < mb.rows(); ++i) {
    if (mask_b[i]) ++wb; else mb.row(i).setConstant(kFar);
  }
  auto da = nearest_squared(ma, mb).dist;
  auto db = nearest_squared(mb, ma).dist;
  double sa = 0, sb = 0;
  for (size_t i = 0; i < da.size(); ++i) if (mask_a[i]) sa += da[i];
  for (size_t i = 0; i < db.size(); ++i) if (mask_b[i]) sb += db[i];
  // numpy: float32 row sums, added in float32, divided by an int64 count in float64.
  float total = static_cast<float>(sa) + static_cast<float>(sb);
  return double(total) / double(wa + wb);
}

double gd_mean(const std::vector<float>& per_pair) {
  if (per_pair.empty()) return std::numeric_limits<double>::quiet_NaN();
  double s = 0;
  for (float v : per_pair) s += v;
  return double(static_cast<float>(s / double(per_pair.size())));
}

double round_score(double value, double scale) { return std::nearbyint(value * scale * 1000.0) / 1000.0; }

}  // namespace bpc::metrics
