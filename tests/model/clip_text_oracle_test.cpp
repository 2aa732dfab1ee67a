// CLIP text tower against fixtures/clip_text (real openai/CLIP code, random weights).
#include <nlohmann/json.hpp>

#include "blendedpc/core/fileutil.hpp"
#include "blendedpc/model/clip_text.hpp"
#include "testing/testing.hpp"

using namespace bpc;
namespace fs = std::filesystem;

namespace {
struct ClipFixture {
  fs::path dir;
  nlohmann::json desc;
  std::shared_ptr<weights::SafeTensorsFile> model, cases, debug;
  std::unique_ptr<model::ClipTextEncoder> enc;
  bool load() {
    dir = bpc::testing::fixtures_dir() / "clip_text";
    if (!fs::is_directory(dir)) return false;
    desc = nlohmann::json::parse(read_file_text(dir / "fixture.json"));
    model = weights::SafeTensorsFile::open(dir / "model.safetensors");
    cases = weights::SafeTensorsFile::open(dir / "cases.safetensors");
    debug = weights::SafeTensorsFile::open(dir / "debug.safetensors");
    enc = std::make_unique<model::ClipTextEncoder>(model, desc["config"]["heads"].get<int>());
    return true;
  }
  std::vector<int32_t> tokens_row(int i) const {
    auto t = cases->ints("tokens");
    int ctx = int(cases->info("tokens").shape[1]);
    return std::vector<int32_t>(t.begin() + i * ctx, t.begin() + (i + 1) * ctx);
  }
};
}  // namespace

TEST(ClipTextOracle, EncodeTextAndEmbedTextForEveryPrompt) {
  ClipFixture fx;
  if (!fx.load()) GTEST_SKIP() << "fixtures absent";
  const auto& cfg = fx.enc->config();
  EXPECT_EQ(cfg.width, fx.desc["config"]["width"].get<int>());
  EXPECT_EQ(cfg.layers, fx.desc["config"]["layers"].get<int>());
  EXPECT_EQ(cfg.embed_dim, fx.desc["config"]["embed_dim"].get<int>());
  int n = int(fx.cases->info("tokens").shape[0]);
  auto enc_ref = fx.cases->floats("encode_text");
  auto emb_ref = fx.cases->floats("embed_text");
  auto eot_ref = fx.cases->ints("eot_index");
  int e = cfg.embed_dim;
  ASSERT_EQ(enc_ref.shape, (weights::Shape{n, e}));
  for (int i = 0; i < n; ++i) {
    auto tok = fx.tokens_row(i);
    EXPECT_EQ(model::eot_position(tok), eot_ref[size_t(i)]);
    auto v = fx.enc->encode(tok);
    BPC_EXPECT_CLOSE("encode_text[" + std::to_string(i) + "]", v.data(), enc_ref.data + size_t(i) * e, size_t(e), 1e-4);
    auto full = fx.enc->encode_full(tok);
    BPC_EXPECT_CLOSE("encode_text full[" + std::to_string(i) + "]", full.data(), enc_ref.data + size_t(i) * e, size_t(e), 1e-4);
    auto nv = model::l2_normalized(v);
    BPC_EXPECT_CLOSE("embed_text[" + std::to_string(i) + "]", nv.data(), emb_ref.data + size_t(i) * e, size_t(e), 1e-4);
  }
}

TEST(ClipTextOracle, PerBlockDebugTensors) {
  ClipFixture fx;
  if (!fx.load()) GTEST_SKIP() << "fixtures absent";
  auto xe = fx.debug->floats("x_embed");
  int np = int(xe.shape[0]), t = int(xe.shape[1]), w = int(xe.shape[2]);
  for (int i = 0; i < np; ++i) {
    model::ClipTextDebug dbg;
    fx.enc->encode_full(fx.tokens_row(i), &dbg);
    size_t off = size_t(i) * t * w, n = size_t(t) * w;
    BPC_EXPECT_CLOSE("x_embed", dbg.x_embed.data(), xe.data + off, n, 1e-4);
    for (size_t l = 0; l < dbg.after_block.size(); ++l) {
      auto ref = fx.debug->floats("after_block_" + std::to_string(l));
      BPC_EXPECT_CLOSE("after_block_" + std::to_string(l), dbg.after_block[l].data(), ref.data + off, n, 1e-4);
    }
    auto lf = fx.debug->floats("ln_final");
    BPC_EXPECT_CLOSE("ln_final", dbg.ln_final.data(), lf.data + off, n, 1e-4);
  }
}

// FrozenImageCLIP(texts=[prompt1, None, prompt0]): None gives an all-zero row.
TEST(ClipTextOracle, NoneTextGivesZeroRow) {
  ClipFixture fx;
  if (!fx.load()) GTEST_SKIP() << "fixtures absent";
  auto ref = fx.cases->floats("call_mixed_none");
  int e = fx.enc->config().embed_dim;
  ASSERT_EQ(ref.shape, (weights::Shape{3, e}));
  auto a = model::l2_normalized(fx.enc->encode(fx.tokens_row(1)));
  auto b = model::l2_normalized(fx.enc->encode(fx.tokens_row(0)));
  std::vector<float> zero(size_t(e), 0.f);
  BPC_EXPECT_CLOSE("call_mixed_none[0]", a.data(), ref.data, size_t(e), 1e-4);
  BPC_EXPECT_CLOSE("call_mixed_none[1]", zero.data(), ref.data + e, size_t(e), 1e-4);
  BPC_EXPECT_CLOSE("call_mixed_none[2]", b.data(), ref.data + 2 * e, size_t(e), 1e-4);
}
