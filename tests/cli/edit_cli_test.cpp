// `blendedpc edit` end to end through the real CLI on tiny generated weights
// (label tiny): a real Sweet Home 3D chair mesh and a chair this test builds.
#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <random>

#include "blendedpc/core/fileutil.hpp"
#include "blendedpc/io/read.hpp"
#include "blendedpc/nn/ops.hpp"
#include "blendedpc/render/png.hpp"
#include "testing/testing.hpp"
#include "cli_helpers.hpp"

namespace fs = std::filesystem;
using bpc::testing::run_command;

using namespace bpc::testing::cli;

namespace {

double bbox_diag(const bpc::io::PointCloud& pc) {
  Eigen::Vector3f lo = pc.coords.colwise().minCoeff(), hi = pc.coords.colwise().maxCoeff();
  return (hi - lo).norm();
}

}  // namespace

TEST(EditCli, GeneratedChairWithLabelsWritesEveryOutput) {
  bpc::testing::ScratchDir dir("edit");
  write_generated_chair(dir / "chair.ply", dir / "labels.txt");
  std::string out;
  int rc = run_command(edit_cmd(dir / "chair.ply", dir / "out", "--part leg --labels " + (dir / "labels.txt").string() +
                                                                   " --steps 16 --t-r 5 --upsample-steps 8"), &out);
  ASSERT_EQ(rc, 0) << out;
  for (const char* f : {"output.ply", "output_1024.ply", "copy.ply", "masked.ply", "input_1024.ply", "metadata.json"})
    EXPECT_TRUE(fs::exists(dir / "out" / f)) << f;
  auto o = bpc::io::read_point_cloud(dir / "out" / "output.ply");
  EXPECT_EQ(o.size(), 4096);
  EXPECT_TRUE(o.has_rgb());
  auto meta = nlohmann::json::parse(bpc::read_file_text(dir / "out" / "metadata.json"));
  EXPECT_EQ(meta["part"], "leg");
  EXPECT_EQ(meta["transition_step"].get<int>(), 16 - 5);
  EXPECT_GT(meta["points_edited"].get<int>(), 0);
  EXPECT_EQ(meta["models"]["inpaint_e"]["sha256"].get<std::string>().size(), 64u);
  // No staging folder is left behind.
  for (auto& e : fs::directory_iterator(dir.path()))
    EXPECT_EQ(e.path().string().find(".partial-"), std::string::npos) << e.path();
}

// --render: the official run's four PNGs plus before_after, at the asked size,
// listed in metadata.json; each shows the cloud (ink on the white background),
// the masked render shows the part in red over the input's points.
TEST(EditCli, RenderWritesThePreviewsAtTheAskedSize) {
  bpc::testing::ScratchDir dir("edit_render");
  write_generated_chair(dir / "chair.ply", dir / "labels.txt");
  std::string out;
  ASSERT_EQ(run_command(edit_cmd(dir / "chair.ply", dir / "out",
                                 "--part leg --labels " + (dir / "labels.txt").string() +
                                     " --steps 6 --t-r 2 --no-upsample --render --render-size 64"),
                        &out),
            0)
      << out;
  auto count = [](const bpc::render::Image& im, auto pred) {
    long n = 0;
    for (size_t k = 0; k < im.rgb.size(); k += 3) n += pred(im.rgb[k], im.rgb[k + 1], im.rgb[k + 2]);
    return n;
  };
  auto ink = [](int r, int g, int b) { return r < 250 || g < 250 || b < 250; };
  auto red = [](int r, int g, int b) { return r > 150 && g < 60 && b < 60; };
  auto meta = nlohmann::json::parse(bpc::read_file_text(dir / "out" / "metadata.json"));
  const auto files = meta["files"].get<std::vector<std::string>>();
  std::map<std::string, bpc::render::Image> im;
  for (const char* f : {"input.png", "copy.png", "masked.png", "output.png"}) {
    im[f] = bpc::render::read_png(dir / "out" / f);
    EXPECT_EQ(im[f].width, 64) << f;
    EXPECT_EQ(im[f].height, 64) << f;
    EXPECT_GT(count(im[f], ink), 100) << f;
    EXPECT_NE(std::find(files.begin(), files.end(), f), files.end()) << f;
  }
  EXPECT_GT(count(im["masked.png"], red), 20);
  EXPECT_GT(count(im["masked.png"], red), count(im["input.png"], red) + 20);
  EXPECT_NE(im["output.png"].rgb, im["input.png"].rgb);
  auto ba = bpc::render::read_png(dir / "out" / "before_after.png");
  EXPECT_EQ(ba.width, 8 + 2 * (64 + 8));
  EXPECT_EQ(ba.height, 8 + 64 + 8);
  EXPECT_NE(run_command(edit_cmd(dir / "chair.ply", dir / "bad", "--part leg --render --render-size 0"), &out), 0);
  EXPECT_FALSE(fs::exists(dir / "bad"));
}

