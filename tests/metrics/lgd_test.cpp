// Unit tests: l-GD ignore rules (a)(b)(c), the "with parts" aliasing, averaging,
// and the paper's outside-the-part Chamfer.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

#include "blendedpc/metrics/chamfer.hpp"
#include "blendedpc/metrics/lgd.hpp"
#include "blendedpc/model/pointnet.hpp"
#include "blendedpc/segment/segment.hpp"
#include "blendedpc/synth/pointnet.hpp"
#include "metrics_test_util.hpp"
#include "testing/testing.hpp"

namespace {

using namespace bpc::metrics;
using bpc::io::Coords;
using bpc::metrics::test::uniform_cloud;

// chair labels by height: leg 2 below, seat 1, back 0 above
std::vector<int> height_labels(const Coords& c, bool with_legs = true) {
  std::vector<int> l(c.rows());
  for (int i = 0; i < c.rows(); ++i) l[i] = c(i, 1) < -0.1f ? (with_legs ? 2 : 1) : c(i, 1) < 0.05f ? 1 : 0;
  return l;
}

LgdPair pair(uint32_t seed, const std::string& sentence, bool legs_a = true, bool legs_b = true) {
  LgdPair p;
  p.a = uniform_cloud(200, seed);
  p.b = uniform_cloud(220, seed + 1);
  p.parts_a = height_labels(p.a, legs_a);
  p.parts_b = height_labels(p.b, legs_b);
  p.sentence = sentence;
  return p;
}

TEST(ChangeIt3dLgd, IgnoreRulesAndActiveRows) {
  std::vector<LgdPair> rows;
  rows.push_back(pair(1, "it has thin -er legs"));               // (a): chair list has no "legs"
  rows.push_back(pair(3, "the leg is short -er"));               // active
  rows.push_back(pair(5, "the back , seat and leg are thin"));  // (b): everything referred
  rows.push_back(pair(7, "its arm is wide -er"));                // (c): no arm anywhere
  rows.push_back(pair(9, "the leg is long -er", true, false));   // legs only in a: active, ignored with parts
  auto r = changeit3d_lgd_class("chair", rows);
  EXPECT_TRUE(r.rows[0].no_part_referred && r.rows[0].ignored);
  EXPECT_FALSE(r.rows[1].ignored);
  EXPECT_TRUE(r.rows[2].all_points_in_parts && r.rows[2].ignored);
  EXPECT_TRUE(r.rows[3].not_predicted_at_all && r.rows[3].ignored);
  EXPECT_FALSE(r.rows[4].ignored);
  EXPECT_TRUE(r.rows[4].not_predicted_in_one && r.rows[4].ignored_with_parts);
  EXPECT_EQ(r.active, 2);
  EXPECT_EQ(r.active_with_parts, 1);
  // l-GD = mean of the active rows' masked Chamfer = Chamfer outside the leg
  double expect = 0;
  for (int k : {1, 4}) {
    auto o = chamfer_outside_parts(rows[k].a, rows[k].parts_a, rows[k].b, rows[k].parts_b, {2});
    expect += o.chamfer / 2;
  }
  EXPECT_NEAR(r.lgd, expect, 1e-6 * expect);
  EXPECT_EQ(r.lgd_score, round_score(r.lgd));
}

TEST(ChangeIt3dLgd, ClassScoresAreWeightedByActiveRows) {
  LgdClassResult a, b, none;
  a.active = 3;
  a.lgd_score = 1.0;
  b.active = 1;
  b.lgd_score = 2.0;
  none.active = 0;
  none.lgd_score = std::numeric_limits<double>::quiet_NaN();
  auto avg = changeit3d_lgd_average({a, b, none});
  EXPECT_EQ(avg.without_parts, 1.25);
  EXPECT_EQ(avg.active, 4);
}

TEST(ChangeIt3dLgd, PartPredictorInputSwapsToXzyAndFitsTheUnitSphere) {
  Coords c(2, 3);
  c << 1, 2, 3, -1, 0, 1;
  auto in = changeit3d_part_predictor_input(c);
  // swapped (x, z, y): (1,3,2), (-1,1,0); bbox centre (0,2,1) -> (1,1,1), (-1,-1,-1); / sqrt(3)
  EXPECT_NEAR(in(0, 0), 1 / std::sqrt(3.0f), 1e-6);
  EXPECT_NEAR(in(1, 2), -1 / std::sqrt(3.0f), 1e-6);
}

TEST(PaperLgd, ChamferOutsideThePartByHand) {
  Coords a(3, 3), b(3, 3);
  a << 0, 0, 0, 1, 0, 0, 9, 9, 9;
  b << 0, 0, 0, 1, 0, 1, -9, 9, 9;
  // part label 1 is the third point of each; it is left out
  auto o = chamfer_outside_parts(a, {0, 0, 1}, b, {0, 0, 1}, {1});
  EXPECT_EQ(o.kept_a, 2);
  EXPECT_EQ(o.kept_b, 2);
  EXPECT_NEAR(o.chamfer, (0 + 1 + 0 + 1) / 4.0, 1e-7);
  auto none = chamfer_outside_parts(a, {1, 1, 1}, b, {0, 0, 1}, {1});
  EXPECT_TRUE(std::isnan(none.chamfer));
}

TEST(PaperLgd, SegmentsBothCloudsAndIsZeroForAnUnchangedShape) {
  auto w = bpc::synth::tiny_pointnet_seg_weights(4, 3, "chair");
  bpc::testing::ScratchDir dir("metrics_lgd");
  w.write(dir / "seg.safetensors");
  auto seg = bpc::segment::load_pointnet(dir / "seg.safetensors");
  Coords c = uniform_cloud(512, 11);
  auto r = paper_lgd(seg, "chair", {2}, c, c);
  EXPECT_EQ(r.labels_source, r.labels_edited);
  EXPECT_EQ(r.labels_source.size(), 512u);
  if (r.outside.kept_a > 0) {
    EXPECT_EQ(r.outside.chamfer, 0.0);
  }
}

}  // namespace
