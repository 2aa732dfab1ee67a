// The k-d tree of geometry/kdtree.hpp against a brute-force nearest-point search.
#include "blendedpc/geometry/kdtree.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "blendedpc/geometry/coords.hpp"
#include "geometry/geometry_test_util.hpp"

using bpc::geometry::test::random_points;

namespace {

using Points = bpc::geometry::Coords;

TEST(KdTree, NearestMatchesBruteForceIncludingDuplicatesAndTies) {
  Points pts = random_points(5000, 7);
  for (int i = 0; i < 200; ++i) pts.row(4000 + i) = pts.row(i);  // duplicates: lowest index wins
  bpc::geometry::KdTree3 tree(pts);
  Points q = random_points(2000, 8, 0.35f);
  for (int i = 0; i < 100; ++i) q.row(i) = pts.row(4000 + i);
  for (int i = 0; i < q.rows(); ++i) {
    int best = -1;
    float bd = INFINITY;
    for (int j = 0; j < pts.rows(); ++j) {
      float dx = pts(j, 0) - q(i, 0), dy = pts(j, 1) - q(i, 1), dz = pts(j, 2) - q(i, 2);
      float d = dx * dx + dy * dy + dz * dz;
      if (d < bd) bd = d, best = j;
    }
    float d2;
    ASSERT_EQ(tree.nearest(q.row(i).transpose(), &d2), best) << "query " << i;
    EXPECT_FLOAT_EQ(d2, bd);  // within 4 ulp: a -march=native build may contract either sum into FMAs
  }
  Points one(1, 3);
  one << 1, 2, 3;
  EXPECT_EQ(bpc::geometry::KdTree3(one).nearest(Eigen::Vector3f(9, 9, 9)), 0);
}

}  // namespace
