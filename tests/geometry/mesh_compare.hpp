#pragma once
// Comparing a mesh with a reference up to vertex renumbering.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

namespace bpc::geometry::test {

struct MeshDiff {
  size_t unmatched_ours = 0, unmatched_ref = 0;  // vertices with no partner within tol
  size_t face_mismatches = 0;                    // faces (in order) whose corners differ
  double max_vertex_dist = 0;
};

// Nearest reference vertex of every vertex (brute force: fixture meshes are small).
inline std::vector<int64_t> nearest(const std::vector<float>& a, const std::vector<float>& b, double tol,
                                    size_t& unmatched, double& max_dist) {
  const size_t na = a.size() / 3, nb = b.size() / 3;
  std::vector<int64_t> out(na, -1);
  for (size_t i = 0; i < na; ++i) {
    double best = INFINITY;
    size_t arg = 0;
    for (size_t j = 0; j < nb; ++j) {
      double d = 0;
      for (int c = 0; c < 3; ++c) d = std::max(d, std::fabs(double(a[i * 3 + c]) - double(b[j * 3 + c])));
      if (d < best) best = d, arg = j;
    }
    if (best <= tol) out[i] = int64_t(arg);
    else ++unmatched;
    max_dist = std::max(max_dist, best);
  }
  return out;
}

// faces: ours int32, reference int64 (as stored).
inline MeshDiff compare_meshes(const std::vector<float>& verts, const std::vector<int32_t>& faces,
                               const std::vector<float>& ref_verts, const std::vector<int64_t>& ref_faces,
                               double tol) {
  MeshDiff d;
  nearest(verts, ref_verts, tol, d.unmatched_ours, d.max_vertex_dist);
  double dummy = 0;
  nearest(ref_verts, verts, tol, d.unmatched_ref, dummy);
  // Face f matches when its three corners sit where the reference face's do, in
  // order (coincident vertices, e.g. before degenerate-face removal, are interchangeable).
  const size_t nf = std::min(faces.size(), ref_faces.size()) / 3;
  for (size_t f = 0; f < nf; ++f)
    for (int j = 0; j < 3; ++j) {
      const float* a = &verts[size_t(faces[f * 3 + j]) * 3];
      const float* b = &ref_verts[size_t(ref_faces[f * 3 + j]) * 3];
      double dist = 0;
      for (int c = 0; c < 3; ++c) dist = std::max(dist, std::fabs(double(a[c]) - double(b[c])));
      if (dist > tol) {
        ++d.face_mismatches;
        break;
      }
    }
  return d;
}

}  // namespace bpc::geometry::test
