// `blendedpc generate` through the real CLI on tiny generated weights (label
// tiny): the files it writes, that its output is a valid `edit --in`, `--mesh`,
// and bad options (exit 2, nothing written).
#include <nlohmann/json.hpp>

#include "blendedpc/core/fileutil.hpp"
#include "blendedpc/io/ply.hpp"
#include "cli_helpers.hpp"
#include "testing/testing.hpp"

namespace fs = std::filesystem;
using namespace bpc::testing::cli;

namespace {

std::string gen_cmd(const fs::path& out, const std::string& extra) {
  return bin() + " generate --quiet --prompt 'a red chair' --models " + tiny_models().string() + " --out " +
         out.string() + " --steps 3 --upsample-steps 2 " + extra;
}

}  // namespace

TEST(GenerateCli, WritesCloudsMetadataAndAnEditableOutput) {
  bpc::testing::ScratchDir dir("generate_cli");
  std::string out;
  ASSERT_EQ(run_command(gen_cmd(dir / "g", "--seed 5 --mesh --mesh-grid 12"), &out), 0) << out;
  auto meta = nlohmann::json::parse(bpc::read_file_text(dir / "g" / "metadata.json"));
  const int base_points = meta["base_points"].get<int>(), points = meta["points"].get<int>();
  auto pc = bpc::io::read_ply(dir / "g" / "output.ply");
  EXPECT_EQ(pc.size(), points);
  EXPECT_TRUE(pc.has_rgb());
  auto low = bpc::io::read_ply(dir / "g" / ("output_" + std::to_string(base_points) + ".ply"));
  EXPECT_EQ(low.size(), base_points);
  EXPECT_GT(points, base_points);
  // the base stage's points are the first rows of the output
  EXPECT_TRUE(pc.coords.topRows(base_points).isApprox(low.coords));
  EXPECT_EQ(meta["denoiser_calls"]["base"].get<int>(), 2 * 3 - 1);
  EXPECT_EQ(meta["denoiser_calls"]["upsampler"].get<int>(), 2 * 2 - 1);
  EXPECT_TRUE(fs::exists(dir / "g" / "mesh.ply"));
  // same seed, same cloud; another seed, another cloud
  ASSERT_EQ(run_command(gen_cmd(dir / "g2", "--seed 5"), &out), 0) << out;
  EXPECT_TRUE(bpc::io::read_ply(dir / "g2" / "output.ply").coords.isApprox(pc.coords));
  ASSERT_EQ(run_command(gen_cmd(dir / "g3", "--seed 6"), &out), 0) << out;
  EXPECT_FALSE(bpc::io::read_ply(dir / "g3" / "output.ply").coords.isApprox(pc.coords));
  // output.ply is a valid edit input (Y up, read with the edit's defaults)
  ASSERT_EQ(run_command(bin() + " edit --quiet --in " + (dir / "g" / "output.ply").string() +
                            " --category chair --prompt 'shorter legs' --part leg --steps 3 --t-r 1 --no-upsample"
                            " --models " + tiny_models().string() + " --out " + (dir / "e").string(),
                        &out),
            0)
      << out;
  EXPECT_TRUE(fs::exists(dir / "e" / "output.ply"));
}

TEST(GenerateCli, BadOptionsExitTwoWithoutOutput) {
  bpc::testing::ScratchDir dir("generate_cli_bad");
  std::string out;
  EXPECT_EQ(run_command(bin() + " generate --quiet --prompt '' --models " + tiny_models().string() + " --out " +
                            (dir / "a").string(), &out), 2) << out;
  EXPECT_NE(out.find("--prompt"), std::string::npos) << out;
  EXPECT_EQ(run_command(gen_cmd(dir / "b", "--steps 0"), &out), 2) << out;
  EXPECT_EQ(run_command(bin() + " generate --quiet --prompt x --models " + (dir / "none").string() + " --out " +
                            (dir / "c").string(), &out), 2) << out;
  EXPECT_NE(out.find("pointe-base40m-textvec.safetensors"), std::string::npos) << out;
  for (const char* d : {"a", "b", "c"}) EXPECT_FALSE(fs::exists(dir / d)) << d;
}
