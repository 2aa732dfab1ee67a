// The Point-E upsampler against fixtures/upsampler (docs/fidelity.md): every case,
// with the 256 identical grid tokens carried as one token of weight 256.
#include "blendedpc/model/upsampler.hpp"
#include "model_test_util.hpp"
#include "testing/testing.hpp"

using namespace bpc;
using namespace bpc::model;
using bpc::model::test::floats;
using bpc::model::test::ints;

TEST(UpsamplerOracle, EveryCaseMatchesUpstream) {
  const auto dir = bpc::testing::fixtures_dir() / "upsampler";
  BPC_REQUIRE_DIR(dir);
  auto cfg = test::read_json(dir / "fixture.json")["config"];
  LoadOptions o;
  o.check_kind = false;
  o.heads = cfg["heads"].get<int>();
  o.n_points = cfg["n_ctx"].get<int>();
  o.cond_points = cfg["cond_ctx"].get<int>();
  Upsampler m = Upsampler::load(dir / "model.safetensors", o);
  EXPECT_EQ(m.config().width, cfg["width"].get<int>());
  EXPECT_EQ(m.config().layers, cfg["layers"].get<int>());
  EXPECT_EQ(m.config().tokens(), cfg["backbone_n_ctx"].get<int>());
  auto cases = weights::SafeTensorsFile::open(dir / "cases.safetensors");
  auto ks = test::case_indices(*cases);
  ASSERT_FALSE(ks.empty());
  for (int k : ks) {
    const std::string p = "case" + std::to_string(k);
    auto x = floats(*cases, p + ".x");
    auto t = ints(*cases, p + ".t");
    auto low_res = floats(*cases, p + ".low_res");
    auto ref = floats(*cases, p + ".out");
    std::vector<float> out(ref.size());
    m.forward(x, t, low_res, out);
    BPC_EXPECT_CLOSE(p + ".out", out.data(), ref.data(), out.size(), 1e-4);
  }
}
