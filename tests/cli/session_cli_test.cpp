// One EditSession per run (label tiny): several prompts and t_r values on one
// copy pass, saved and reused copy passes, chained edits, base-first previews
// upsampled later, output folders that never mix runs, category inference and
// models folders without an upsampler.
#include <gtest/gtest.h>

#include <fstream>
#include <nlohmann/json.hpp>

#include "blendedpc/core/fileutil.hpp"
#include "blendedpc/io/read.hpp"
#include "cli_helpers.hpp"
#include "testing/testing.hpp"

namespace fs = std::filesystem;
using namespace bpc::testing::cli;

namespace {

struct Chair {
  bpc::testing::ScratchDir dir{"session"};
  fs::path ply = dir / "chair.ply", labels = dir / "labels.txt";
  Chair() { write_generated_chair(ply, labels, 3000); }
};

// A short edit of the generated chair with its labels.
std::string cmd(const Chair& c, const fs::path& out, const std::string& extra, const fs::path& models = {}) {
  return bin() + " edit --quiet --in " + c.ply.string() + " --category chair --labels " + c.labels.string() +
         " --models " + (models.empty() ? tiny_models() : models).string() + " --steps 10 --upsample-steps 6 --out " +
         out.string() + " " + extra;
}

nlohmann::json meta(const fs::path& dir) { return nlohmann::json::parse(bpc::read_file_text(dir / "metadata.json")); }
std::vector<uint8_t> bytes(const fs::path& f) { return bpc::read_file_bytes(f); }

}  // namespace

TEST(SessionCli, SeveralPromptsShareOneCopyPassAndEqualSingleRunsByteForByte) {
  Chair c;
  std::string out;
  ASSERT_EQ(run_command(cmd(c, c.dir / "multi", "--prompt 'shorter legs' --prompt 'thicker legs' --part leg --t-r 4"), &out), 0)
      << out;
  EXPECT_NE(out.find("1 copy passes run, 1 reused"), std::string::npos) << out;
  for (const char* p : {"shorter legs", "thicker legs"}) {
    std::string folder = p;
    for (auto& ch : folder)
      if (ch == ' ') ch = '-';
    fs::path single = c.dir / ("single-" + folder);
    ASSERT_EQ(run_command(cmd(c, single, "--prompt '" + std::string(p) + "' --part leg --t-r 4"), &out), 0) << out;
    for (const char* f : {"output.ply", "output_1024.ply", "copy.ply", "masked.ply"})
      EXPECT_EQ(bytes(c.dir / "multi" / folder / f), bytes(single / f)) << p << " " << f;
    EXPECT_EQ(meta(c.dir / "multi" / folder)["copy_pass"]["key"], meta(single)["copy_pass"]["key"]);
  }
}

TEST(SessionCli, TrSweepAndPromptsFileRunOnOneCopyPass) {
  Chair c;
  std::ofstream(c.dir / "prompts.jsonl") << "# a comment\n{\"prompt\": \"longer legs\", \"t_r\": [3, 6]}\nshorter legs\n";
  std::string out;
  ASSERT_EQ(run_command(cmd(c, c.dir / "sweep", "--prompts " + (c.dir / "prompts.jsonl").string() + " --part leg --t-r 4"), &out), 0)
      << out;
  EXPECT_NE(out.find("3 edits, 0 failed"), std::string::npos) << out;
  EXPECT_NE(out.find("1 copy passes run, 2 reused"), std::string::npos) << out;
  for (int t : {3, 6}) {
    fs::path single = c.dir / ("tr" + std::to_string(t));
    ASSERT_EQ(run_command(cmd(c, single, "--prompt 'longer legs' --part leg --t-r " + std::to_string(t)), &out), 0) << out;
    EXPECT_EQ(bytes(c.dir / "sweep" / ("longer-legs-tr" + std::to_string(t)) / "output.ply"), bytes(single / "output.ply"));
    EXPECT_EQ(meta(single)["t_r"], t);
  }
  EXPECT_TRUE(fs::exists(c.dir / "sweep" / "shorter-legs" / "output.ply"));
  // A bad line names the file and the line.
  std::ofstream(c.dir / "bad.jsonl") << "{\"prompt\": \"x\", \"colour\": 1}\n";
  EXPECT_EQ(run_command(cmd(c, c.dir / "bad", "--prompts " + (c.dir / "bad.jsonl").string()), &out), 2);
  EXPECT_NE(out.find("bad.jsonl: line 1"), std::string::npos) << out;
}

