// `blendedpc segment` and `blendedpc metrics` through the real CLI on tiny
// generated weights (label tiny).
#include <nlohmann/json.hpp>

#include "blendedpc/io/read.hpp"
#include "cli_helpers.hpp"
#include "testing/testing.hpp"

namespace fs = std::filesystem;
using namespace bpc::testing::cli;

namespace {

fs::path shapetalk_chair() {
  // The real ShapeTalk chair shipped with BlendedPC (fixtures/shapetalk).
  return bpc::testing::fixtures_dir() / "shapetalk/chair/ShapeNet/4c97f421c4ea4396d8ac5d7ad0953104.npz";
}
}  // namespace

TEST(SegmentCli, LabelsEveryPointOfARealMeshAndSummarisesParts) {
  fs::path mesh = bpc::testing::realdata_dir() / "sweethome3d/chairs/BlendSwap-CC-0__chair2/chair2.obj";
  if (!fs::exists(mesh)) GTEST_SKIP() << "realdata absent";
  bpc::testing::ScratchDir dir("seg");
  std::string out;
  ASSERT_EQ(run_command(bin() + " segment --in " + mesh.string() + " --category chair --models " +
                            tiny_models().string() + " --out " + (dir / "seg.ply").string(), &out), 0) << out;
  auto pc = bpc::io::read_point_cloud(dir / "seg.ply");
  auto src = bpc::io::read_point_cloud(mesh);
  ASSERT_EQ(pc.size(), src.size());
  ASSERT_EQ(pc.labels.size(), size_t(pc.size()));
  for (auto l : pc.labels) ASSERT_TRUE(l >= 0 && l < 4) << l;
  EXPECT_TRUE(pc.has_rgb());
  for (const char* part : {"back", "seat", "leg", "arm"}) EXPECT_NE(out.find(part), std::string::npos) << out;
  // Bad input: a category without a segmenter, an unknown one.
  EXPECT_EQ(run_command(bin() + " segment --in " + mesh.string() + " --category sofa --models " + tiny_models().string(), &out), 2);
  EXPECT_NE(out.find("sofa"), std::string::npos) << out;
  EXPECT_EQ(run_command(bin() + " segment --in " + mesh.string() + " --category spaceship --models " + tiny_models().string(), &out), 2);
}

TEST(MetricsCli, ReportsEveryMetricAndGdOfACloudWithItselfIsZero) {
  if (!fs::exists(shapetalk_chair())) GTEST_SKIP() << "fixtures absent";
  std::string out;
  const std::string common = " --category chair --prompt 'the leg is short -er' --models " + tiny_models().string() + " --json";
  ASSERT_EQ(run_command(bin() + " metrics --source " + shapetalk_chair().string() + " --edited " +
                            shapetalk_chair().string() + common, &out), 0) << out;
  auto j = nlohmann::json::parse(out);
  EXPECT_EQ(j["gd"]["chamfer"].get<double>(), 0.0);
  EXPECT_EQ(j["lgd"]["x1000"].get<double>(), 0.0);
  EXPECT_NEAR(j["cd"]["score"].get<double>(), 0.0, 1e-12);
  EXPECT_NEAR(j["clip"]["dir"].get<double>(), 1.0, 1e-6) << "identical images: delta I = 0, cos = 0 by convention";
  EXPECT_TRUE(j["clip"].contains("sim"));
  // A real difference: the table against the chair.
  fs::path table = bpc::testing::fixtures_dir() / "shapetalk/table/ShapeNet/a3ecb4d209807312492d9da2668ec34c.npz";
  ASSERT_EQ(run_command(bin() + " metrics --source " + shapetalk_chair().string() + " --edited " + table.string() + common, &out), 0) << out;
  j = nlohmann::json::parse(out);
  EXPECT_GT(j["gd"]["chamfer"].get<double>(), 0.0);
  // Bad input: an edited file that is not a cloud.
  EXPECT_EQ(run_command(bin() + " metrics --source " + shapetalk_chair().string() + " --edited /nonexistent.ply" + common, &out), 2);
}
