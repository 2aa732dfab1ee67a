// CLIP image preprocessing, the CLIP vision tower, CLIP-sim and CLIP-dir
// against fixtures/metrics (openai/CLIP + Pillow/torchvision, random weights;
// docs/fidelity.md). Every size, image count and prompt comes from the files.
#include <nlohmann/json.hpp>

#include <cmath>
#include <sstream>

#include "blendedpc/core/fileutil.hpp"
#include "blendedpc/geometry/frames.hpp"
#include "blendedpc/io/read.hpp"
#include "blendedpc/metrics/clip_preprocess.hpp"
#include "blendedpc/metrics/clip_score.hpp"
#include "blendedpc/model/clip_vision.hpp"
#include "testing/testing.hpp"

using namespace bpc;
namespace fs = std::filesystem;

namespace {

struct ClipMetricsFixture {
  fs::path dir;
  nlohmann::json desc;
  std::shared_ptr<weights::SafeTensorsFile> clip, vision_file, debug;
  int batch = 0;

  bool load() {
    dir = bpc::testing::fixtures_dir() / "metrics";
    if (!fs::exists(dir / "clip.safetensors")) return false;
    desc = nlohmann::json::parse(read_file_text(dir / "fixture.json"));
    clip = weights::SafeTensorsFile::open(dir / "clip.safetensors");
    vision_file = weights::SafeTensorsFile::open(dir / "clip_vision.safetensors");
    debug = weights::SafeTensorsFile::open(dir / "debug.safetensors");
    batch = int(clip->info("pixel_values").shape[0]);
    return true;
  }
  int vision_heads() const { return desc["config"]["clip"]["heads"].get<int>(); }
  // "../clip_text/model.safetensors (W=64, ...)" -> that path, relative to dir.
  fs::path text_tower_path() const {
    std::istringstream s(desc["config"]["clip"]["text_tower"].get<std::string>());
    std::string rel;
    s >> rel;
    return dir / rel;
  }
  int text_heads() const {
    auto j = nlohmann::json::parse(read_file_text(text_tower_path().parent_path() / "fixture.json"));
    return j["config"]["heads"].get<int>();
  }
  fs::path merges() const { return bpc::testing::fixtures_dir() / "tokenizer" / "bpe_simple_vocab_16e6.txt.gz"; }

