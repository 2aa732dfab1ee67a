// `blendedpc render` end to end (skips when the CLI is not built).
#include <gtest/gtest.h>

#include <cmath>

#include "blendedpc/io/ply.hpp"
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

TEST(RenderCli, SameFrameKeepsTheSizeDifferenceThatPerCloudFitRemoves) {
  const fs::path bin = bpc::testing::blendedpc_bin();
  if (!fs::exists(bin)) GTEST_SKIP() << "CLI not built: " << bin;
  bpc::testing::ScratchDir dir("render_cli_same_frame");
  // A cloud and the same cloud at half the size about its box centre.
  bpc::io::PointCloud big, small;
  big.coords.resize(200, 3);
  for (int i = 0; i < 200; ++i) big.coords.row(i) << std::cos(0.1f * i), 0.01f * i - 1.f, std::sin(0.1f * i);
  small.coords = big.coords * 0.5f;  // box centre (0, 0, 0) for both
  bpc::io::write_ply(dir / "big.ply", big);
  bpc::io::write_ply(dir / "small.ply", small);
  const std::string base = bin.string() + " render --in " + (dir / "big.ply").string() + " --in " +
                           (dir / "small.ply").string() + " --size 64 --supersample 1 --fit 0.4";
  std::string out;
  auto tiles = [](const bpc::render::Image& im) {  // the two 64x64 views of a 1x2 tiling (gap 8)
    auto red = [&](int x, int y) { return im.rgb[(size_t(y) * im.width + x) * 3]; };
    std::pair<long, long> ink{0, 0};
    for (int y = 8; y < 72; ++y)
      for (int x = 0; x < 64; ++x) {
        ink.first += red(8 + x, y) < 250;
        ink.second += red(80 + x, y) < 250;
      }
    return ink;
  };
  ASSERT_EQ(bpc::testing::run_command(base + " --out " + (dir / "each.png").string(), &out), 0) << out;
  const auto each = tiles(bpc::render::read_png(dir / "each.png"));
  EXPECT_EQ(each.first, each.second);  // each cloud fitted on its own: the same picture twice
  ASSERT_EQ(bpc::testing::run_command(base + " --same-frame --out " + (dir / "same.png").string(), &out), 0) << out;
  const auto same = tiles(bpc::render::read_png(dir / "same.png"));
  EXPECT_EQ(same.first, each.first);      // the first cloud is fitted as before
  EXPECT_LT(same.second, same.first * 3 / 4);  // the second keeps its half size
  EXPECT_EQ(bpc::testing::run_command(bin.string() + " render --in " + (dir / "big.ply").string() +
                                          " --same-frame --out " + (dir / "bad.png").string(),
                                      &out),
            2)
      << out;
}

TEST(RenderCli, NoRgbRendersABlackRgbCloudAsTheColourlessOne) {
  const fs::path bin = bpc::testing::blendedpc_bin();
  if (!fs::exists(bin)) GTEST_SKIP() << "CLI not built: " << bin;
  bpc::testing::ScratchDir dir("render_cli_no_rgb");
  bpc::io::PointCloud plain, black;
  plain.coords.resize(100, 3);
  for (int i = 0; i < 100; ++i) plain.coords.row(i) << 0.3f * std::cos(0.2f * i), 0.004f * i - 0.2f, 0.3f * std::sin(0.2f * i);
  black.coords = plain.coords;
  black.rgb = bpc::io::Colors::Zero(100, 3);  // what a model trained on colourless shapes outputs
  bpc::io::write_ply(dir / "plain.ply", plain);
  bpc::io::write_ply(dir / "black.ply", black);
  auto render = [&](const std::string& in, const std::string& flags, const std::string& name) {
    std::string out;
    EXPECT_EQ(bpc::testing::run_command(bin.string() + " render --in " + (dir / in).string() + " --size 64 " + flags +
                                            " --out " + (dir / name).string(),
                                        &out),
              0)
        << out;
    return bpc::render::read_png(dir / name).rgb;
  };
  const auto colourless = render("plain.ply", "", "plain.png");
  EXPECT_EQ(render("black.ply", "--no-rgb", "black-no-rgb.png"), colourless);
  EXPECT_NE(render("black.ply", "", "black.png"), colourless);  // by default the cloud's own (black) RGB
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
