// Unit tests: numpy's legacy RandomState draws, ChangeIt3D Chamfer semantics
// (squared distances, first index on ties, union mean), the masked trick, FPS prep.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "blendedpc/core/error.hpp"
#include "blendedpc/metrics/chamfer.hpp"
#include "blendedpc/metrics/sampling.hpp"
#include "metrics_test_util.hpp"

namespace {

using namespace bpc::metrics;
using bpc::io::Coords;
using bpc::metrics::test::uniform_cloud;

// Values printed by numpy 1.24 (/usr/bin/python3): np.random.seed(2022); ...
TEST(NumpyRandomState, ChoiceWithoutReplacementEqualsNumpy) {
  EXPECT_EQ(uniform_subsample_indices(16384, 5), (std::vector<int64_t>{13951, 2287, 3787, 10852, 11605}));
}
TEST(NumpyRandomState, ChoiceWithReplacementIsRandintEqualsNumpy) {
  NumpyRandomState rs(2022);
  EXPECT_EQ(rs.choice(100, 5, true), (std::vector<int64_t>{92, 45, 49, 55, 88}));
  // uniform_subsample switches to replacement when asking for more points than there are
  EXPECT_EQ(uniform_subsample_indices(100, 5).size(), 5u);
  EXPECT_EQ(uniform_subsample_indices(3, 5).size(), 5u);
}
TEST(NumpyRandomState, PermutationEqualsNumpy) {
  NumpyRandomState rs(2022);
  EXPECT_EQ(rs.permutation(10), (std::vector<int64_t>{4, 7, 3, 5, 2, 6, 9, 8, 1, 0}));
}
TEST(NumpyRandomState, RejectsSampleLargerThanPopulationWithoutReplacement) {
  NumpyRandomState rs(1);
  EXPECT_THROW(rs.choice(3, 5, false), bpc::InputError);
}

TEST(Chamfer, SquaredDistancesAndUnionMeanByHand) {
  Coords a(2, 3), b(1, 3);
  a << 0, 0, 0, 3, 0, 0;
  b << 1, 0, 0;
  auto r = chamfer(a, b);
  EXPECT_EQ(r.a_to_b.dist, (std::vector<float>{1.0f, 4.0f}));  // squared, no sqrt
  EXPECT_EQ(r.b_to_a.dist, (std::vector<float>{1.0f}));
  EXPECT_EQ(r.b_to_a.idx, (std::vector<int32_t>{0}));
  // (2 * 2.5 + 1 * 1) / 3 = 2, not 2.5 + 1
  EXPECT_FLOAT_EQ(r.chamfer, 2.0f);
  EXPECT_DOUBLE_EQ(r.sum_of_means(), 3.5);
}

TEST(Chamfer, TiesTakeTheFirstIndex) {
  Coords a(1, 3), b(20, 3);
  a << 0, 0, 0;
  for (int j = 0; j < 20; ++j) b.row(j) << 5, 0, 0;  // far, all equal
  b.row(11) << 0, 1, 0;
  b.row(13) << 0, -1, 0;
  b.row(17) << 1, 0, 0;
  EXPECT_EQ(nearest_squared(a, b).idx[0], 11);
  b.row(3) << 0, 0, 1;
  EXPECT_EQ(nearest_squared(a, b).idx[0], 3);
}

TEST(Chamfer, VectorisedSearchEqualsTheBruteForceDefinition) {
  for (int n : {1, 7, 9, 100, 333}) {
    Coords a = uniform_cloud(n, 3 + n), b = uniform_cloud(n + 5, 7 + n);
    // quantise to force exact ties
    for (int i = 0; i < a.size(); ++i) a.data()[i] = std::round(a.data()[i] * 20) / 20;
    for (int i = 0; i < b.size(); ++i) b.data()[i] = std::round(b.data()[i] * 20) / 20;
    auto nn = nearest_squared(a, b);
    for (int i = 0; i < n; ++i) {
      float best = 0;
      int bi = -1;
      for (int j = 0; j < b.rows(); ++j) {
        volatile float dx = b(j, 0) - a(i, 0), dy = b(j, 1) - a(i, 1), dz = b(j, 2) - a(i, 2);
        volatile float xx = dx * dx, yy = dy * dy, zz = dz * dz;
        volatile float s = xx + yy;
        float d = s + zz;
        if (bi < 0 || d < best) {
          best = d;
          bi = j;
        }
      }
      ASSERT_EQ(nn.dist[i], best) << "n " << n << " i " << i;
      ASSERT_EQ(nn.idx[i], bi) << "n " << n << " i " << i;
    }
  }
}

TEST(Chamfer, IdenticalCloudsGiveZeroAndOrderDoesNotMatter) {
  Coords a = uniform_cloud(300, 1);
  EXPECT_EQ(chamfer_distance(a, a), 0.0f);
  Coords b = uniform_cloud(250, 2);
  EXPECT_FLOAT_EQ(chamfer_distance(a, b), chamfer_distance(b, a));
}

TEST(MaskedChamfer, EqualsTheChamferOfTheWhitePointsAlone) {
  Coords a = uniform_cloud(400, 5), b = uniform_cloud(380, 6);
  std::vector<uint8_t> ma(400), mb(380);
  std::vector<int> ia, ib;
  for (int i = 0; i < 400; ++i) if ((ma[i] = a(i, 1) > -0.1f)) ia.push_back(i);
  for (int i = 0; i < 380; ++i) if ((mb[i] = b(i, 1) > -0.15f)) ib.push_back(i);
  double masked = masked_chamfer(a, b, ma, mb);
  double plain = chamfer_distance(gather_rows(a, ia), gather_rows(b, ib));
  EXPECT_NEAR(masked, plain, 1e-6 * plain);
  std::vector<uint8_t> all_a(400, 1), all_b(380, 1);
  EXPECT_NEAR(masked_chamfer(a, b, all_a, all_b), chamfer_distance(a, b), 1e-6 * chamfer_distance(a, b));
  EXPECT_THROW(masked_chamfer(a, b, mb, ma), bpc::InputError);
}

TEST(GdScore, MeanAndThreeDecimalRounding) {
  EXPECT_NEAR(gd_mean({1e-3f, 3e-3f}), 2e-3, 1e-10);
  EXPECT_EQ(round_score(0.0085847666), 8.585);
  EXPECT_EQ(round_score(0.00042105), 0.421);
}

TEST(FpsDownsample, KeepsSmallCloudsAndReducesLargeOnes) {
  Coords a = uniform_cloud(3000, 9);
  EXPECT_EQ(fps_downsample(a, 2048).rows(), 2048);
  Coords s = uniform_cloud(100, 9);
  EXPECT_EQ(fps_downsample(s, 2048), s);
  auto idx = fps_downsample_indices(a, 2048, 0);
  std::sort(idx.begin(), idx.end());
  EXPECT_EQ(std::unique(idx.begin(), idx.end()), idx.end());  // distinct points
}

}  // namespace
