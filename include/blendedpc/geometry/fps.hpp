#pragma once
// Farthest-point sampling exactly as Point-E's PointCloud.farthest_point_sample
// (point_e/util/point_cloud.py): indices[0] = start_index, then repeatedly the argmax
// (first index on ties) of the running minimum of
//   d_idx(p) = (|p|^2 + |p_idx|^2) - 2 (p . p_idx)
// in float32, with |p|^2 = (x*x + y*y) + z*z and the dot as the fused chain
// fma(z, z_i, fma(y, y_i, x*x_i)) - the rounding of numpy's BLAS matvec that produced the
// fixtures (a plain dot changes 189 of 4096 picks on the sampler fixture's chair).
// When k >= N upstream returns the cloud unchanged (no start index is drawn); so do we:
// the identity 0..N-1.
#include <cstdint>
#include <vector>

#include "blendedpc/geometry/coords.hpp"

namespace bpc::geometry {

std::vector<int> farthest_point_sample(const Coords& coords, int k, int64_t start_index);

// A start index in [0, n) drawn from std::mt19937_64(seed) (upstream draws Python's
// random.randrange; pass a recorded index instead to reproduce an upstream run).
int64_t fps_start_index(int64_t n, uint64_t seed);

}  // namespace bpc::geometry