// --profile fast: bf16 products where the CPU has AVX512-BF16 (else fp32), 32
// upsampler steps unless given; explicit flags win; metadata says what ran.
TEST(EditCli, FastProfileSetsItsKnobsAndExplicitFlagsWin) {
  bpc::testing::ScratchDir dir("fast");
  write_generated_chair(dir / "chair.ply", dir / "labels.txt");
  const std::string base = "--part leg --labels " + (dir / "labels.txt").string() + " --steps 6 --t-r 2 --profile fast";
  std::string out;
  ASSERT_EQ(run_command(edit_cmd(dir / "chair.ply", dir / "a", base), &out), 0) << out;
  auto meta = nlohmann::json::parse(bpc::read_file_text(dir / "a" / "metadata.json"));
  EXPECT_EQ(meta["upsample_steps"].get<int>(), 32);
  EXPECT_EQ(meta["steps"].get<int>(), 6);
  // The library's own rule (the kernel path BLENDEDPC_KERNEL leaves in effect, and its CPU
  // features) for whether --precision bf16 runs as bf16 here.
  bpc::nn::set_precision(bpc::nn::Precision::BF16);
  const bool bf16 = bpc::nn::precision() == bpc::nn::Precision::BF16;
  bpc::nn::set_precision(bpc::nn::Precision::F32);
  EXPECT_EQ(meta["precision"], bf16 ? "bf16" : "fp32");
  ASSERT_EQ(run_command(edit_cmd(dir / "chair.ply", dir / "b", base + " --precision fp32 --upsample-steps 4"), &out), 0)
      << out;
  meta = nlohmann::json::parse(bpc::read_file_text(dir / "b" / "metadata.json"));
  EXPECT_EQ(meta["upsample_steps"].get<int>(), 4);
  EXPECT_EQ(meta["precision"], "fp32");
  EXPECT_NE(run_command(edit_cmd(dir / "chair.ply", dir / "c", base + " --profile turbo"), &out), 0);
}