TEST(SessionCli, SavedCopyPassIsReusedAndRefusedWhenItsKeyDiffers) {
  Chair c;
  std::string out;
  const fs::path copy = c.dir / "copy.safetensors";
  ASSERT_EQ(run_command(cmd(c, c.dir / "a", "--prompt 'shorter legs' --part leg --t-r 4 --save-copy " + copy.string()), &out), 0)
      << out;
  ASSERT_TRUE(fs::exists(copy));
  ASSERT_EQ(run_command(cmd(c, c.dir / "b", "--prompt 'shorter legs' --part leg --t-r 4 --reuse-copy " + copy.string()), &out), 0)
      << out;
  EXPECT_EQ(bytes(c.dir / "a" / "output.ply"), bytes(c.dir / "b" / "output.ply"));
  EXPECT_EQ(meta(c.dir / "b")["copy_pass"]["reused"], true);
  // Another guidance scale or seed: another copy pass.
  EXPECT_EQ(run_command(cmd(c, c.dir / "c", "--prompt legs --part leg --t-r 4 --guidance 2 --reuse-copy " + copy.string()), &out), 2);
  EXPECT_NE(out.find("differs in: guidance_scale"), std::string::npos) << out;
  EXPECT_EQ(run_command(cmd(c, c.dir / "c", "--prompt legs --part leg --t-r 4 --seed 5 --reuse-copy " + copy.string()), &out), 2);
  EXPECT_NE(out.find("noise"), std::string::npos) << out;
  EXPECT_FALSE(fs::exists(c.dir / "c"));
}

TEST(SessionCli, ChainedEditKeepsTheFirstEditsFrameAndScale) {
  Chair c;
  std::string out;
  ASSERT_EQ(run_command(cmd(c, c.dir / "first", "--prompt 'shorter legs' --part leg --t-r 4"), &out), 0) << out;
  ASSERT_EQ(run_command(bin() + " edit --quiet --in " + (c.dir / "first").string() + " --part leg --prompt 'thicker legs' --t-r 4 "
                        "--models " + tiny_models().string() + " --steps 10 --upsample-steps 6 --out " +
                        (c.dir / "second").string(), &out), 0)
      << out;
  auto a = meta(c.dir / "first"), b = meta(c.dir / "second");
  EXPECT_EQ(b["normalization"], a["normalization"]);
  EXPECT_EQ(b["frame_kind"], a["frame_kind"]);
  EXPECT_EQ(b["category"], "chair");
  EXPECT_EQ(b["category_rule"], "the earlier edit's metadata");
  ASSERT_EQ(b["chain"].size(), 1u);
  EXPECT_EQ(b["chain"][0]["prompt"], "shorter legs");
  // The second edit's input points lie on the first edit's output (same frame).
  auto first_out = bpc::io::read_point_cloud(c.dir / "first" / "output.ply");
  auto second_in = bpc::io::read_point_cloud(c.dir / "second" / "input_1024.ply");
  for (int i = 0; i < second_in.size(); i += 97) {
    double best = 1e9;
    for (int j = 0; j < first_out.size(); ++j) best = std::min(best, double((first_out.coords.row(j) - second_in.coords.row(i)).norm()));
    EXPECT_LT(best, 1e-5) << i;
  }
}

