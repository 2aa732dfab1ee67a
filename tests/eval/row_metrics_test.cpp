// eval::RowMetrics, the one metrics path of `blendedpc metrics` and eval rows,
// on hand-made clouds and an empty models folder: the properties of each column
// and the one skip wording.
#include <gtest/gtest.h>

#include <random>

#include "blendedpc/core/error.hpp"
#include "blendedpc/eval/row_metrics.hpp"
#include "testing/testing.hpp"

using namespace bpc;

namespace {

// 3000 points in a box; the edit moves the points with x > 0.3 (the "part") by +1 in x.
struct Pair {
  io::Coords source, edited;
  std::vector<uint8_t> mask;
};
Pair make_pair() {
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> u(-0.5f, 0.5f);
  Pair p;
  p.source.resize(3000, 3);
  for (int i = 0; i < 3000; ++i) p.source.row(i) << u(rng), u(rng), u(rng);
  p.edited = p.source;
  p.mask.assign(3000, 0);
  for (int i = 0; i < 3000; ++i)
    if (p.source(i, 0) > 0.3f) {
      p.mask[size_t(i)] = 1;
      p.edited(i, 0) += 1.0f;
    }
  return p;
}

}  // namespace

TEST(RowMetrics, MaskedLgdIgnoresTheMovedPartAndGdSeesIt) {
  bpc::testing::ScratchDir models("row-metrics-empty");
  const Pair p = make_pair();
  eval::RowMetrics rm(models.path());
  eval::RowMetricInputs in;
  in.category = "chair";
  in.source = &p.source;
  in.edited = &p.edited;
  in.source_mask = &p.mask;
  in.subsample = eval::Subsample::none;
  const auto v = rm.compute(in);
  EXPECT_GT(v.values.at("gd"), 1.0);
  EXPECT_EQ(v.values.at("lgd"), 0.0);  // the kept points are the same points
  EXPECT_EQ(v.lgd_labels, "--mask");
  EXPECT_GT(v.values.at("gd_changeit3d"), 1.0);
  EXPECT_EQ(v.points_source, 3000);
  // With FPS to 2048 each cloud keeps other points (the edit moved some), so l-GD is only the
  // sampling difference of the unmoved region: far below GD.
  in.subsample = eval::Subsample::fps;
  const auto f = rm.compute(in);
  EXPECT_EQ(f.points_source, 2048);
  EXPECT_GT(f.values.at("lgd"), 0.0);
  EXPECT_LT(f.values.at("lgd"), 0.05 * f.values.at("gd")) << f.values.at("gd");
}

TEST(RowMetrics, AbsentModelsAndInputsAreSkippedWithTheirReason) {
  bpc::testing::ScratchDir models("row-metrics-none");
  const Pair p = make_pair();
  eval::RowMetrics rm(models.path());
  eval::RowMetricInputs in;
  in.category = "chair";
  in.sentence = "the leg is thin -er";
  in.descriptive = "a chair with thin legs";
  in.parts = {"leg"};
  in.source = &p.source;
  in.edited = &p.edited;
  auto v = rm.compute(in);
  EXPECT_EQ(v.skipped.at("lgd").rfind("no part segmenter: ", 0), 0u) << v.skipped.at("lgd");
  EXPECT_EQ(v.skipped.at("lgd_changeit3d").rfind("no ChangeIt3D part predictor: ", 0), 0u);
  EXPECT_NE(v.skipped.at("lgd_changeit3d").find("changeit3d-partseg-chair.safetensors"), std::string::npos);
  EXPECT_EQ(v.skipped.at("cd").rfind("no shape classifier: ", 0), 0u);
  EXPECT_EQ(v.skipped.at("fpd"), v.skipped.at("cd"));
  EXPECT_EQ(v.skipped.at("clip_sim").rfind("no CLIP ViT-B/32: ", 0), 0u);
  EXPECT_TRUE(v.values.count("gd") && v.values.count("gd_changeit3d"));
  // No class: every class-based metric says so; a class ChangeIt3D has no predictor for.
  in.category = "";
  v = rm.compute(in);
  for (const char* m : {"lgd", "lgd_changeit3d"}) EXPECT_EQ(v.skipped.at(m).rfind("no shape class (", 0), 0u) << m;
  EXPECT_EQ(v.skipped.at("clip_sim"), "no prompt and class for the CLIP texts");
  in.category = "sofa";
  v = rm.compute(in);
  EXPECT_EQ(v.skipped.at("lgd_changeit3d"), "ChangeIt3D has no part predictor for 'sofa'");
  EXPECT_NE(v.skipped.at("lgd").find("no part segmenter for 'sofa'"), std::string::npos);
}

TEST(RowMetrics, AMaskOfAnotherLengthIsAnInputError) {
  bpc::testing::ScratchDir models("row-metrics-mask");
  const Pair p = make_pair();
  const std::vector<uint8_t> short_mask(10, 1);
  eval::RowMetrics rm(models.path());
  eval::RowMetricInputs in;
  in.source = &p.source;
  in.edited = &p.edited;
  in.source_mask = &short_mask;
  EXPECT_THROW(rm.compute(in), InputError);
}
