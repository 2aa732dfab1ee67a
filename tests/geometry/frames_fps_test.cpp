// Axis maps, normalisation and farthest-point sampling on hand-computed cases.
#include <algorithm>
#include <cmath>

#include "blendedpc/core/error.hpp"
#include "blendedpc/geometry/fps.hpp"
#include "blendedpc/geometry/frames.hpp"
#include "testing/testing.hpp"

namespace geometry = bpc::geometry;

namespace {
// plain loops: GCC 12 warns (falsely) inside Eigen's AVX-512 reductions here
float max_norm(const geometry::Coords& c) {
  float m = 0;
  for (int64_t i = 0; i < c.rows(); ++i) m = std::max(m, c.row(i).norm());
  return m;
}
float max_abs_diff(const geometry::Coords& a, const geometry::Coords& b) {
  float m = 0;
  for (int64_t i = 0; i < a.size(); ++i) m = std::max(m, std::abs(a.data()[i] - b.data()[i]));
  return m;
}
}  // namespace

TEST(Frames, ShapeTalkToPointEIsMinusZXY) {
  geometry::Coords s(2, 3);
  s << 1, 2, 3, -4, 5, -6;
  const geometry::Coords p = geometry::shapetalk_to_pointe(s);
  geometry::Coords expected(2, 3);
  expected << -3, 1, 2, 6, -4, 5;
  EXPECT_TRUE((p.array() == expected.array()).all());
  // the inverse S = (P_y, P_z, -P_x) gives the input back
  EXPECT_TRUE((geometry::pointe_to_shapetalk(p).array() == s.array()).all());
  // ShapeTalk's up axis (y) becomes Point-E's up axis (z)
  geometry::Coords up(1, 3);
  up << 0, 1, 0;
  EXPECT_EQ(geometry::shapetalk_to_pointe(up)(0, 2), 1.0f);
}

TEST(Frames, UnitSphereNormalizationByMeanAndByBoxCentreMapsBack) {
  geometry::Coords c(4, 3);
  c << 0, 0, 0, 4, 0, 0, 0, 2, 0, 0, 0, 2;  // mean (1, 0.5, 0.5); bbox centre (2, 1, 1)
  const geometry::Normalization m = geometry::unit_sphere_normalization(c, geometry::Centering::Mean);
  EXPECT_TRUE(m.center.isApprox(Eigen::Vector3f(1, 0.5f, 0.5f)));
  const geometry::Coords q = m.apply(c);
  EXPECT_NEAR(max_norm(q), 1.0f, 1e-6);
  // farthest from the mean is (4,0,0): |(3,-0.5,-0.5)| = sqrt(9.5)
  EXPECT_NEAR(m.scale, 1.0 / std::sqrt(9.5), 1e-6);
  EXPECT_LT(max_abs_diff(m.invert(q), c), 1e-6f);
  const geometry::Normalization b = geometry::unit_sphere_normalization(c, geometry::Centering::BoundingBox);
  EXPECT_TRUE(b.center.isApprox(Eigen::Vector3f(2, 1, 1)));
  EXPECT_NEAR(max_norm(b.apply(c)), 1.0f, 1e-6);
  // a single point keeps scale 1 instead of dividing by zero
  EXPECT_EQ(geometry::unit_sphere_normalization(c.topRows(1)).scale, 1.0f);
}

TEST(Fps, TakesTheFarthestPointAndTheFirstIndexOnTies) {
  geometry::Coords c = geometry::Coords::Zero(5, 3);
  c.col(0) << 0, 1, 2, 3, 10;
  // from 0: farthest is 10 (index 4); then 3 (min(9,49)); then 1 and 2 tie at 1 -> index 1
  EXPECT_EQ(geometry::farthest_point_sample(c, 4, 0), (std::vector<int>{0, 4, 3, 1}));
  EXPECT_EQ(geometry::farthest_point_sample(c, 1, 2), (std::vector<int>{2}));
}

TEST(Fps, ReturnsTheIdentityWhenAskedForAtLeastNPoints) {
  geometry::Coords c = geometry::Coords::Random(6, 3);
  EXPECT_EQ(geometry::farthest_point_sample(c, 6, 3), (std::vector<int>{0, 1, 2, 3, 4, 5}));
  EXPECT_EQ(geometry::farthest_point_sample(c, 100, 0).size(), 6u);
}

TEST(Fps, PicksDistinctPointsAndRejectsABadStart) {
  geometry::Coords c = geometry::Coords::Random(300, 3);
  auto idx = geometry::farthest_point_sample(c, 100, 17);
  std::sort(idx.begin(), idx.end());
  EXPECT_EQ(std::unique(idx.begin(), idx.end()), idx.end());
  EXPECT_THROW(geometry::farthest_point_sample(c, 10, 300), bpc::InputError);
  const int64_t s = geometry::fps_start_index(300, 5);
  EXPECT_TRUE(s >= 0 && s < 300);
  EXPECT_EQ(s, geometry::fps_start_index(300, 5));
}
