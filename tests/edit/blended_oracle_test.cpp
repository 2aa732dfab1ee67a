// The whole BlendedPC flow (copy run, edit run with blending, upsampling)
// against fixtures/sampler: the official code's run on a real ShapeTalk chair
// with every random draw recorded. Replaying those draws must reproduce the
// per-step states, the predictor calls and the final samples.
#include <cmath>
#include <map>
#include <nlohmann/json.hpp>

#include "blendedpc/core/fileutil.hpp"
#include "blendedpc/diffusion/noise.hpp"
#include "blendedpc/edit/blended.hpp"
#include "testing/testing.hpp"

using namespace bpc;
namespace fs = std::filesystem;

namespace {

struct SamplerFixture {
  fs::path root, dir;
  nlohmann::json desc;
  std::shared_ptr<weights::SafeTensorsFile> sampler, steps;
  std::unique_ptr<model::InpaintE> base;
  std::unique_ptr<model::Upsampler> up;
  bool load() {
    root = bpc::testing::fixtures_dir();
    dir = root / "sampler";
    if (!fs::is_directory(dir)) return false;
    desc = nlohmann::json::parse(read_file_text(dir / "fixture.json"));
    sampler = weights::SafeTensorsFile::open(dir / "sampler.safetensors");
    steps = weights::SafeTensorsFile::open(dir / "steps.safetensors");
    model::LoadOptions lo;
    lo.check_kind = false;
    lo.heads = desc["config"]["models"]["denoiser"]["heads"].get<int>();
    base = std::make_unique<model::InpaintE>(model::InpaintE::load(root / "denoiser" / "model.safetensors", lo));
    lo.heads = desc["config"]["models"]["upsampler"]["heads"].get<int>();
    up = std::make_unique<model::Upsampler>(model::Upsampler::load(root / "upsampler" / "model.safetensors", lo));
    return true;
  }
  std::vector<float> vec(const std::shared_ptr<weights::SafeTensorsFile>& f, const std::string& name) {
    auto t = f->floats(name);
    return std::vector<float>(t.data, t.data + t.numel());
  }
};

// Records predictor (first) calls by step: input x and den.
struct CallLog {
  std::map<int, std::pair<std::vector<float>, std::vector<float>>> pred, corr;
  diffusion::DenoiseObserver observer(size_t sz) {
    return [this, sz](const diffusion::DenoiseCall& c) {
      auto& m = c.corrector ? corr : pred;
      m[c.step] = {std::vector<float>(c.x, c.x + sz), std::vector<float>(c.den, c.den + sz)};
    };
  }
};

}  // namespace

