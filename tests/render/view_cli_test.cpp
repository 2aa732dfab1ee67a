// `blendedpc view` and `blendedpc render --turntable` end to end (skip when the
// CLI is not built).
#include <gtest/gtest.h>

#include <fstream>

#include "blendedpc/core/fileutil.hpp"
#include "blendedpc/io/ply.hpp"
#include "blendedpc/render/png.hpp"
#include "testing/testing.hpp"

namespace fs = std::filesystem;
using bpc::testing::run_command;

namespace {

bpc::io::PointCloud ring(int n, float r) {
  bpc::io::PointCloud pc;
  pc.coords.resize(n, 3);
  for (int i = 0; i < n; ++i) pc.coords.row(i) << r * std::cos(0.3f * i), 0.002f * i, r * std::sin(0.5f * i);
  return pc;
}

void write_edit_folder(const fs::path& d) {
  fs::create_directories(d);
  bpc::io::PointCloud in = ring(64, 0.3f), masked = in;
  masked.labels.assign(64, 0);
  for (int i = 0; i < 16; ++i) masked.labels[size_t(i)] = 1;
  bpc::io::write_ply(d / "input_64.ply", in);
  bpc::io::write_ply(d / "masked.ply", masked);
  bpc::io::write_ply(d / "output.ply", ring(64, 0.35f));
  bpc::write_text_atomically(d / "metadata.json", R"({"prompt": "wider", "category": "chair", "part": "seat", "t_r": 20})");
}

fs::path fake_three(const fs::path& dir) {
  fs::create_directories(dir / "examples/js/controls");
  bpc::write_text_atomically(dir / "three.min.js", "var STANDIN_THREE = 1;\n");
  bpc::write_text_atomically(dir / "examples/js/controls/OrbitControls.js", "var STANDIN_ORBIT = 1;\n");
  return dir;
}

}  // namespace

TEST(ViewCli, WritesOnePageForAFolderAndAGridForAParent) {
  const fs::path bin = bpc::testing::blendedpc_bin();
  if (!fs::exists(bin)) GTEST_SKIP() << "CLI not built: " << bin;
  bpc::testing::ScratchDir dir("view_cli");
  write_edit_folder(dir / "run" / "a-wider");
  write_edit_folder(dir / "run" / "b-narrower");
  const std::string env = "BLENDEDPC_THREE_JS_DIR=" + fake_three(dir / "three").string() + " ";
  std::string out;
  ASSERT_EQ(run_command(env + bin.string() + " view " + (dir / "run").string() + " --out " + (dir / "grid.html").string(), &out), 0) << out;
  EXPECT_NE(out.find("2 edits"), std::string::npos) << out;
  const std::string page = bpc::read_file_text(dir / "grid.html");
  EXPECT_NE(page.find("STANDIN_THREE"), std::string::npos);
  EXPECT_NE(page.find("\"name\":\"a-wider\""), std::string::npos);
  EXPECT_NE(page.find("\"name\":\"b-narrower\""), std::string::npos);
  ASSERT_EQ(run_command(env + bin.string() + " view " + (dir / "run" / "a-wider").string() + " --out " +
                            (dir / "one.html").string(), &out), 0) << out;
  EXPECT_EQ(bpc::read_file_text(dir / "one.html").find("b-narrower"), std::string::npos);
}

TEST(ViewCli, MissingThreeJsOrNoEditIsExitTwoWithNoFile) {
  const fs::path bin = bpc::testing::blendedpc_bin();
  if (!fs::exists(bin)) GTEST_SKIP() << "CLI not built: " << bin;
  bpc::testing::ScratchDir dir("view_cli_bad");
  write_edit_folder(dir / "e");
  std::string out;
  EXPECT_EQ(run_command("BLENDEDPC_THREE_JS_DIR=/nonexistent " + bin.string() + " view " + (dir / "e").string() +
                            " --out " + (dir / "x.html").string(), &out), 2) << out;
  EXPECT_NE(out.find("blendedpc: error: /nonexistent/three.min.js"), std::string::npos) << out;
  EXPECT_NE(out.find("apt-get install libjs-three"), std::string::npos) << out;
  const std::string env = "BLENDEDPC_THREE_JS_DIR=" + fake_three(dir / "three").string() + " ";
  fs::create_directories(dir / "empty");
  EXPECT_EQ(run_command(env + bin.string() + " view " + (dir / "empty").string() + " --out " + (dir / "x.html").string(), &out), 2) << out;
  EXPECT_NE(out.find("output.ply"), std::string::npos) << out;
  EXPECT_EQ(run_command(env + bin.string() + " view " + (dir / "e").string() + " --out " + (dir / "x.png").string(), &out), 2) << out;
  EXPECT_FALSE(fs::exists(dir / "x.html"));
}

TEST(RenderCli, TurntableWritesAnAnimatedPngOfNFrames) {
  const fs::path bin = bpc::testing::blendedpc_bin();
  if (!fs::exists(bin)) GTEST_SKIP() << "CLI not built: " << bin;
  bpc::testing::ScratchDir dir("render_cli_turntable");
  bpc::io::write_ply(dir / "a.ply", ring(200, 0.3f));
  bpc::io::write_ply(dir / "b.ply", ring(200, 0.2f));
  std::string out;
  const std::string png = (dir / "turn.png").string();
  ASSERT_EQ(run_command(bin.string() + " render --in " + (dir / "a.ply").string() + " --in " + (dir / "b.ply").string() +
                            " --out " + png + " --size 48 --supersample 1 --turntable 6 --frame-ms 50",
                        &out),
            0)
      << out;
  const std::string bytes = bpc::read_file_text(png);
  const size_t at = bytes.find("acTL");
  ASSERT_NE(at, std::string::npos);
  const auto u8 = [&](size_t i) { return uint32_t(uint8_t(bytes[i])); };
  EXPECT_EQ(u8(at + 4) << 24 | u8(at + 5) << 16 | u8(at + 6) << 8 | u8(at + 7), 6u);  // num_frames
  size_t fctl = 0;
  for (size_t i = bytes.find("fcTL"); i != std::string::npos; i = bytes.find("fcTL", i + 4)) ++fctl;
  EXPECT_EQ(fctl, 6u);
  const auto first = bpc::render::read_png(png);  // frame 0, as a plain PNG reader sees it
  EXPECT_EQ(first.width, 8 + 2 * (48 + 8));
  EXPECT_EQ(first.height, 8 + 48 + 8);
  EXPECT_EQ(run_command(bin.string() + " render --in " + (dir / "a.ply").string() + " --out " + png + " --turntable 1", &out), 2)
      << out;
}