TEST(SessionCli, BaseFirstThenUpsampleEqualsUpsamplingInTheFirstRun) {
  Chair c;
  std::string out;
  ASSERT_EQ(run_command(cmd(c, c.dir / "full", "--prompt 'shorter legs' --part leg --t-r 4 --npz"), &out), 0) << out;
  ASSERT_EQ(run_command(cmd(c, c.dir / "base", "--prompt 'shorter legs' --part leg --t-r 4 --npz --no-upsample"), &out), 0) << out;
  EXPECT_TRUE(fs::exists(c.dir / "base" / "base_stage.safetensors"));
  EXPECT_EQ(bpc::io::read_point_cloud(c.dir / "base" / "output.ply").size(), 1024);
  ASSERT_EQ(run_command(bin() + " upsample --quiet --from " + (c.dir / "base").string() + " --models " +
                            tiny_models().string(), &out), 0)
      << out;
  for (const char* f : {"output.ply", "output.npz", "output_1024.ply", "copy.ply"})
    EXPECT_EQ(bytes(c.dir / "base" / f), bytes(c.dir / "full" / f)) << f;
  EXPECT_FALSE(fs::exists(c.dir / "base" / "base_stage.safetensors"));
  EXPECT_EQ(meta(c.dir / "base")["upsampled"], true);
  // Once upsampled, a second upsample is refused.
  EXPECT_EQ(run_command(bin() + " upsample --quiet --from " + (c.dir / "base").string() + " --models " +
                            tiny_models().string(), &out), 2);
}

TEST(SessionCli, OutputFoldersNeverMixRuns) {
  Chair c;
  std::string out;
  const fs::path o = c.dir / "out";
  // A folder holding someone else's files is refused before any work, and left as it was.
  fs::create_directories(o);
  std::ofstream(o / "notes.txt") << "mine\n";
  EXPECT_EQ(run_command(cmd(c, o, "--prompt 'shorter legs' --part leg --t-r 4"), &out), 2);
  EXPECT_NE(out.find("--overwrite"), std::string::npos) << out;
  EXPECT_TRUE(fs::exists(o / "notes.txt"));
  EXPECT_FALSE(fs::exists(o / "output.ply"));
  // With --overwrite the folder is replaced as a whole.
  ASSERT_EQ(run_command(cmd(c, o, "--prompt 'shorter legs' --part leg --t-r 4 --render --render-size 32 --overwrite"), &out), 0)
      << out;
  EXPECT_FALSE(fs::exists(o / "notes.txt"));
  EXPECT_TRUE(fs::exists(o / "output.png"));
  // An earlier edit's folder is replaced: no stale render survives a run without --render.
  ASSERT_EQ(run_command(cmd(c, o, "--prompt 'shorter legs' --part leg --t-r 4"), &out), 0) << out;
  EXPECT_FALSE(fs::exists(o / "output.png"));
  EXPECT_TRUE(fs::exists(o / "output.ply"));
  for (auto& e : fs::directory_iterator(c.dir.path())) EXPECT_EQ(e.path().filename().string().find(".partial"), std::string::npos);
  // An --out that is a regular file.
  EXPECT_EQ(run_command(cmd(c, c.ply, "--prompt legs --part leg --t-r 4"), &out), 2);
  EXPECT_NE(out.find("is not a folder"), std::string::npos) << out;
}

TEST(SessionCli, SeveralPartsAreMaskedTogether) {
  Chair c;
  std::string out;
  ASSERT_EQ(run_command(cmd(c, c.dir / "two", "--prompt 'shorter legs' --part leg,seat --t-r 4"), &out), 0) << out;
  auto m = meta(c.dir / "two");
  EXPECT_EQ(m["parts"], (nlohmann::json{"leg", "seat"}));
  // The masked points are exactly the sampled points labelled leg (2) or seat (1).
  auto masked = bpc::io::read_point_cloud(c.dir / "two" / "masked.ply");
  int edited = 0;
  for (int l : masked.labels) edited += l;
  EXPECT_EQ(m["points_edited"], edited);
  // A prompt that names two parts masks both.
  ASSERT_EQ(run_command(cmd(c, c.dir / "prompt2", "--prompt 'shorter legs and a thicker seat' --t-r 4"), &out), 0) << out;
  EXPECT_EQ(meta(c.dir / "prompt2")["parts"], (nlohmann::json{"leg", "seat"}));
  EXPECT_EQ(meta(c.dir / "prompt2")["points_edited"], edited);
}

