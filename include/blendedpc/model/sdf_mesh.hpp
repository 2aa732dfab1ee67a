#pragma once
// Point cloud -> mesh with Point-E's SDF model, as upstream's
// point_e/util/pc_to_mesh.py marching_cubes_mesh:
//   1. the cloud (Point-E frame) is encoded once;
//   2. the SDF is evaluated on a G^3 grid spanning [-side/2, side/2]^3, volume
//      index x*G^2 + y*G + z, in batches of queries;
//   3. a grid of one sign only is centred on its mean;
//   4. marching cubes at level 0 (skimage, Lewiner), faces re-wound to the
//      right-hand rule (normals towards decreasing SDF, i.e. outwards);
//   5. vertices shifted by -side/2; each vertex takes the colour of its
//      nearest cloud point.
#include <span>
#include <vector>

#include "blendedpc/core/progress.hpp"
#include "blendedpc/geometry/mesh.hpp"
#include "blendedpc/model/sdf.hpp"

namespace bpc::model {

struct SdfGridOptions {
  int grid_size = 128;       // G (>= 2)
  double side_length = 1.02; // the cube's side, centred at the origin
  int batch_size = 4096;     // queries per model call (any size gives the same values)
  ProgressCallback progress; // "sdf grid", step = batches done
};

// Query coordinates [3, count] of flat grid indices [start, start + count),
// with upstream's float32 arithmetic: float32(i) * float32(voxel) + float32(min).
std::vector<float> sdf_grid_coords(int grid_size, double side_length, size_t start, size_t count);

// The G^3 SDF volume (index x*G^2 + y*G + z).
std::vector<float> sdf_grid(SdfModel& model, const SdfEncoded& cloud, const SdfGridOptions& options);

// Upstream's fallback: if every value is < 0 or every value is > 0, subtracts
// the float32 mean and returns true.
bool centre_one_signed(std::vector<float>& volume);

// The mesh of a grid volume (steps 3-5); rgb [N, 3] of the cloud points
// (xyz [3, N] channel-first) or empty for no colours.
geometry::Mesh mesh_from_grid(std::vector<float> volume, int grid_size, double side_length,
                              std::span<const float> cloud_xyz, std::span<const float> cloud_rgb);

// The whole call: cloud xyz [3, N] channel-first in the SDF model's frame,
// colours [N, 3] in 0..1 (or empty).
geometry::Mesh mesh_from_cloud(SdfModel& model, std::span<const float> cloud_xyz,
                               std::span<const float> cloud_rgb, const SdfGridOptions& options);

}  // namespace bpc::model
