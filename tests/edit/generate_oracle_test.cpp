// Plain Point-E text -> point cloud against the recorded upstream run in
// fixtures/generate (docs/fidelity.md): the base model's CFG calls and the
// upsampler's calls at the stored steps, then both stages end to end with
// the recorded draws replayed, per step (predictor inputs) and at the output.
// Prompts, sizes, steps and settings come from the fixture files.
#include "blendedpc/edit/generate.hpp"

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "blendedpc/core/fileutil.hpp"
#include "blendedpc/diffusion/noise.hpp"
#include "blendedpc/model/pointe_base.hpp"
#include "blendedpc/weights/safetensors.hpp"
#include "testing/testing.hpp"

using namespace bpc;
namespace fs = std::filesystem;

namespace {

fs::path gen_dir() { return bpc::testing::fixtures_dir() / "generate"; }

std::vector<float> floats(const weights::SafeTensorsFile& f, const std::string& name) {
  auto t = f.floats(name);
  return {t.data, t.data + t.numel()};
}
std::vector<int> ints(const weights::SafeTensorsFile& f, const std::string& name) {
  auto v = f.ints(name);
  return {v.begin(), v.end()};
}

struct Models {
  nlohmann::json json;
  model::InpaintE base;
  model::Upsampler up;
};

Models load_models() {
  auto j = nlohmann::json::parse(read_file_text(gen_dir() / "fixture.json"));
  const auto& mc = j["config"]["models"];
  model::LoadOptions bo;
  bo.check_kind = false;
  bo.heads = mc["base"]["heads"].get<int>();
  bo.n_points = mc["base"]["n_ctx"].get<int>();
  bo.max_batch = 2;
  model::LoadOptions uo;
  uo.check_kind = false;
  uo.heads = mc["upsampler"]["heads"].get<int>();
  uo.n_points = mc["upsampler"]["n_ctx"].get<int>();
  uo.cond_points = mc["upsampler"]["cond_ctx"].get<int>();
  uo.max_batch = 1;
  return {j, model::load_pointe_base(gen_dir() / "base_model.safetensors", bo),
          model::Upsampler::load(gen_dir() / "upsampler_model.safetensors", uo)};
}

}  // namespace

TEST(GenerateOracle, ModelCallsMatchUpstream) {
  BPC_REQUIRE_DIR(gen_dir());
  Models m = load_models();
  auto calls = weights::SafeTensorsFile::open(gen_dir() / "calls.safetensors");
  auto sampler = weights::SafeTensorsFile::open(gen_dir() / "sampler.safetensors");
  int checked = 0;
  for (const auto& name : calls->names()) {
    const std::string suffix = ".x_in";
    if (name.size() < suffix.size() || name.compare(name.size() - suffix.size(), suffix.size(), suffix) != 0) continue;
    const std::string p = name.substr(0, name.size() - suffix.size());
    const std::string prompt = p.substr(0, p.find('.'));
    auto x = floats(*calls, p + ".x_in");
    auto t = ints(*calls, p + ".t");
    auto ref = floats(*calls, p + ".out");
    std::vector<float> out(ref.size());
    if (p.find(".base.") != std::string::npos) {
      auto emb = floats(*sampler, prompt + ".base.model_embeddings");  // [text, 0]
      m.base.forward_plain(x, t, emb, out);
    } else {
      m.up.forward(x, t, floats(*calls, p + ".low_res"), out);
    }
    BPC_EXPECT_CLOSE(p + ".out", out.data(), ref.data(), ref.size(), 1e-4);
    ++checked;
  }
  EXPECT_GT(checked, 0);
}

TEST(GenerateOracle, BothStagesWithRecordedNoiseMatchUpstream) {
  BPC_REQUIRE_DIR(gen_dir());
  Models m = load_models();
  auto sampler = weights::SafeTensorsFile::open(gen_dir() / "sampler.safetensors");
  auto steps = weights::SafeTensorsFile::open(gen_dir() / "steps.safetensors");
  auto record = std::make_shared<diffusion::NoiseRecord>(
      diffusion::NoiseRecord::load(gen_dir() / "noise.safetensors", gen_dir() / "fixture.json"));
  const auto& sc = m.json["config"]["sampler"];
  const int prompts = int(m.json["config"]["prompts"].size());
  ASSERT_GT(prompts, 0);
  for (int k = 0; k < prompts; ++k) {
    const std::string p = "p" + std::to_string(k);
    SCOPED_TRACE(p);
    edit::TextToCloudOptions o;
    o.run = p;
    o.guidance_scale = sc["guidance_scale"][0].get<double>();
    o.steps = sc["karras_steps"][0].get<int>();
    o.upsample_steps = sc["karras_steps"][1].get<int>();
    o.base_sigmas = floats(*sampler, "sigmas." + p + ".base");
    o.upsampler_sigmas = floats(*sampler, "sigmas." + p + ".upsampler");
    diffusion::ReplayNoise noise(record, diffusion::ReplayOrder::by_role);
    auto text = floats(*sampler, p + ".text_embedding");
    // predictor inputs of every base step, recorded upstream after the churn
    auto pred_x = floats(*steps, p + ".base.pred_x");
    const size_t per = pred_x.size() / size_t(o.steps);
    double worst_step = 0;
    int seen = 0;
    auto observe = [&](const diffusion::DenoiseCall& c) {
      if (c.corrector) return;
      auto st = bpc::testing::compare(c.x, pred_x.data() + size_t(c.step) * per, per, 1e-4);
      worst_step = std::max(worst_step, st.max_abs / std::max(1.0, st.max_ref));
      ++seen;
    };
    edit::TextToCloud r = edit::sample_text_to_cloud(m.base, &m.up, text, noise, o, {}, observe);
    EXPECT_EQ(seen, o.steps);
    std::printf("[ parity ] %s base predictor inputs, 64 steps: worst max|d| / max(1, |ref|) = %.3e\n", p.c_str(),
                worst_step);
    EXPECT_LE(worst_step, 1e-4);
    auto ref = floats(*sampler, p + ".samples");
    ASSERT_EQ(r.samples.size(), ref.size());
    // xyz and RGB (0..255) apart, so the colours' range does not loosen the coordinates
    const size_t half = ref.size() / 2;
    BPC_EXPECT_CLOSE(p + ".samples xyz (base | upsampled)", r.samples.data(), ref.data(), half, 1e-4);
    BPC_EXPECT_CLOSE(p + ".samples RGB (base | upsampled)", r.samples.data() + half, ref.data() + half, half, 1e-4);
    EXPECT_EQ(r.base_calls, 2 * o.steps - 1);
    EXPECT_EQ(r.upsampler_calls, 2 * o.upsample_steps - 1);
  }
}
