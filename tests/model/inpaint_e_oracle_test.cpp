// Inpaint-E and plain Point-E against the upstream Python outputs in
// fixtures/denoiser (docs/fidelity.md). Every size, case and the head count come
// from the fixture files.
#include <cstring>
#include <map>

#include "blendedpc/model/inpaint_e.hpp"
#include "model_test_util.hpp"
#include "testing/testing.hpp"

using namespace bpc;
using namespace bpc::model;
using bpc::model::test::case_indices;
using bpc::model::test::floats;
using bpc::model::test::ints;

namespace {

constexpr double kTol = 1e-4;

struct Fixture {
  std::filesystem::path dir = bpc::testing::fixtures_dir() / "denoiser";
  int heads = 0;
  std::shared_ptr<weights::SafeTensorsFile> cases;
  Fixture() {
    heads = test::read_json(dir / "fixture.json")["config"]["heads"].get<int>();
    cases = weights::SafeTensorsFile::open(dir / "cases.safetensors");
  }
  LoadOptions options() const {
    LoadOptions o;
    o.check_kind = false;  // the fixtures carry no kind metadata
    o.heads = heads;
    return o;
  }
  InpaintE model() const { return InpaintE::load(dir / "model.safetensors", options()); }
};

struct Case {
  std::vector<float> x, embeddings, guidance, out;
  std::vector<int> t;
  int batch() const { return int(t.size()); }
};

Case read_case(const weights::SafeTensorsFile& f, const std::string& prefix, bool guided = true) {
  Case c;
  c.x = floats(f, prefix + ".x");
  c.t = ints(f, prefix + ".t");
  c.embeddings = floats(f, prefix + ".embeddings");
  if (guided) c.guidance = floats(f, prefix + ".guidance");
  c.out = floats(f, prefix + ".out");
  return c;
}

}  // namespace

TEST(InpaintEOracle, LoadsEveryDimensionFromTheWeights) {
  BPC_REQUIRE_DIR(bpc::testing::fixtures_dir() / "denoiser");
  Fixture fx;
  auto cfg = test::read_json(fx.dir / "fixture.json")["config"];
  InpaintE m = fx.model();
  EXPECT_EQ(m.config().width, cfg["width"].get<int>());
  EXPECT_EQ(m.config().layers, cfg["layers"].get<int>());
  EXPECT_EQ(m.config().n_points, cfg["n_ctx"].get<int>());
  EXPECT_EQ(m.config().tokens(), cfg["backbone_n_ctx"].get<int>());
  EXPECT_TRUE(m.config().plain_blocks);
}

TEST(InpaintEOracle, GuidedCasesMatchUpstream) {
  BPC_REQUIRE_DIR(bpc::testing::fixtures_dir() / "denoiser");
  Fixture fx;
  InpaintE m = fx.model();
  auto ks = case_indices(*fx.cases);
  ASSERT_FALSE(ks.empty());
  for (int k : ks) {
    Case c = read_case(*fx.cases, "case" + std::to_string(k));
    std::vector<float> out(c.out.size());
    m.forward(c.x, c.t, c.embeddings, c.guidance, out);
    BPC_EXPECT_CLOSE("case" + std::to_string(k) + ".out (cached)", out.data(), c.out.data(), out.size(), kTol);
    std::fill(out.begin(), out.end(), 0.f);
    m.forward_uncached(c.x, c.t, c.embeddings, c.guidance, out);
    BPC_EXPECT_CLOSE("case" + std::to_string(k) + ".out (uncached)", out.data(), c.out.data(), out.size(), kTol);
  }
}

