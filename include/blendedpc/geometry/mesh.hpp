#pragma once
// A triangle mesh: what marching cubes produces and the mesh writers take.
#include <cstddef>
#include <cstdint>
#include <vector>

namespace bpc::geometry {

struct Mesh {
  std::vector<float> verts;    // [V, 3] xyz
  std::vector<int32_t> faces;  // [F, 3] vertex indices
  std::vector<float> normals;  // [V, 3] unit vertex normals, or empty
  std::vector<float> rgb;      // [V, 3] colours in 0..1, or empty
  size_t vertex_count() const { return verts.size() / 3; }
  size_t face_count() const { return faces.size() / 3; }
};

// Edges used by exactly one face (the mesh's open boundary), counting each
// undirected edge once. 0 for a closed surface.
size_t boundary_edge_count(const Mesh& m);

}  // namespace bpc::geometry
