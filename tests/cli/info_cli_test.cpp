// `blendedpc info` through the real executable.
#include <nlohmann/json.hpp>

#include "blendedpc/core/fileutil.hpp"
#include "cli_helpers.hpp"
#include "testing/testing.hpp"

namespace fs = std::filesystem;
using namespace bpc::testing::cli;

// Tensor and parameter counts agree with the fixture's own description.
TEST(InfoCli, CountsMatchFixtureDescription) {
  fs::path root = bpc::testing::fixtures_dir();
  BPC_REQUIRE_DIR(root);
  int checked = 0;
  for (const char* sub : {"denoiser", "upsampler", "clip_text", "pointnet_seg"}) {
    fs::path dir = root / sub;
    if (!fs::exists(dir / "model.safetensors")) continue;
    auto desc = nlohmann::json::parse(bpc::read_file_text(dir / "fixture.json"));
    const auto& tensors = desc["files"]["model.safetensors"]["tensors"];
    int64_t params = 0;
    for (auto& t : tensors) {
      int64_t n = 1;
      for (auto d : t["shape"]) n *= d.get<int64_t>();
      params += n;
    }
    std::string out;
    ASSERT_EQ(run_command(bin() + " info --json " + (dir / "model.safetensors").string(), &out), 0) << out;
    auto j = nlohmann::json::parse(out);
    EXPECT_EQ(j["tensors"].get<size_t>(), tensors.size()) << sub;
    EXPECT_EQ(j["parameters"].get<int64_t>(), params) << sub;
    std::printf("%s: %zu tensors, %lld parameters\n", sub, tensors.size(), (long long)params);
    ++checked;
  }
  EXPECT_GT(checked, 0);
}

TEST(InfoCli, CorruptOrForeignFileExitsTwoWithMessage) {
  bpc::testing::ScratchDir dir("info");
  bpc::write_text_atomically(dir / "x.safetensors", "this is not a weight file at all");
  std::string out;
  EXPECT_EQ(run_command(bin() + " info " + (dir / "x.safetensors").string(), &out), 2);
  EXPECT_NE(out.find("blendedpc: error: "), std::string::npos) << out;
  EXPECT_NE(out.find("x.safetensors"), std::string::npos) << out;
  EXPECT_EQ(run_command(bin() + " info " + (dir / "missing.safetensors").string(), &out), 2);
  EXPECT_NE(out.find("cannot open"), std::string::npos) << out;
}

TEST(Cli, VersionHelpAndUsageErrors) {
  std::string out;
  EXPECT_EQ(run_command(bin() + " --version", &out), 0);
  EXPECT_NE(out.find("blendedpc "), std::string::npos);
  for (const char* sub : {"edit", "segment", "metrics", "eval", "render", "info", "bench"}) {
    EXPECT_EQ(run_command(bin() + " " + sub + " --help", &out), 0) << sub;
    EXPECT_NE(out.find("--threads"), std::string::npos) << sub << ": " << out;
  }
  EXPECT_EQ(run_command(bin() + " frobnicate", &out), 2);
  EXPECT_EQ(run_command(bin(), &out), 2);
  EXPECT_EQ(run_command(bin() + " info --no-such-flag x", &out), 2);
}