  render::Image image_u8(const std::string& name) const {
    const auto& info = clip->info(name);
    EXPECT_EQ(info.shape.size(), 3u);
    render::Image im(int(info.shape[1]), int(info.shape[0]));
    auto v = clip->ints(name);
    for (size_t i = 0; i < v.size(); ++i) im.rgb[i] = uint8_t(v[i]);
    return im;
  }
  std::vector<float> row(const std::shared_ptr<weights::SafeTensorsFile>& f, const std::string& name, int b) const {
    auto t = f->floats(name);
    const size_t per = size_t(t.numel() / t.shape[0]);
    return std::vector<float>(t.data + size_t(b) * per, t.data + size_t(b + 1) * per);
  }
  double scalar(const std::string& name) const { return clip->doubles(name).at(0); }
};

#define LOAD_OR_SKIP(fx)                                          \
  ClipMetricsFixture fx;                                          \
  if (!fx.load()) GTEST_SKIP() << "fixtures/metrics CLIP files absent"

int count_u8_images(const ClipMetricsFixture& fx) {
  int n = 0;
  while (fx.clip->has("image" + std::to_string(n) + "_u8")) ++n;
  return n;
}

TEST(ClipPreprocessOracle, BicubicResizeIsBitExactWithPillow) {
  LOAD_OR_SKIP(fx);
  const int n_img = count_u8_images(fx);
  ASSERT_EQ(n_img, fx.batch);
  const int n_px = int(fx.clip->info("pixel_values").shape[2]);
  for (int i = 0; i < n_img; ++i) {
    render::Image in = fx.image_u8("image" + std::to_string(i) + "_u8");
    render::Image ref = fx.image_u8("resized" + std::to_string(i) + "_u8");
    auto size = metrics::resize_shorter_side_size(in.width, in.height, n_px);
    EXPECT_EQ(size[0], ref.width) << "image " << i;
    EXPECT_EQ(size[1], ref.height) << "image " << i;
    render::Image got = metrics::resize_bicubic(in, ref.width, ref.height);
    size_t differing = 0;
    int worst = 0;
    for (size_t k = 0; k < ref.rgb.size(); ++k)
      if (got.rgb[k] != ref.rgb[k]) {
        ++differing;
        worst = std::max(worst, std::abs(int(got.rgb[k]) - int(ref.rgb[k])));
      }
    std::printf("[ parity ] resized%d_u8 %dx%d: %zu of %zu bytes differ (max %d LSB)\n", i, ref.width, ref.height,
                differing, ref.rgb.size(), worst);
    EXPECT_EQ(differing, 0u) << "image " << i;
  }
}

TEST(ClipPreprocessOracle, CropOffsetsRoundHalfToEven) {
  LOAD_OR_SKIP(fx);
  const auto& v = fx.desc["values"]["clip"];
  const int n_px = int(fx.clip->info("pixel_values").shape[2]);
  for (size_t i = 0; i < v["resized_shapes"].size(); ++i) {
    const int h = v["resized_shapes"][i][0], w = v["resized_shapes"][i][1];
    auto off = metrics::center_crop_offsets(w, h, n_px);
    EXPECT_EQ(off[0], v["crop_offsets_top_left"][i][0].get<int>());
    EXPECT_EQ(off[1], v["crop_offsets_top_left"][i][1].get<int>());
  }
}

TEST(ClipPreprocessOracle, PixelValuesAreBitExact) {
  LOAD_OR_SKIP(fx);
  const int n_px = int(fx.clip->info("pixel_values").shape[2]);
  for (int i = 0; i < fx.batch; ++i) {
    auto got = metrics::clip_preprocess(fx.image_u8("image" + std::to_string(i) + "_u8"), n_px);
    auto ref = fx.row(fx.clip, "pixel_values", i);
    ASSERT_EQ(got.size(), ref.size());
    size_t differing = 0;
    for (size_t k = 0; k < ref.size(); ++k) differing += got[k] != ref[k];
    BPC_EXPECT_CLOSE("pixel_values[" + std::to_string(i) + "]", got.data(), ref.data(), ref.size(), 0.0);
    EXPECT_EQ(differing, 0u);
  }
}

TEST(ClipVisionOracle, ResidualStreamAndImageFeaturesMatch) {
  LOAD_OR_SKIP(fx);
  model::ClipVisionEncoder enc(fx.vision_file, fx.vision_heads());
  const auto& cfg = enc.config();
  const auto& c = fx.desc["config"]["clip"];
  EXPECT_EQ(cfg.width, c["width"].get<int>());
  EXPECT_EQ(cfg.layers, c["layers"].get<int>());
  EXPECT_EQ(cfg.patch, c["patch"].get<int>());
  EXPECT_EQ(cfg.resolution, c["resolution"].get<int>());
  EXPECT_EQ(cfg.grid, c["grid"].get<int>());
  EXPECT_EQ(cfg.tokens(), c["tokens"].get<int>());
  EXPECT_EQ(cfg.embed_dim, c["embed_dim"].get<int>());
  fx.vision_file->require_all_used();
  for (int b = 0; b < fx.batch; ++b) {
    model::ClipVisionDebug dbg;
    auto feats = enc.encode(fx.row(fx.clip, "pixel_values", b), &dbg);
    std::string s = "[";  // built by appends: "[" + ... trips GCC 12's false -Wrestrict (bug 105329)
    s += std::to_string(b);
    s += "]";
    // abs 1e-4 (the fixtures' tolerance): rel 1e-4 of max(1, |ref|) is at most that
    // bound scaled; use the absolute bound directly via max|ref| <= 1 scaling.
    auto check_abs = [&](const std::string& label, const std::vector<float>& got, const std::vector<float>& ref) {
      ASSERT_EQ(got.size(), ref.size()) << label;
      auto st = bpc::testing::compare(got.data(), ref.data(), ref.size(), 1e-4);
      std::printf("[ parity ] %-40s max|d| = %.3e  (bound abs 1e-4, max|ref| %.3g)\n", label.c_str(), st.max_abs,
                  st.max_ref);
      EXPECT_LE(st.max_abs, 1e-4) << label << " worst at " << st.worst_index;
    };
    check_abs("vision.embed" + s, dbg.embed, fx.row(fx.debug, "vision.embed", b));
    check_abs("vision.ln_pre" + s, dbg.ln_pre, fx.row(fx.debug, "vision.ln_pre", b));
    ASSERT_EQ(int(dbg.after_block.size()), cfg.layers);
    for (int l = 0; l < cfg.layers; ++l)
      check_abs("vision.after_block_" + std::to_string(l) + s, dbg.after_block[size_t(l)],
                fx.row(fx.debug, "vision.after_block_" + std::to_string(l), b));
    check_abs("vision.ln_post_cls" + s, dbg.ln_post_cls, fx.row(fx.debug, "vision.ln_post_cls", b));
    check_abs("image_features" + s, feats, fx.row(fx.clip, "image_features", b));
    check_abs("image_embeds" + s, model::l2_normalized(feats), fx.row(fx.clip, "image_embeds", b));
  }
}

TEST(ClipScoreOracle, SimClipSimAndClipDirFromImagesAndTexts) {
  LOAD_OR_SKIP(fx);
  if (!fs::exists(fx.text_tower_path()) || !fs::exists(fx.merges())) GTEST_SKIP() << "clip_text or tokenizer fixture absent";
  metrics::ClipModelFiles files;
  files.vision = fx.dir / "clip_vision.safetensors";
  files.text = fx.text_tower_path();
  files.merges_gz = fx.merges();
  files.vision_heads = fx.vision_heads();
  files.text_heads = fx.text_heads();
  metrics::ClipScorer scorer = metrics::ClipScorer::load(files);

  const auto texts = fx.desc["config"]["clip"]["texts"].get<std::vector<std::string>>();
  ASSERT_EQ(int(texts.size()), int(fx.clip->info("tokens").shape[0]));
  const int ctx = int(fx.clip->info("tokens").shape[1]);
  auto tokens = fx.clip->ints("tokens");
  std::vector<std::vector<float>> img(size_t(fx.batch)), txt(texts.size());
  for (size_t t = 0; t < texts.size(); ++t) {
    auto row = scorer.tokenizer().tokenize(texts[t], ctx);
    for (int k = 0; k < ctx; ++k) ASSERT_EQ(row[size_t(k)], tokens[t * size_t(ctx) + size_t(k)]) << texts[t];
    auto feats = scorer.text_features(texts[t]);
    auto ref = fx.row(fx.clip, "text_features", int(t));
    auto st = bpc::testing::compare(feats.data(), ref.data(), ref.size(), 1e-4);
    std::printf("[ parity ] %-40s max|d| = %.3e  (bound abs 1e-4)\n", ("text_features[" + std::to_string(t) + "]").c_str(),
                st.max_abs);
    EXPECT_LE(st.max_abs, 1e-4);
    txt[t] = scorer.text_embedding(texts[t]);
  }
  for (int b = 0; b < fx.batch; ++b) {
    img[size_t(b)] = scorer.image_embedding(fx.image_u8("image" + std::to_string(b) + "_u8"));
    BPC_EXPECT_CLOSE("image_embeds (from u8) [" + std::to_string(b) + "]", img[size_t(b)].data(),
                     fx.row(fx.clip, "image_embeds", b).data(), img[size_t(b)].size(), 1e-4);
  }
  // sim[i, j] and logits_per_image, every entry
  auto sim_ref = fx.clip->floats("sim");
  auto logits_ref = fx.clip->floats("logits_per_image");
  const double logit_scale_exp = fx.desc["values"]["clip"]["logit_scale_exp"].get<double>();
  double worst_sim = 0, worst_logit = 0;
  for (int i = 0; i < fx.batch; ++i)
    for (size_t j = 0; j < texts.size(); ++j) {
      const double s = metrics::clip_sim(img[size_t(i)], txt[j]);
      worst_sim = std::max(worst_sim, std::abs(s - sim_ref.data[size_t(i) * texts.size() + j]));
      worst_logit = std::max(worst_logit, std::abs(logit_scale_exp * s - logits_ref.data[size_t(i) * texts.size() + j]));
    }
  std::printf("[ parity ] %-40s max|d| = %.3e  (bound abs 1e-5)\n", "sim", worst_sim);
  std::printf("[ parity ] %-40s max|d| = %.3e  (bound abs 1e-4)\n", "logits_per_image", worst_logit);
  EXPECT_LE(worst_sim, 1e-5);
  EXPECT_LE(worst_logit, 1e-4);

  // The README's example: image 0 = input, image 1 = output; text 0 = general, 1 = edit.
  const render::Image in = fx.image_u8("image0_u8"), out = fx.image_u8("image1_u8");
  const double clip_sim = scorer.clip_sim(out, texts[1]);
  const double clip_dir = scorer.clip_dir(in, out, texts[1], texts[0]);
  std::printf("[ parity ] %-40s max|d| = %.3e  (%.7f vs %.7f)\n", "clip_sim", std::abs(clip_sim - fx.scalar("clip_sim")),
              clip_sim, fx.scalar("clip_sim"));
  std::printf("[ parity ] %-40s max|d| = %.3e  (%.7f vs %.7f)\n", "clip_dir", std::abs(clip_dir - fx.scalar("clip_dir")),
              clip_dir, fx.scalar("clip_dir"));
  EXPECT_NEAR(clip_sim, fx.scalar("clip_sim"), 1e-5);
  EXPECT_NEAR(clip_dir, fx.scalar("clip_dir"), 1e-5);
  EXPECT_NEAR(1.0 - clip_dir, fx.scalar("clip_dir_cos"), 1e-5);
  // The unnormalised variant differs: the port must pick the normalised one.
  const double raw = metrics::cosine_similarity(
      [&] {
        auto a = scorer.image_features(out), b = scorer.image_features(in);
        for (size_t k = 0; k < a.size(); ++k) a[k] -= b[k];
        return a;
      }(),
      [&] {
        auto a = scorer.text_features(texts[1]), b = scorer.text_features(texts[0]);
        for (size_t k = 0; k < a.size(); ++k) a[k] -= b[k];
        return a;
      }());
  EXPECT_NEAR(raw, fx.scalar("clip_dir_cos_raw"), 1e-5);
}

// One combined "clip" file (text tower at the top level, vision under
// "visual.", merges embedded) loads and scores exactly like the two files.
TEST(ClipScoreOracle, CombinedClipFileMatchesSeparateTowers) {
  LOAD_OR_SKIP(fx);
  if (!fs::exists(fx.text_tower_path()) || !fs::exists(fx.merges())) GTEST_SKIP() << "clip_text or tokenizer fixture absent";
  bpc::testing::ScratchDir dir("clip_combined");
  auto text_file = weights::SafeTensorsFile::open(fx.text_tower_path());
  weights::SafeTensorsWriter w;
  for (const auto& f : {text_file, fx.vision_file})
    for (const auto& n : f->names()) {
      auto t = f->floats(n);
      w.add_f32(n, t.shape, t.data);
    }
  const std::string merges = text::Tokenizer::merges_text_from_gz(fx.merges());
  w.add("bpe_merges", weights::DType::U8, {int64_t(merges.size())}, merges.data());
  w.set_model("clip", {{"heads", fx.text_heads()}});
  w.write(dir / "clip.safetensors");

  metrics::ClipModelFiles combined;
  combined.clip = dir / "clip.safetensors";
  combined.vision_heads = fx.vision_heads();
  combined.text_heads = fx.text_heads();
  auto a = metrics::ClipScorer::load(combined);
  metrics::ClipModelFiles separate;
  separate.vision = fx.dir / "clip_vision.safetensors";
  separate.text = fx.text_tower_path();
  separate.merges_gz = fx.merges();
  separate.vision_heads = fx.vision_heads();
  separate.text_heads = fx.text_heads();
  auto b = metrics::ClipScorer::load(separate);
  const auto texts = fx.desc["config"]["clip"]["texts"].get<std::vector<std::string>>();
  // Same weights, possibly other alignment in the file (BLAS may take another path): float32 rounding only.
  auto ta = a.text_embedding(texts.back()), tb = b.text_embedding(texts.back());
  BPC_EXPECT_CLOSE("combined vs separate text_embed", ta.data(), tb.data(), ta.size(), 1e-6);
  const render::Image im = fx.image_u8("image0_u8");
  auto ia = a.image_embedding(im), ib = b.image_embedding(im);
  BPC_EXPECT_CLOSE("combined vs separate image_embed", ia.data(), ib.data(), ia.size(), 1e-6);
  EXPECT_NEAR(a.clip_sim(im, texts.back()), metrics::clip_sim(fx.row(fx.clip, "image_embeds", 0),
                                                              fx.row(fx.clip, "text_embeds", int(texts.size()) - 1)),
              1e-5);

  // A cloud goes through the renderer: the real chair, Point-E frame.
  auto npz = bpc::testing::fixtures_dir() / "shapetalk/chair/ShapeNet/4c97f421c4ea4396d8ac5d7ad0953104.npz";
  if (fs::exists(npz)) {
    io::PointCloud c = io::read_point_cloud(npz);
    c.coords = geometry::shapetalk_to_pointe(c.coords);
    a.render_options.width = a.render_options.height = 256;
    const double s = a.clip_sim(a.render(c), "a chair");
    EXPECT_TRUE(std::isfinite(s));
    EXPECT_LE(std::abs(s), 1.0);
  }
}

}  // namespace
