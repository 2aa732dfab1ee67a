#pragma once
// Wavefront OBJ meshes, turned into point clouds by area-weighted surface sampling.
// Parsing: `v x y z [r g b]`, `f` with `v`, `v/vt`, `v//vn`, `v/vt/vn` corners, negative
// (relative) indices, polygons fan-triangulated from their first corner, `g`/`o` groups
// (a face belongs to the group most recently opened; faces before any group are in
// group "default"). Faces with fewer than 3 corners are counted but not triangulated.
// Other statements (vt, vn, usemtl, s, mtllib, l, p) are ignored.
// Sampling: triangle i is chosen with probability area_i / total (degenerate triangles
// never), the point is (1 - sqrt(u)) a + sqrt(u)(1 - v) b + sqrt(u) v c with u, v uniform
// in [0,1), all draws from std::mt19937_64(seed) via std::uniform_real_distribution
// (so a seed gives the same cloud on every libstdc++ build).
// labels = group index of the sampled triangle, label_names = the group names;
// rgb = barycentric blend of vertex colours when every vertex has one.
#include <array>
#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "blendedpc/io/point_cloud.hpp"

namespace bpc::io {

struct ObjMesh {
  Coords vertices;                         // V×3
  Colors vertex_rgb;                       // V×3 or 0 rows
  std::vector<std::array<int, 3>> triangles;  // after fan triangulation
  std::vector<int> triangle_group;         // group index per triangle
  std::vector<std::string> group_names;    // in order of first appearance
  int64_t face_count = 0;                  // `f` statements as written
};

ObjMesh parse_obj(std::string_view text, const std::string& subject);
ObjMesh read_obj_mesh(const std::filesystem::path& path);

// Throws InputError(subject) when the mesh has no triangle of non-zero area.
// At most this many points are sampled from a mesh (2^24: 400 MiB of coordinates, labels
// and colours).
constexpr int kMaxObjSamples = 1 << 24;

PointCloud sample_mesh(const ObjMesh& mesh, int num_points, uint64_t seed,
                       const std::string& subject);

PointCloud read_obj(const std::filesystem::path& path, int num_points, uint64_t seed);

}  // namespace bpc::io
