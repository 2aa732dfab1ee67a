// `blendedpc render` end to end (skips when the CLI is not built).
#include <gtest/gtest.h>

#include "blendedpc/render/png.hpp"
#include "testing/testing.hpp"

namespace fs = std::filesystem;

namespace {
const char* kChair = "shapetalk/chair/ShapeNet/4c97f421c4ea4396d8ac5d7ad0953104.npz";
}

TEST(RenderCli, WritesPngOfRequestedSizeAndTilesSeveralInputs) {
  const fs::path bin = bpc::testing::blendedpc_bin();
  if (!fs::exists(bin)) GTEST_SKIP() << "CLI not built: " << bin;
  const fs::path chair = bpc::testing::fixtures_dir() / kChair;
  if (!fs::exists(chair)) GTEST_SKIP() << "not present: " << chair;
  bpc::testing::ScratchDir dir("render_cli");
  std::string out;
  const std::string one = (dir / "one.png").string(), two = (dir / "two.png").string();
  ASSERT_EQ(bpc::testing::run_command(bin.string() + " render --in " + chair.string() + " --out " + one + " --size 128", &out), 0) << out;
  auto im = bpc::render::read_png(one);
  EXPECT_EQ(im.width, 128);
  EXPECT_EQ(im.height, 128);
  ASSERT_EQ(bpc::testing::run_command(bin.string() + " render --in " + chair.string() + " --in " + chair.string() +
                                          " --out " + two + " --size 64 --supersample 1",
                                      &out),
            0)
      << out;
  auto tiled = bpc::render::read_png(two);
  EXPECT_EQ(tiled.width, 8 + 2 * (64 + 8));  // tile_images default gap 8
  EXPECT_EQ(tiled.height, 8 + 64 + 8);
}

TEST(RenderCli, BadOptionsExitTwo) {
  const fs::path bin = bpc::testing::blendedpc_bin();
  if (!fs::exists(bin)) GTEST_SKIP() << "CLI not built: " << bin;
  const fs::path chair = bpc::testing::fixtures_dir() / kChair;
  if (!fs::exists(chair)) GTEST_SKIP() << "not present: " << chair;
  bpc::testing::ScratchDir dir("render_cli_bad");
  std::string out;
  const std::string base = bin.string() + " render --in " + chair.string();
  EXPECT_EQ(bpc::testing::run_command(base + " --out " + (dir / "a.png").string() + " --frame sideways", &out), 2) << out;
  EXPECT_EQ(bpc::testing::run_command(base + " --out " + (dir / "a.jpg").string(), &out), 2) << out;
  EXPECT_EQ(bpc::testing::run_command(base + " --out " + (dir / "a.png").string() + " --size 0", &out), 2) << out;
  EXPECT_EQ(bpc::testing::run_command(bin.string() + " render --in " + (dir / "missing.ply").string() + " --out " +
                                          (dir / "a.png").string(),
                                      &out),
            2)
      << out;
  EXPECT_FALSE(fs::exists(dir / "a.png"));
}