TEST(InpaintEOracle, PreparedGuidanceSharedByTheCfgPairMatchesUpstream) {
  BPC_REQUIRE_DIR(bpc::testing::fixtures_dir() / "denoiser");
  Fixture fx;
  InpaintE m = fx.model();
  const size_t per = size_t(m.config().in_channels) * m.config().n_points;
  int tested = 0;
  for (int k : case_indices(*fx.cases)) {
    Case c = read_case(*fx.cases, "case" + std::to_string(k));
    // One prepared cloud per distinct guidance; items index into it.
    std::vector<float> clouds;
    std::vector<int> cloud_of;
    for (int b = 0; b < c.batch(); ++b) {
      const float* gb = c.guidance.data() + b * per;
      int found = -1;
      for (size_t d = 0; d * per < clouds.size(); ++d)
        if (std::memcmp(clouds.data() + d * per, gb, per * sizeof(float)) == 0) found = int(d);
      if (found < 0) {
        found = int(clouds.size() / per);
        clouds.insert(clouds.end(), gb, gb + per);
      }
      cloud_of.push_back(found);
    }
    GuidanceCache cache = m.prepare_guidance(clouds);
    std::vector<float> out(c.out.size());
    // Two calls on the same cache: nothing in it is consumed by a forward.
    for (int rep = 0; rep < 2; ++rep) {
      m.forward(c.x, c.t, c.embeddings, cache, cloud_of, out);
      BPC_EXPECT_CLOSE("case" + std::to_string(k) + ".out (" + std::to_string(cache.clouds()) +
                           " prepared cloud(s), call " + std::to_string(rep) + ")",
                       out.data(), c.out.data(), out.size(), kTol);
    }
    ++tested;
  }
  EXPECT_GT(tested, 0);
}

TEST(InpaintEOracle, EpsOnlyOutputIsTheFirstSixChannels) {
  BPC_REQUIRE_DIR(bpc::testing::fixtures_dir() / "denoiser");
  Fixture fx;
  InpaintE m = fx.model();
  Case c = read_case(*fx.cases, "case" + std::to_string(case_indices(*fx.cases).front()));
  const int n = m.config().n_points, oc = m.config().out_channels;
  std::vector<float> eps(size_t(c.batch()) * 6 * n), ref(eps.size());
  m.forward(c.x, c.t, c.embeddings, c.guidance, eps, 6);
  for (int b = 0; b < c.batch(); ++b)
    std::memcpy(ref.data() + size_t(b) * 6 * n, c.out.data() + size_t(b) * oc * n, sizeof(float) * 6 * n);
  BPC_EXPECT_CLOSE("eps channels", eps.data(), ref.data(), eps.size(), kTol);
}

TEST(InpaintEOracle, PlainForwardMatchesUpstream) {
  BPC_REQUIRE_DIR(bpc::testing::fixtures_dir() / "denoiser");
  Fixture fx;
  InpaintE m = fx.model();
  Case c = read_case(*fx.cases, "plain", /*guided=*/false);
  std::vector<float> out(c.out.size());
  m.forward_plain(c.x, c.t, c.embeddings, out);
  BPC_EXPECT_CLOSE("plain.out", out.data(), c.out.data(), out.size(), kTol);
}

// debug.safetensors holds case 0, batch item 0, per stage.
TEST(InpaintEOracle, PerLayerDebugTensorsMatchUpstream) {
  BPC_REQUIRE_DIR(bpc::testing::fixtures_dir() / "denoiser");
  Fixture fx;
  auto dbg = weights::SafeTensorsFile::open(fx.dir / "debug.safetensors");
  InpaintE m = fx.model();
  Case c = read_case(*fx.cases, "case0");
  for (bool cached : {true, false}) {
    std::map<std::string, std::vector<float>> got;
    m.set_debug_hook([&](const std::string& name, int item, const float* d, int rows, int cols) {
      if (item == 0) got[name].assign(d, d + size_t(rows) * cols);
    });
    std::vector<float> out(c.out.size());
    if (cached)
      m.forward(c.x, c.t, c.embeddings, c.guidance, out);
    else
      m.forward_uncached(c.x, c.t, c.embeddings, c.guidance, out);
    m.set_debug_hook({});
    int compared = 0;
    for (auto& name : dbg->names()) {
      auto ref = floats(*dbg, name);
      ASSERT_TRUE(got.count(name)) << "no intermediate named " << name;
      ASSERT_EQ(got[name].size(), ref.size()) << name;
      BPC_EXPECT_CLOSE(name + (cached ? " (cached)" : " (uncached)"), got[name].data(), ref.data(), ref.size(), kTol);
      ++compared;
    }
    EXPECT_EQ(compared, int(dbg->names().size()));
  }
}