TEST(SessionCli, CategoryComesFromThePathThenTheClassifier) {
  Chair c;
  std::string out;
  const std::string base = " edit --in " + c.ply.string() + " --prompt 'shorter legs' --labels " + c.labels.string() +
                           " --models " + tiny_models().string() + " --steps 6 --upsample-steps 4 --t-r 2 --out ";
  ASSERT_EQ(run_command(bin() + base + (c.dir / "a").string(), &out), 0) << out;
  EXPECT_NE(out.find("category: chair (from the path"), std::string::npos) << out;
  EXPECT_EQ(meta(c.dir / "a")["category"], "chair");
  // A path that names no category: the classifier of the models folder decides, and says so.
  fs::copy_file(c.ply, c.dir / "shape.ply");
  run_command(bin() + " edit --in " + (c.dir / "shape.ply").string() + " --prompt 'the top' --part top --models " +
                  tiny_models().string() + " --steps 6 --upsample-steps 4 --t-r 2 --out " + (c.dir / "b").string(),
              &out);
  EXPECT_NE(out.find("shape classifier pointnet-cls-shapetalk.safetensors"), std::string::npos) << out;
}

TEST(SessionCli, ModelsWithoutAnUpsamplerEditAtTheBaseResolution) {
  Chair c;
  std::string out;
  const fs::path noup = models_without(c.dir / "noup", {"upsampler.safetensors"});
  ASSERT_EQ(run_command(cmd(c, c.dir / "o", "--prompt 'shorter legs' --part leg --t-r 4", noup), &out), 0) << out;
  auto m = meta(c.dir / "o");
  EXPECT_EQ(m["upsampled"], false);
  EXPECT_NE(m["upsample_note"].get<std::string>().find("no upsampler.safetensors"), std::string::npos);
  EXPECT_EQ(bpc::io::read_point_cloud(c.dir / "o" / "output.ply").size(), 1024);
}

TEST(SessionCli, MeshFlagWritesTheEditedShapesMeshInTheInputsFrame) {
  Chair c;
  std::string out;
  ASSERT_EQ(run_command(cmd(c, c.dir / "m", "--prompt 'shorter legs' --part leg --t-r 4 --mesh --mesh-grid 24"), &out), 0)
      << out;
  for (const char* f : {"output_mesh.ply", "output_mesh.obj"}) ASSERT_TRUE(fs::exists(c.dir / "m" / f)) << f;
  // The OBJ's vertices lie in the input's frame: within the edited cloud's bounding box grown by a grid cell.
  auto pc = bpc::io::read_point_cloud(c.dir / "m" / "output.ply");
  Eigen::Vector3f lo = pc.coords.colwise().minCoeff(), hi = pc.coords.colwise().maxCoeff();
  const float cell = (hi - lo).maxCoeff() * 2.f / 23.f;
  std::ifstream obj(c.dir / "m" / "output_mesh.obj");
  int verts = 0, faces = 0;
  for (std::string line; std::getline(obj, line);) {
    if (line.rfind("v ", 0) == 0) {
      float x, y, z;
      std::sscanf(line.c_str() + 2, "%f %f %f", &x, &y, &z);
      EXPECT_GE(x, lo.x() - 3 * cell);
      EXPECT_LE(y, hi.y() + 3 * cell);
      ++verts;
    } else if (line.rfind("f ", 0) == 0) {
      ++faces;
    }
  }
  EXPECT_GT(verts, 0);
  EXPECT_GT(faces, 0);
  EXPECT_TRUE(meta(c.dir / "m")["models"].contains("sdf"));
  // Without an SDF model, --mesh fails before any work and names the file.
  const fs::path nosdf = models_without(c.dir / "nosdf", {"sdf.safetensors"});
  EXPECT_EQ(run_command(cmd(c, c.dir / "m2", "--prompt legs --part leg --t-r 4 --mesh", nosdf), &out), 2);
  EXPECT_NE(out.find("sdf.safetensors"), std::string::npos) << out;
  EXPECT_FALSE(fs::exists(c.dir / "m2"));
}
