// Input preparation and prompt encoding of the edit pipeline against the
// official run's recorded tensors (fixtures/sampler input.*).
#include <nlohmann/json.hpp>

#include "blendedpc/core/fileutil.hpp"
#include "blendedpc/edit/blended.hpp"
#include "blendedpc/edit/prepare.hpp"
#include "blendedpc/io/read.hpp"
#include "blendedpc/model/clip_text.hpp"
#include "blendedpc/text/tokenizer.hpp"
#include "testing/testing.hpp"

using namespace bpc;
namespace fs = std::filesystem;

TEST(PrepareOracle, FrameFpsGuidanceAndMaskMatchTheOfficialRun) {
  fs::path root = bpc::testing::fixtures_dir();
  fs::path dir = root / "sampler";
  BPC_REQUIRE_DIR(dir);
  auto desc = nlohmann::json::parse(read_file_text(dir / "fixture.json"));
  auto st = weights::SafeTensorsFile::open(dir / "sampler.safetensors");
  fs::path npz = root / "shapetalk" / (desc["config"]["shape"]["uid"].get<std::string>() + ".npz");
  io::PointCloud cloud = io::read_point_cloud(npz);
  edit::InputFrame frame = edit::detect_frame(npz, "y");
  ASSERT_EQ(frame, edit::InputFrame::shapetalk_npz);
  auto f4096 = st->ints("input.fps4096_indices");
  auto f1024 = st->ints("input.fps1024_indices");
  const int n = int(f1024.size());
  edit::Prepared p = edit::prepare_input(cloud, frame, n, f4096[0], f1024[0]);
  for (size_t i = 0; i < f4096.size(); ++i) ASSERT_EQ(p.fps_indices[i], f4096[i]) << i;
  for (size_t i = 0; i < f1024.size(); ++i) ASSERT_EQ(p.model_in_fps[i], f1024[i]) << i;
  auto c1024 = st->floats("input.coords1024");
  BPC_EXPECT_CLOSE("input.coords1024", p.model_coords.data(), c1024.data, size_t(3) * n, 0.0);
  auto full = st->floats("input.full_latents");
  BPC_EXPECT_CLOSE("input.full_latents", p.full_guidance.data(), full.data, size_t(6) * n, 0.0);

  // Mask: the points labelled with the part are blanked; the others are kept.
  const int part_label = desc["config"]["shape"]["label_part"].get<int>();
  auto labels = st->ints("input.labels");
  std::vector<int> part;
  for (int i = 0; i < n; ++i)
    if (labels[size_t(i)] == part_label) part.push_back(i);
  auto part_ref = st->ints("input.part_indices");
  ASSERT_EQ(part.size(), part_ref.size());
  for (size_t i = 0; i < part.size(); ++i) EXPECT_EQ(part[i], part_ref[i]);
  auto kept = edit::kept_indices(n, part);
  auto kept_ref = st->ints("input.masked_indices");
  ASSERT_EQ(kept.size(), kept_ref.size());
  for (size_t i = 0; i < kept.size(); ++i) EXPECT_EQ(kept[i], kept_ref[i]);
  auto masked = edit::masked_guidance(p.full_guidance, n, part);
  auto masked_ref = st->floats("input.masked_latents");
  BPC_EXPECT_CLOSE("input.masked_latents", masked.data(), masked_ref.data, size_t(6) * n, 0.0);

  // Mapping back to the file's frame is exact.
  io::Coords back = p.to_source(p.model_coords);
  for (int i = 0; i < n; ++i)
    for (int c = 0; c < 3; ++c) ASSERT_EQ(back(i, c), cloud.coords(p.model_indices[size_t(i)], c));
}

TEST(PrepareOracle, PromptVectorsMatchTheOfficialRun) {
  fs::path root = bpc::testing::fixtures_dir();
  BPC_REQUIRE_DIR(root / "sampler");
  auto desc = nlohmann::json::parse(read_file_text(root / "sampler" / "fixture.json"));
  auto cdesc = nlohmann::json::parse(read_file_text(root / "clip_text" / "fixture.json"));
  auto st = weights::SafeTensorsFile::open(root / "sampler" / "sampler.safetensors");
  auto tok = text::Tokenizer::from_merges_gz(root / "tokenizer" / "bpe_simple_vocab_16e6.txt.gz");
  model::ClipTextEncoder enc(weights::SafeTensorsFile::open(root / "clip_text" / "model.safetensors"),
                            cdesc["config"]["heads"].get<int>());
  auto ref = st->floats("input.text_embeddings");
  const int d = int(ref.shape[1]);
  std::vector<std::string> prompts = {desc["config"]["sampler"]["copy_prompt"], desc["config"]["sampler"]["prompt"]};
  for (size_t i = 0; i < prompts.size(); ++i) {
    auto v = model::l2_normalized(enc.encode(tok.tokenize(prompts[i], enc.config().context)));
    BPC_EXPECT_CLOSE("text_embeddings['" + prompts[i] + "']", v.data(), ref.data + i * d, size_t(d), 1e-4);
  }
}
