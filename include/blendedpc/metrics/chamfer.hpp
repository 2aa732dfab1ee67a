#pragma once
// GD: Chamfer distance exactly as ChangeIt3D computes it (changeit3d
// evaluation/generic_metrics.py chamfer_dists, losses/chamfer.py chamfer_loss on
// ThibaultGROUEIX ChamferDistancePytorch chamfer3D).
//  * dist_a[i] = min_j |b_j - a_i|^2: SQUARED distance, float32, computed as
//    (dx*dx + dy*dy) + dz*dz with d = b_j - a_i (the kernel's order, no FMA);
//    idx_a[i] = the first j attaining it. dist_b / idx_b with the roles swapped.
//  * CD(a, b) = (Na mean(dist_a) + Nb mean(dist_b)) / (Na + Nb): the mean over the
//    union of both directions (NOT mean_a + mean_b, the disabled fallback).
//  * GD = mean over pairs of CD (float32), x1000, rounded to 3 decimals.
// Clouds are in the ShapeTalk frame, unnormalised (no scaling before GD).
// Brute force, blocked and vectorised: exact ties by construction; 2048 x 2048
// takes a few milliseconds.
#include <cstdint>
#include <vector>

#include "blendedpc/io/point_cloud.hpp"

namespace bpc::metrics {

using io::Coords;

struct NearestNeighbors {
  std::vector<float> dist;   // squared distance to the nearest point, per query point
  std::vector<int32_t> idx;  // its index (first minimum)
};

// For every point of `from`, its nearest point in `to`. `to` must be non-empty.
NearestNeighbors nearest_squared(const Coords& from, const Coords& to);

struct ChamferResult {
  NearestNeighbors a_to_b;  // dist_a / idx_a
  NearestNeighbors b_to_a;  // dist_b / idx_b
  double mean_a = 0, mean_b = 0;  // mean(dist_a), mean(dist_b)
  float chamfer = 0;        // (Na mean_a + Nb mean_b) / (Na + Nb), float32 as upstream
  double sum_of_means() const { return mean_a + mean_b; }  // losses/nn_distance.py fallback, for contrast only
};

ChamferResult chamfer(const Coords& a, const Coords& b);
// Just CD(a, b) (float32).
float chamfer_distance(const Coords& a, const Coords& b);

// chamfer_dists_on_masked_pointclouds for one pair: mask = white list (nonzero =
// the point counts). Upstream's trick, done literally: non-white points are moved
// to (1e7, 1e7, 1e7), squared NN distances both ways, non-white distances
// zeroed, (sum_a + sum_b) / (n_white_a + n_white_b) with float32 sums divided in
// float64. NaN when both white lists are empty (0/0, as upstream).
double masked_chamfer(const Coords& a, const Coords& b, const std::vector<uint8_t>& mask_a,
                      const std::vector<uint8_t>& mask_b);

// torch.mean over float32 per-pair values, returned as a Python float would be.
double gd_mean(const std::vector<float>& per_pair);
// all_metrics' report: round(value * 1000, 3) (ChangeIt3D's scale_chamfer_by).
double round_score(double value, double scale = 1000.0);

}  // namespace bpc::metrics
