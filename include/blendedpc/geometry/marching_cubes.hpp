#pragma once
// Marching cubes with Lewiner et al.'s topologically consistent case tables
// ("Efficient implementation of Marching Cubes' cases with topological
// guarantees", JGT 2003), reproducing skimage.measure.marching_cubes
// (scikit-image 0.19.3, method 'lewiner') face for face: the same cell
// traversal, ambiguity tests, vertex positions, vertex order, winding,
// vertex normals and degenerate-face removal.
//
// Why our own: Point-E meshes with skimage's Lewiner variant. The Debian
// libraries we looked at implement other variants (VTK's vtkMarchingCubes /
// PCL: classic Lorensen tables without the ambiguity tests; CGAL 5.5 has no
// grid marching cubes), so their triangulations of ambiguous cells, and
// hence the meshes, differ from upstream's.
#include <array>
#include <span>

#include "blendedpc/geometry/mesh.hpp"

namespace bpc::geometry {

struct MarchingCubesOptions {
  double level = 0.0;
  std::array<double, 3> spacing{1.0, 1.0, 1.0};  // per volume axis
  // skimage's gradient_direction: 'descent' (true) lists each triangle's
  // vertices in the reverse of the table order, 'ascent' in table order.
  bool descent = true;
  // false: drop triangles with two bit-identical vertex positions and merge
  // those vertices (skimage's remove_degenerate_faces).
  bool allow_degenerate = false;
};

// volume [n0, n1, n2] row-major (axis 2 fastest), each n >= 2. Returns
// vertices in volume-axis order (x0, x1, x2) times spacing, faces, unit
// vertex normals. Throws InputError for a bad shape or a level outside
// [min, max], Error when no surface is found (skimage's ValueError /
// RuntimeError).
Mesh marching_cubes(std::span<const float> volume, std::array<int, 3> shape, const MarchingCubesOptions& options = {});

}  // namespace bpc::geometry