TEST(BlendedEditOracle, ReplayedRunReproducesTheOfficialCopyAndEditRuns) {
  SamplerFixture fx;
  if (!fx.load()) GTEST_SKIP() << "fixtures absent";
  const auto& sp = fx.desc["config"]["sampler"];
  const auto& spice = fx.desc["config"]["spice"];
  const int n = fx.base->config().n_points;
  const size_t sz = size_t(6) * n;
  auto texts = fx.sampler->floats("input.text_embeddings");  // [2, 768]: copy, edit
  const int d = int(texts.shape[1]);

  edit::EditInputs in;
  in.full_guidance = fx.vec(fx.sampler, "input.full_latents");
  for (auto i : fx.sampler->ints("input.part_indices")) in.part_indices.push_back(int(i));
  in.copy_text.assign(texts.data, texts.data + d);
  in.edit_text.assign(texts.data + d, texts.data + 2 * d);

  edit::EditOptions opt;
  opt.steps = spice["karras_steps"][0].get<int>();
  opt.t_r = opt.steps - sp["transition_timestep"].get<int>();
  opt.guidance_scale = spice["guidance_scale"][0].get<double>();
  opt.upsample_steps = spice["karras_steps"][1].get<int>();
  opt.upsample_copy = false;  // the copy run's upsampling is checked on its own below
  opt.keep_copy_trajectory = true;
  CallLog copy_log, edit_log;
  opt.on_copy_denoise = copy_log.observer(sz);
  opt.on_edit_denoise = edit_log.observer(sz);

  auto record = std::make_shared<diffusion::NoiseRecord>(
      diffusion::NoiseRecord::load(fx.dir / "noise.safetensors", fx.dir / "fixture.json"));
  diffusion::ReplayNoise noise(record, diffusion::ReplayOrder::by_role);
  edit::EditResult r = edit::run_edit({fx.base.get(), fx.up.get()}, in, opt, noise);

  // The masked guidance is the official one.
  auto masked_ref = fx.vec(fx.sampler, "input.masked_latents");
  BPC_EXPECT_CLOSE("input.masked_latents", r.masked.data(), masked_ref.data(), sz, 0.0);
  EXPECT_EQ(r.transition_step, sp["transition_timestep"].get<int>());

  // Copy trajectory, every step.
  auto xpost = fx.steps->floats("copy.base.x_post");
  ASSERT_EQ(int(r.copy_trajectory.size()), int(xpost.shape[0]));
  double worst = 0;
  for (size_t i = 0; i < r.copy_trajectory.size(); ++i) {
    auto st = bpc::testing::compare(r.copy_trajectory[i].data(), xpost.data + i * sz, sz, 1e-3);
    worst = std::max(worst, st.max_abs / st.bound);
    EXPECT_LE(st.max_abs, st.bound) << "copy x_post step " << i << " max|d| " << st.max_abs;
  }
  std::printf("[ parity ] copy.base.x_post (all %zu steps)      worst max|d| / bound = %.3g (bound 1e-3*max(1,|ref|))\n",
              r.copy_trajectory.size(), worst);

  // Predictor / corrector calls at the recorded steps (both runs).
  for (const char* run : {"copy", "edit"}) {
    CallLog& log = std::string(run) == "copy" ? copy_log : edit_log;
    for (const char* kind : {"pred", "corr"}) {
      std::string pre = std::string(run) + ".base." + kind;
      auto stepsv = fx.steps->ints(pre + "_steps");
      auto xs = fx.steps->floats(pre + "_x");
      auto outs = fx.steps->floats(pre + "_out");
      auto& m = std::string(kind) == "pred" ? log.pred : log.corr;
      for (size_t k = 0; k < stepsv.size(); ++k) {
        int s = int(stepsv[k]);
        if (!m.count(s)) {
          // The edit pass starts at τ: earlier steps are the copy's (the fixture says so).
          EXPECT_LT(s, r.transition_step) << pre << " step " << s << " not run";
          continue;
        }
        BPC_EXPECT_CLOSE(pre + "_x step " + std::to_string(s), m[s].first.data(), xs.data + k * sz, sz, 1e-3);
        BPC_EXPECT_CLOSE(pre + "_out step " + std::to_string(s), m[s].second.data(), outs.data + k * sz, sz, 1e-3);
      }
    }
  }

  // Final samples [1, 6, 4096] of both runs (unscaled: RGB up to 255).
  auto edit_ref = fx.vec(fx.sampler, "edit.samples");
  ASSERT_EQ(r.samples.size(), edit_ref.size());
  BPC_EXPECT_CLOSE("edit.samples", r.samples.data(), edit_ref.data(), edit_ref.size(), 1e-3);
  // output_to_point_clouds of the samples: coords and rounded colours.
  const int total = int(edit_ref.size() / 6);
  auto pc = edit::output_to_point_cloud(r.samples, total);
  auto pc_coords = fx.sampler->floats("edit.pc_coords"), pc_rgb = fx.sampler->floats("edit.pc_rgb");
  BPC_EXPECT_CLOSE("edit.pc_coords", pc.coords.data(), pc_coords.data, size_t(3) * total, 1e-3);
  int rgb_off = 0;
  for (int i = 0; i < 3 * total; ++i)
    if (std::fabs(pc.rgb.data()[i] - pc_rgb.data[i]) > 1.5f / 255.f) ++rgb_off;
  std::printf("[ parity ] edit.pc_rgb: %d of %d values differ by more than one step of 1/255\n", rgb_off, 3 * total);
  EXPECT_EQ(rgb_off, 0);
  // The copy run's base output is the first N points of its samples.
  auto copy_ref = fx.vec(fx.sampler, "copy.samples");
  const int tot = int(copy_ref.size() / 6);
  std::vector<float> copy_base_ref(sz);
  for (int c = 0; c < 6; ++c)
    std::copy(copy_ref.begin() + size_t(c) * tot, copy_ref.begin() + size_t(c) * tot + n, copy_base_ref.begin() + size_t(c) * n);
  BPC_EXPECT_CLOSE("copy base (samples[:, :, :N])", r.copy_base.data(), copy_base_ref.data(), sz, 1e-3);
  // Coordinates alone, relative to their own scale.
  BPC_EXPECT_CLOSE("edit.samples xyz", r.samples.data(), edit_ref.data(), size_t(3) * total, 1e-3);
  EXPECT_EQ(r.base_calls, fx.desc["n_denoiser_calls"]["copy.base"].get<int64_t>() +
                              2 * (opt.steps - r.transition_step) - 1);
}

// The copy run's upsampler stage, from its recorded base output, with its own recorded draws.
TEST(BlendedEditOracle, CopyRunUpsamplingFromItsBaseOutput) {
  SamplerFixture fx;
  if (!fx.load()) GTEST_SKIP() << "fixtures absent";
  const int n = fx.up->config().cond_points;
  auto copy_ref = fx.vec(fx.sampler, "copy.samples");
  const int tot = int(copy_ref.size() / 6);
  std::vector<float> base(size_t(6) * n);
  for (int c = 0; c < 6; ++c)
    std::copy(copy_ref.begin() + size_t(c) * tot, copy_ref.begin() + size_t(c) * tot + n, base.begin() + size_t(c) * n);
  auto record = std::make_shared<diffusion::NoiseRecord>(
      diffusion::NoiseRecord::load(fx.dir / "noise.safetensors", fx.dir / "fixture.json"));
  diffusion::ReplayNoise noise(record, diffusion::ReplayOrder::by_role);
  int64_t calls = 0;
  auto out = edit::upsample(*fx.up, base, "copy", noise, fx.desc["config"]["spice"]["karras_steps"][1].get<int>(), {}, &calls);
  ASSERT_EQ(out.size(), copy_ref.size());
  BPC_EXPECT_CLOSE("copy.samples", out.data(), copy_ref.data(), out.size(), 1e-3);
  EXPECT_EQ(calls, fx.desc["n_denoiser_calls"]["copy.upsampler"].get<int64_t>());
}
