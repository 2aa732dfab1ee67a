#pragma once
// How the metric inputs are brought to a common point count.
//  * ChangeIt3D's loader subsample (changeit3d in_out/pointcloud.py uniform_subsample):
//    np.random.seed(seed) before EVERY call, then np.random.choice(N, n, replace = n > N).
//    NumpyRandomState reproduces numpy's legacy RandomState (MT19937, init_genrand
//    seeding) and the draws choice() makes, so the index sets equal numpy's exactly.
//  * The paper's FPS to 2048 points before GD / l-GD (Point-E farthest_point_sample,
//    geometry/fps.hpp).
// See also: chamfer.hpp (GD), lgd.hpp.
#include <cstdint>
#include <random>
#include <vector>

#include "blendedpc/io/point_cloud.hpp"

namespace bpc::metrics {

// ChangeIt3D evaluates clouds of this many points (evaluate_change_it_3d.py --n_sample_points).
inline constexpr int kMetricPoints = 2048;
// uniform_subsample's random_seed in pc_loader_from_npz / evaluate_change_it_3d.py.
inline constexpr uint32_t kChangeIt3dSeed = 2022;

// numpy.random.RandomState (legacy): MT19937 seeded by init_genrand(seed)
// (numpy _mt19937.pyx _legacy_seeding -> mt19937_seed; std::mt19937 has the same
// seeding and tempering), and the legacy draws built on it.
class NumpyRandomState {
 public:
  explicit NumpyRandomState(uint32_t seed) : mt_(seed) {}

  uint32_t next_uint32() { return static_cast<uint32_t>(mt_()); }
  // numpy random_interval(max): masked rejection in [0, max] (32-bit draws
  // while max fits in 32 bits, else two draws per 64-bit value, high word first).
  uint64_t random_interval(uint64_t max);
  // RandomState.permutation(n) = shuffle(arange(n)): for i = n-1 .. 1,
  // swap(x[i], x[random_interval(i)]) (numpy _shuffle_raw).
  std::vector<int64_t> permutation(int64_t n);
  // RandomState.randint(low, high, size) for int64 (legacy masked bounded draws).
  std::vector<int64_t> randint(int64_t low, int64_t high, int64_t size);
  // RandomState.choice(pop_size, size, replace) with uniform p:
  // replace -> randint(0, pop_size, size); else permutation(pop_size)[:size].
  // InputError when size > pop_size without replacement, or pop_size < 1.
  std::vector<int64_t> choice(int64_t pop_size, int64_t size, bool replace);

 private:
  std::mt19937 mt_;
};

// uniform_subsample's indices: seed, then choice(n_points, n_samples, replace = n_samples > n_points).
std::vector<int64_t> uniform_subsample_indices(int64_t n_points, int64_t n_samples,
                                               uint32_t seed = kChangeIt3dSeed);
// coords[uniform_subsample_indices(...)]. A cloud already of n_samples points is
// still permuted, as upstream does (choice without replacement of all points).
io::Coords uniform_subsample(const io::Coords& coords, int64_t n_samples, uint32_t seed = kChangeIt3dSeed);

// The paper's preparation for GD / l-GD: farthest-point-sample to n points
// (Point-E's FPS, start index from geometry::fps_start_index(N, seed)); a cloud with
// at most n points is returned unchanged.
io::Coords fps_downsample(const io::Coords& coords, int n = kMetricPoints, uint64_t seed = 0);
// The FPS indices themselves (identity 0..N-1 when N <= n).
std::vector<int> fps_downsample_indices(const io::Coords& coords, int n = kMetricPoints, uint64_t seed = 0);

// Rows of coords at idx (any integer type).
template <typename Int>
io::Coords gather_rows(const io::Coords& coords, const std::vector<Int>& idx) {
  io::Coords out(static_cast<Eigen::Index>(idx.size()), 3);
  for (size_t i = 0; i < idx.size(); ++i) out.row(static_cast<Eigen::Index>(i)) = coords.row(static_cast<Eigen::Index>(idx[i]));
  return out;
}

}  // namespace bpc::metrics