// The real mesh, full default settings (64 + 64 steps), segmentation by the tiny PointNet.
TEST(EditCli, RealChairMeshDefaultsKeptPointsFollowTheCopyAndRunsAreReproducible) {
  if (!fs::exists(sweethome_chair())) GTEST_SKIP() << "realdata absent";
  bpc::testing::ScratchDir dir("edit");
  std::string out;
  int rc = run_command(edit_cmd(sweethome_chair(), dir / "a", "--threads 2 --record-noise " + (dir / "noise.safetensors").string()), &out);
  ASSERT_EQ(rc, 0) << out;
  auto in = bpc::io::read_point_cloud(dir / "a" / "input_1024.ply");
  auto o1024 = bpc::io::read_point_cloud(dir / "a" / "output_1024.ply");
  auto copy = bpc::io::read_point_cloud(dir / "a" / "copy.ply");
  auto masked = bpc::io::read_point_cloud(dir / "a" / "masked.ply");
  ASSERT_EQ(o1024.size(), 1024);
  ASSERT_EQ(masked.labels.size(), 1024u);
  EXPECT_EQ(bpc::io::read_point_cloud(dir / "a" / "output.ply").size(), 4096);
  // Kept points: the edit's last prediction on the copy trajectory's state,
  // at sigma ~1e-3 (t = 0): within a small fraction of the shape's size.
  const double diag = bbox_diag(in);
  double worst = 0;
  int kept = 0;
  for (int i = 0; i < 1024; ++i)
    if (masked.labels[size_t(i)] == 0) {
      ++kept;
      worst = std::max(worst, double((o1024.coords.row(i) - copy.coords.row(i)).norm()));
    }
  std::printf("kept points: %d, max distance output vs copy = %.4g (%.3g %% of the bbox diagonal)\n", kept, worst,
              100 * worst / diag);
  EXPECT_GT(kept, 0);
  EXPECT_LT(worst, 0.05 * diag);

  // One thread replaying the recorded noise gives the two-thread run's files bit for bit:
  // the thread count and the replay each change nothing (one run checks both; either
  // one changing a bit shows as a difference here).
  ASSERT_EQ(run_command(edit_cmd(sweethome_chair(), dir / "b",
                                 "--threads 1 --noise " + (dir / "noise.safetensors").string()), &out), 0) << out;
  for (const char* f : {"output.ply", "output_1024.ply", "copy.ply"}) {
    EXPECT_EQ(bpc::sha256_file(dir / "a" / f), bpc::sha256_file(dir / "b" / f))
        << f << ": 2 threads drawing the noise vs 1 thread replaying it";
  }
}

TEST(EditCli, BadInputGivesClearErrorsAndExitTwo) {
  bpc::testing::ScratchDir dir("edit");
  write_generated_chair(dir / "chair.ply", dir / "labels.txt", 2000);
  std::ofstream(dir / "short.txt") << "0 1 0\n";
  {
    std::ofstream z(dir / "zeros.txt"), a(dir / "ones.txt");
    for (int i = 0; i < 2000; ++i) { z << "0\n"; a << "1\n"; }
  }
  struct Case { std::string extra, expect; };
  std::vector<Case> cases = {
      {"--part leg --labels " + (dir / "labels.txt").string() + " --mode sideways", "sideways not in"},
      {"--part leg --labels " + (dir / "labels.txt").string() + " --t-r 65", "--t-r"},
      {"--mask " + (dir / "zeros.txt").string(), "nothing to edit"},
      {"--mask " + (dir / "ones.txt").string(), "covers every point"},
      {"--mask " + (dir / "short.txt").string(), "has 3 values"},
      {"--part wing --labels " + (dir / "labels.txt").string(), "wing"},
  };
  std::string out;
  for (auto& c : cases) {
    int rc = run_command(edit_cmd(dir / "chair.ply", dir / "out", c.extra), &out);
    EXPECT_EQ(rc, 2) << c.extra << "\n" << out;
    EXPECT_NE(out.find("blendedpc: error:"), std::string::npos) << out;
    EXPECT_NE(out.find(c.expect), std::string::npos) << c.extra << " -> " << out;
  }
  // Missing model files name the file and how to get them.
  int rc = run_command(bin() + " edit --quiet --in " + (dir / "chair.ply").string() +
                           " --category chair --prompt legs --models " + (dir / "nomodels").string(), &out);
  EXPECT_EQ(rc, 2) << out;
  EXPECT_NE(out.find("inpaint-e-chair.safetensors"), std::string::npos) << out;
  EXPECT_NE(out.find("get-models"), std::string::npos) << out;
  // --upsample asks for the upsampler: a folder without one is then an error naming it.
  const fs::path noup = models_without(dir / "noup", {"upsampler.safetensors"});
  rc = run_command(bin() + " edit --quiet --in " + (dir / "chair.ply").string() +
                       " --category chair --part leg --labels " + (dir / "labels.txt").string() +
                       " --prompt legs --upsample --models " + noup.string() + " --out " + (dir / "out").string(),
                   &out);
  EXPECT_EQ(rc, 2) << out;
  EXPECT_NE(out.find("upsampler.safetensors"), std::string::npos) << out;
  // No category, a path that names none and no classifier.
  fs::copy_file(dir / "chair.ply", dir / "shape.ply");
  const fs::path nocls = models_without(dir / "nocls", {"pointnet-cls-shapetalk.safetensors"});
  rc = run_command(bin() + " edit --quiet --in " + (dir / "shape.ply").string() + " --prompt legs --models " +
                       nocls.string(), &out);
  EXPECT_EQ(rc, 2) << out;
  EXPECT_NE(out.find("--category"), std::string::npos) << out;
  EXPECT_NE(out.find("shape classifier"), std::string::npos) << out;
  EXPECT_FALSE(fs::exists(dir / "out"));
}

