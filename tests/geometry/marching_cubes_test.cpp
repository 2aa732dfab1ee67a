// Marching cubes properties that need no fixture: a sphere's mesh is closed
// with outward winding, every vertex lies at the linear-interpolation point
// of a sign-change edge, and bad input is rejected.
#include "blendedpc/geometry/marching_cubes.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "blendedpc/core/error.hpp"

using namespace bpc::geometry;

namespace {
// SDF-like field (negative outside): r - |p - c|, on an n^3 grid.
std::vector<float> ball(int n, double r) {
  std::vector<float> v(size_t(n) * n * n);
  const double c = (n - 1) / 2.0;
  for (int a = 0; a < n; ++a)
    for (int b = 0; b < n; ++b)
      for (int k = 0; k < n; ++k)
        v[(size_t(a) * n + b) * n + k] = float(r - std::sqrt((a - c) * (a - c) + (b - c) * (b - c) + (k - c) * (k - c)));
  return v;
}
}  // namespace

TEST(MarchingCubes, BallInsideTheGridIsClosed) {
  const int n = 12;
  Mesh m = marching_cubes(ball(n, 3.7), {n, n, n});
  ASSERT_GT(m.face_count(), 0u);
  EXPECT_EQ(boundary_edge_count(m), 0u);
  // Euler characteristic of a sphere: V - E + F = 2, with E = 3F/2 on a closed mesh.
  EXPECT_EQ(long(m.vertex_count()) - long(m.face_count()) * 3 / 2 + long(m.face_count()), 2);
  // skimage's descent order: (v1 - v0) x (v2 - v0) points towards increasing values, here
  // inwards (Point-E's column swap then turns it outwards).
  const double c = (n - 1) / 2.0;
  size_t inward = 0;
  for (size_t f = 0; f < m.face_count(); ++f) {
    const float* p[3];
    for (int j = 0; j < 3; ++j) p[j] = &m.verts[size_t(m.faces[f * 3 + j]) * 3];
    double e1[3], e2[3], ctr[3];
    for (int a = 0; a < 3; ++a) {
      e1[a] = p[1][a] - p[0][a];
      e2[a] = p[2][a] - p[0][a];
      ctr[a] = (p[0][a] + p[1][a] + p[2][a]) / 3 - c;
    }
    const double nx = e1[1] * e2[2] - e1[2] * e2[1], ny = e1[2] * e2[0] - e1[0] * e2[2], nz = e1[0] * e2[1] - e1[1] * e2[0];
    inward += nx * ctr[0] + ny * ctr[1] + nz * ctr[2] < 0;
  }
  EXPECT_EQ(inward, m.face_count());
}

TEST(MarchingCubes, VerticesInterpolateSignChangeEdges) {
  const int n = 6;
  auto v = ball(n, 1.9);
  Mesh m = marching_cubes(v, {n, n, n});
  // one vertex per sign-change edge, at |va| / (|va| + |vb|) along it
  size_t edges = 0;
  for (int a = 0; a < n; ++a)
    for (int b = 0; b < n; ++b)
      for (int k = 0; k < n; ++k)
        for (int ax = 0; ax < 3; ++ax) {
          int q[3] = {a, b, k};
          q[ax] += 1;
          if (q[ax] >= n) continue;
          const float va = v[(size_t(a) * n + b) * n + k], vb = v[(size_t(q[0]) * n + q[1]) * n + q[2]];
          if ((va > 0) == (vb > 0)) continue;
          ++edges;
          double p[3] = {double(a), double(b), double(k)};
          p[ax] += std::fabs(va) / (std::fabs(va) + std::fabs(vb));
          bool found = false;
          for (size_t i = 0; i < m.vertex_count() && !found; ++i)
            found = std::fabs(m.verts[i * 3] - p[0]) < 1e-5 && std::fabs(m.verts[i * 3 + 1] - p[1]) < 1e-5 &&
                    std::fabs(m.verts[i * 3 + 2] - p[2]) < 1e-5;
          EXPECT_TRUE(found) << "edge at " << a << "," << b << "," << k << " axis " << ax;
        }
  EXPECT_EQ(edges, m.vertex_count());
}

TEST(MarchingCubes, BadInputIsRejected) {
  EXPECT_THROW(marching_cubes(std::vector<float>(8, 1.f), {2, 2, 2}), bpc::InputError);  // level outside
  EXPECT_THROW(marching_cubes(std::vector<float>(4, 0.f), {1, 2, 2}), bpc::InputError);  // too small
  EXPECT_THROW(marching_cubes(std::vector<float>(7, 0.f), {2, 2, 2}), bpc::InputError);  // wrong count
  std::vector<float> flat(8, 0.f);  // all zero: no corner is positive, no surface
  EXPECT_THROW(marching_cubes(flat, {2, 2, 2}), bpc::Error);
}