// Upstream initialisation (create_control_layers): control blocks are deep
// copies of the plain blocks, c_q1 = c_q2 = c_qkv[0:W], c_kv = c_qkv[W:3W],
// ln1_guidance = ln_1, zero_conv = 0. The guided model then equals Point-E.
TEST(InpaintEOracle, IdentityInitialisationEqualsPlainForward) {
  BPC_REQUIRE_DIR(bpc::testing::fixtures_dir() / "denoiser");
  Fixture fx;
  auto src = weights::SafeTensorsFile::open(fx.dir / "model.safetensors");
  const int w = bpc::model::test::floats(*src, "ln_pre.weight").size();
  const std::string ctrl = "backbone.ctrl_resblocks.";
  weights::SafeTensorsWriter wr;
  for (auto& name : src->names()) {
    auto info = src->info(name);
    std::vector<float> v = floats(*src, name);
    if (name.rfind(ctrl, 0) == 0) {
      const size_t dot = name.find('.', ctrl.size());
      const std::string i = name.substr(ctrl.size(), dot - ctrl.size());
      const std::string rest = name.substr(dot + 1);
      const std::string plain = "backbone.resblocks." + i + ".";
      auto rows_of_qkv = [&](const std::string& suffix, int row0, int nrows) {
        auto q = floats(*src, plain + "attn.c_qkv." + suffix);
        const size_t cols = suffix == "weight" ? size_t(w) : 1;
        return std::vector<float>(q.begin() + row0 * cols, q.begin() + (row0 + nrows) * cols);
      };
      if (rest.rfind("attn.zero_conv.", 0) == 0) {
        std::fill(v.begin(), v.end(), 0.f);
      } else if (rest == "attn.c_q1.weight" || rest == "attn.c_q2.weight") {
        v = rows_of_qkv("weight", 0, w);
      } else if (rest == "attn.c_q1.bias" || rest == "attn.c_q2.bias") {
        v = rows_of_qkv("bias", 0, w);
      } else if (rest == "attn.c_kv.weight") {
        v = rows_of_qkv("weight", w, 2 * w);
      } else if (rest == "attn.c_kv.bias") {
        v = rows_of_qkv("bias", w, 2 * w);
      } else if (rest.rfind("ln1_guidance.", 0) == 0) {
        v = floats(*src, plain + "ln_1." + rest.substr(13));
      } else {
        v = floats(*src, plain + rest);  // ln_1, ln_2, mlp.*, attn.c_proj: deep copies
      }
    }
    wr.add_f32(name, info.shape, v.data());
  }
  bpc::testing::ScratchDir dir("inpaint-e-identity");
  wr.write(dir / "identity.safetensors");
  InpaintE m = InpaintE::load(dir / "identity.safetensors", fx.options());

  Case plain = read_case(*fx.cases, "plain", /*guided=*/false);
  Case guided = read_case(*fx.cases, "case" + std::to_string(case_indices(*fx.cases).front()));
  const size_t per = size_t(m.config().in_channels) * m.config().n_points;
  std::vector<float> guidance;  // any guidance: it has no effect at initialisation
  for (int b = 0; b < plain.batch(); ++b)
    guidance.insert(guidance.end(), guided.guidance.begin() + (b % guided.batch()) * per,
                    guided.guidance.begin() + (b % guided.batch() + 1) * per);
  std::vector<float> out_guided(plain.out.size()), out_plain(plain.out.size());
  m.forward(plain.x, plain.t, plain.embeddings, guidance, out_guided);
  m.forward_plain(plain.x, plain.t, plain.embeddings, out_plain);
  BPC_EXPECT_CLOSE("identity init: guided vs plain forward", out_guided.data(), out_plain.data(),
                   out_plain.size(), 1e-6);
  BPC_EXPECT_CLOSE("identity init: guided vs upstream plain.out", out_guided.data(), plain.out.data(),
                   plain.out.size(), kTol);
}