// REGRESSION GOLDEN (not proof of correctness: these numbers came from our own
// code). Summary statistics of a short tiny-weight edit of the generated chair,
// compared within 1e-4 of the shape's size so that a BLAS kernel of another CPU
// does not trip it. Regenerate with scripts/update-goldens.sh after an
// intended change, and say why in the commit.
TEST(EditCli, GoldenRegressionOfATinyEdit) {
  const fs::path golden = bpc::testing::source_dir() / "data/goldens/edit-tiny-generated-chair.json";
  bpc::testing::ScratchDir dir("golden");
  write_generated_chair(dir / "chair.ply", dir / "labels.txt");
  std::string out;
  ASSERT_EQ(run_command(edit_cmd(dir / "chair.ply", dir / "out", "--part leg --labels " + (dir / "labels.txt").string() +
                                                                   " --steps 12 --t-r 4 --upsample-steps 6 --seed 3 --threads 2"),
                        &out), 0) << out;
  nlohmann::ordered_json stats;
  for (const char* f : {"output.ply", "output_1024.ply", "copy.ply"}) {
    auto pc = bpc::io::read_point_cloud(dir / "out" / f);
    Eigen::Vector3f c = pc.coords.colwise().mean(), lo = pc.coords.colwise().minCoeff(), hi = pc.coords.colwise().maxCoeff();
    Eigen::Vector3f rgb = pc.rgb.colwise().mean();
    stats[f] = {{"points", pc.size()},
                {"centroid", {c.x(), c.y(), c.z()}},
                {"min", {lo.x(), lo.y(), lo.z()}},
                {"max", {hi.x(), hi.y(), hi.z()}},
                {"mean_rgb", {rgb.x(), rgb.y(), rgb.z()}}};
  }
  if (const char* up = std::getenv("BLENDEDPC_UPDATE_GOLDENS"); up && std::string(up) == "1") {
    bpc::write_text_atomically(golden, stats.dump(2) + "\n");
    GTEST_SKIP() << "wrote " << golden;
  }
  ASSERT_TRUE(fs::exists(golden)) << "missing golden " << golden << " (scripts/update-goldens.sh)";
  auto ref = nlohmann::json::parse(bpc::read_file_text(golden));
  const double tol = 1e-4 * 1.2;  // the generated chair is about 1.2 across
  for (auto it = ref.begin(); it != ref.end(); ++it) {
    const auto& a = stats[it.key()];
    EXPECT_EQ(a["points"], (*it)["points"]) << it.key();
    for (const char* k : {"centroid", "min", "max", "mean_rgb"})
      for (int i = 0; i < 3; ++i)
        EXPECT_NEAR(a[k][i].get<double>(), (*it)[k][i].get<double>(), std::string(k) == "mean_rgb" ? 1e-3 : tol)
            << it.key() << " " << k << "[" << i << "]";
  }
}
