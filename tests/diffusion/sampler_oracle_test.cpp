// The sampler against the official run recorded in fixtures/sampler/
// (docs/fidelity.md): Karras sigmas, the t of every denoiser call, the Heun
// step algebra on recorded states and denoiser outputs (no network), the
// blending rule of the edit run, and replay of the recorded draws.
// Every size, run, stage, step list and setting comes from the fixture files.
#include <gtest/gtest.h>

#include <bit>
#include <cmath>
#include <cstring>
#include <map>
#include <optional>

#include "blendedpc/core/error.hpp"
#include "blendedpc/core/fileutil.hpp"
#include "blendedpc/diffusion/noise.hpp"
#include "blendedpc/diffusion/sampler.hpp"
#include "blendedpc/weights/safetensors.hpp"
#include "testing/testing.hpp"

using namespace bpc::diffusion;
namespace fs = std::filesystem;
using bpc::weights::SafeTensorsFile;

namespace {

struct Fixture {
  fs::path dir;
  nlohmann::json json;
  std::shared_ptr<SafeTensorsFile> sampler, steps;
  std::shared_ptr<const NoiseRecord> noise;
  // (run, stage) pairs, from the sigmas.<run>.<stage> tensors.
  std::vector<std::pair<std::string, std::string>> stages;

  static Fixture load(const fs::path& dir) {
    Fixture f;
    f.dir = dir;
    f.json = nlohmann::json::parse(bpc::read_file_text(dir / "fixture.json"));
    f.sampler = SafeTensorsFile::open(dir / "sampler.safetensors");
    f.steps = SafeTensorsFile::open(dir / "steps.safetensors");
    f.noise = std::make_shared<NoiseRecord>(
        NoiseRecord::load(dir / "noise.safetensors", dir / "fixture.json"));
    for (const std::string& name : f.sampler->names()) {
      if (name.rfind("sigmas.", 0) != 0) continue;
      std::string rest = name.substr(7);
      size_t dot = rest.find('.');
      f.stages.emplace_back(rest.substr(0, dot), rest.substr(dot + 1));
    }
    return f;
  }

  // StageConfig from fixture.json config.spice; stage k = 0 base, 1 upsampler.
  StageConfig config(const std::string& stage) const {
    const nlohmann::json& sp = json.at("config").at("spice");
    const int k = stage == "base" ? 0 : 1;
    StageConfig c = k == 0 ? StageConfig::base() : StageConfig::upsampler();  // schedule kind
    c.stage = stage;
    c.steps = sp.at("karras_steps").at(k).get<int>();
    c.sigma_min = sp.at("sigma_min").at(k).get<double>();
    c.sigma_max = sp.at("sigma_max").at(k).get<double>();
    c.s_churn = sp.at("s_churn").at(k).get<double>();
    c.guidance_scale = sp.at("guidance_scale").at(k).get<double>();
    c.rho = sp.at("rho").get<double>();
    c.s_tmin = sp.at("s_tmin").get<double>();
    const nlohmann::json& tmax = sp.at("s_tmax");
    c.s_tmax = tmax.is_string() ? std::stod(tmax.get<std::string>()) : tmax.get<double>();
    c.s_noise = sp.at("s_noise").get<double>();
    c.clip_denoised = sp.at("clip_denoised").get<bool>();
    return c;
  }

  int num_points(const std::string& run, const std::string& stage) const {
    for (const NoiseDraw& d : noise->draws)
      if (d.role.stage == stage && (d.role.run == run || stage == "base")) return static_cast<int>(d.shape.back());
    ADD_FAILURE() << "no draw for " << run << "/" << stage;
    return 0;
  }

  // The edit run's base stage loads the copy's x_T and eps (BlendedPC's blending cache); any
  // run without draws of its own for a stage replays the copy's.
  std::string noise_run(const std::string& run, const std::string& stage) const {
    return noise->find(NoiseRole::x_T(run, stage)) ? run : "copy";
  }
};

fs::path sampler_dir() { return bpc::testing::fixtures_dir() / "sampler"; }

// Counts max ulp distance between two float arrays.
int64_t max_ulps(const float* a, const float* b, size_t n, size_t* differing) {
  int64_t worst = 0;
  *differing = 0;
  for (size_t i = 0; i < n; ++i) {
    int64_t d = std::llabs(static_cast<int64_t>(std::bit_cast<int32_t>(a[i])) -
                           static_cast<int64_t>(std::bit_cast<int32_t>(b[i])));
    if (d) ++*differing;
    worst = std::max(worst, d);
  }
  return worst;
}

// A network stand-in that records the t of each call; eps = 0.
class TimestepRecorder : public EpsModel {
 public:
  explicit TimestepRecorder(int n) : n_(n) {}
  int num_points() const override { return n_; }
  void predict_eps(const float*, int64_t t, float* ec, float* eu) override {
    ts.push_back(t);
    guided.push_back(eu != nullptr);
    std::fill(ec, ec + kChannels * n_, 0.0f);
    if (eu) std::fill(eu, eu + kChannels * n_, 0.0f);
  }
  std::vector<int64_t> ts;
  std::vector<bool> guided;

 private:
  int n_;
};

// Returns recorded guided den values: `pred` for the predictor call, `corr`
// for the corrector (zeros when that value is not recorded).
class RecordedDenoiser : public Denoiser {
 public:
  explicit RecordedDenoiser(size_t size) : size_(size) {}
  const float* pred = nullptr;
  const float* corr = nullptr;
  int calls = 0;
  void denoise(const float*, float, float* den) override {
    const float* src = calls++ == 0 ? pred : corr;
    if (src)
      std::memcpy(den, src, size_ * sizeof(float));
    else
      std::fill(den, den + size_, 0.0f);
  }

 private:
  size_t size_;
};

}  // namespace

TEST(SamplerOracle, KarrasSigmasMatchFixtureWithinOneUlp) {
  BPC_REQUIRE_DIR(sampler_dir());
  Fixture f = Fixture::load(sampler_dir());
  ASSERT_FALSE(f.stages.empty());
  for (auto& [run, stage] : f.stages) {
    StageConfig c = f.config(stage);
    auto ref = f.sampler->floats("sigmas." + run + "." + stage, {c.steps + 1});
    auto ours = karras_sigmas(c.steps, c.sigma_min, c.sigma_max, c.rho);
    size_t differing = 0;
    int64_t ulps = max_ulps(ours.data(), ref.data, ours.size(), &differing);
    std::printf("[ error ] sigmas.%s.%s: %zu of %zu entries differ, max %lld ulp\n", run.c_str(),
                stage.c_str(), differing, ours.size(), static_cast<long long>(ulps));
    EXPECT_LE(ulps, 1) << run << "." << stage;
    EXPECT_EQ(ours.back(), 0.0f);
    EXPECT_EQ(ref.data[c.steps], 0.0f);
  }
}

TEST(SamplerOracle, EveryDenoiserCallSeesTheRecordedTimestep) {
  BPC_REQUIRE_DIR(sampler_dir());
  Fixture f = Fixture::load(sampler_dir());
  for (auto& [run, stage] : f.stages) {
    StageConfig c = f.config(stage);
    const std::string key = "timesteps." + run + "." + stage;
    const auto& info = f.sampler->info(key);
    ASSERT_EQ(info.shape.size(), 2u) << key;
    const int64_t calls = info.shape[0], b_internal = info.shape[1];
    std::vector<int64_t> ref = f.sampler->ints(key);

    TimestepRecorder model(f.num_points(run, stage));
    SeededNoise noise(1);  // t depends on the sigmas only
    SampleOptions opt;
    opt.run = run;
    StageResult r = sample_stage(model, noise, c, opt);
    ASSERT_EQ(static_cast<int64_t>(model.ts.size()), calls) << key;
    EXPECT_EQ(r.denoiser_calls, calls);
    const std::string calls_key = run + "." + stage;
    if (f.json.contains("n_denoiser_calls") && f.json["n_denoiser_calls"].contains(calls_key)) {
      EXPECT_EQ(r.denoiser_calls, f.json["n_denoiser_calls"][calls_key].get<int64_t>());
    }
    // B_internal = 2 exactly when the stage is guided (both halves see the same t).
    for (size_t k = 0; k < model.guided.size(); ++k) EXPECT_EQ(model.guided[k], b_internal == 2);
    int mismatches = 0;
    for (int64_t k = 0; k < calls; ++k)
      for (int64_t b = 0; b < b_internal; ++b)
        if (model.ts[k] != ref[k * b_internal + b]) {
          if (++mismatches <= 5)
            ADD_FAILURE() << key << " call " << k << ": t = " << model.ts[k] << ", recorded "
                          << ref[k * b_internal + b];
        }
    std::printf("[ exact ] %s: %lld calls, %d t mismatches\n", key.c_str(),
                static_cast<long long>(calls), mismatches);
  }
}

// Steps of the recorded runs, one at a time through HeunSampler::step with the
// recorded den values: the predictor input (after churn), the corrector input
// x + d·dt, the state after the step, and for the edit run the state after the
// blending rule (i < τ: the copy's state; i ≥ τ: kept points pinned to it).
TEST(SamplerOracle, HeunStepsReproduceRecordedStatesFromRecordedDenoiserOutputs) {
  BPC_REQUIRE_DIR(sampler_dir());
  Fixture f = Fixture::load(sampler_dir());
  const double rel = 1e-5;
  const int tau = f.json.at("config").at("sampler").at("transition_timestep").get<int>();
  const std::vector<int64_t> kept = f.sampler->ints("input.masked_indices");
  int checked = 0;
  for (auto& [run, stage] : f.stages) {
    const std::string p = run + "." + stage + ".";
    if (!f.steps->has(p + "pred_steps")) continue;
    StageConfig c = f.config(stage);
    const int n = f.num_points(run, stage);
    const size_t size = static_cast<size_t>(kChannels) * n;
    HeunSampler sampler(c, n);
    ReplayNoise noise(f.noise, ReplayOrder::by_role, f.noise_run(run, stage));

    // Recorded rows by step: the call's input x and its guided den.
    struct Rows {
      std::map<int, const float*> x, out;
      bool has(int i) const { return x.count(i) != 0; }
    };
    auto rows = [&](const std::string& what) {
      Rows r;
      if (!f.steps->has(p + what + "_steps")) return r;
      std::vector<int64_t> st = f.steps->ints(p + what + "_steps");
      const int64_t s = static_cast<int64_t>(st.size());
      auto x = f.steps->floats(p + what + "_x", {s, kChannels, n});
      auto out = f.steps->floats(p + what + "_out", {s, kChannels, n});
      for (int64_t k = 0; k < s; ++k) {
        r.x[static_cast<int>(st[k])] = x.data + k * size;
        r.out[static_cast<int>(st[k])] = out.data + k * size;
      }
      return r;
    };
    const Rows pred = rows("pred"), corr = rows("corr");
    // The copy run's state after every step, when recorded (base stage).
    const float* copy_post = nullptr;
    const std::string post_key = "copy." + stage + ".x_post";
    if (f.steps->has(post_key)) copy_post = f.steps->floats(post_key, {c.steps, kChannels, n}).data;
    const bool blended = run == "edit" && copy_post;

    std::vector<float> x_T(size);
    noise.randn(x_T.data(), size, NoiseRole::x_T(run, stage));
    for (auto& v : x_T) v = v * static_cast<float>(c.sigma_max);

    std::optional<std::vector<float>> state = x_T;  // the state before step i, when known
    std::vector<float> eps(size);
    for (int i = 0; i < c.steps; ++i) {
      // Recorded state before step i: the copy's own trajectory, or the edit's
      // while it still equals the copy's (steps 0..τ).
      if (i > 0 && copy_post && (run == "copy" || i <= tau))
        state.emplace(copy_post + (i - 1) * size, copy_post + i * size);
      const bool has_pred = pred.has(i);
      if (sampler.gamma(i) > 0) {
        noise.randn(eps.data(), size, NoiseRole::eps(run, stage, i));
      } else {
        noise.skip(size, NoiseRole::eps(run, stage, i));
      }
      if (!state || !has_pred) {
        state.reset();
        continue;
      }

      RecordedDenoiser den(size);
      den.pred = pred.out.at(i);
      den.corr = corr.has(i) ? corr.out.at(i) : nullptr;
      std::vector<float> x_pred, x_corr;
      auto obs = [&](const DenoiseCall& call) {
        (call.corrector ? x_corr : x_pred).assign(call.x, call.x + size);
      };
      std::vector<float> x = *state;
      sampler.step(den, i, x.data(), eps.data(), obs);
      const std::string at = run + "." + stage + " step " + std::to_string(i);
      BPC_EXPECT_CLOSE(at + " pred_x", x_pred.data(), pred.x.at(i), size, rel);
      ++checked;
      const bool last = sampler.sigmas()[i + 1] == 0.0f;
      if (corr.has(i)) {
        ASSERT_EQ(x_corr.size(), size);
        BPC_EXPECT_CLOSE(at + " corr_x", x_corr.data(), corr.x.at(i), size, rel);
        ++checked;
      }
      if (!last && !corr.has(i)) {
        state.reset();  // the corrector's output is not recorded: state unknown
        continue;
      }
      if (run == "copy" && copy_post) {
        BPC_EXPECT_CLOSE(at + " x_post", x.data(), copy_post + i * size, size, rel);
        ++checked;
      }
      if (blended) {
        // The blending rule after step i, then it is the state before step i+1.
        const float* cp = copy_post + i * size;
        if (i < tau) {
          x.assign(cp, cp + size);
        } else {
          for (int ch = 0; ch < kChannels; ++ch)
            for (int64_t k : kept) x[ch * n + k] = cp[ch * n + k];
        }
      }
      state = std::move(x);
    }
  }
  std::printf("[ info  ] %d recorded tensors reproduced\n", checked);
  EXPECT_GT(checked, 0);
}

TEST(SamplerOracle, ReplayYieldsTheRecordedDrawsInOrder) {
  BPC_REQUIRE_DIR(sampler_dir());
  Fixture f = Fixture::load(sampler_dir());
  auto file = SafeTensorsFile::open(sampler_dir() / "noise.safetensors");
  const nlohmann::json& draws = f.json.at("draws");
  ASSERT_EQ(f.noise->draws.size(), draws.size());
  ReplayNoise replay(f.noise, ReplayOrder::sequential);
  size_t with_values = 0, placeholders = 0;
  std::vector<float> buf;
  for (size_t k = 0; k < draws.size(); ++k) {
    const nlohmann::json& e = draws[k];
    NoiseRole role{e.at("run").get<std::string>(), e.at("stage").get<std::string>(),
                   e.at("role").get<std::string>()};
    int64_t numel = 1;
    for (auto d : e.at("shape")) numel *= d.get<int64_t>();
    buf.assign(numel, 0.0f);
    if (e.at("tensor").is_null()) {
      replay.skip(numel, role);
      ++placeholders;
      continue;
    }
    replay.randn(buf.data(), numel, role);
    auto ref = file->floats(e.at("tensor").get<std::string>());
    ASSERT_EQ(ref.numel(), numel);
    EXPECT_EQ(std::memcmp(buf.data(), ref.data, numel * sizeof(float)), 0) << "draw " << k;
    ++with_values;
  }
  EXPECT_EQ(replay.consumed(), draws.size());
  std::printf("[ exact ] %zu draws replayed bit for bit, %zu placeholders consumed\n", with_values,
              placeholders);
  // One more draw than recorded is an error that says so.
  EXPECT_THROW(replay.skip(1, NoiseRole::x_T("copy", "base")), bpc::InputError);
  // A placeholder cannot supply values.
  for (const NoiseDraw& d : f.noise->draws)
    if (!d.has_values()) {
      ReplayNoise by_role(f.noise);
      buf.assign(d.numel(), 0.0f);
      EXPECT_THROW(by_role.randn(buf.data(), buf.size(), d.role), bpc::InputError);
      break;
    }
}

TEST(SamplerOracle, RecordedNoiseRoundTripsThroughOurFileLayout) {
  BPC_REQUIRE_DIR(sampler_dir());
  Fixture f = Fixture::load(sampler_dir());
  bpc::testing::ScratchDir tmp("diffusion-noise");
  f.noise->save(tmp / "noise.safetensors");
  NoiseRecord back = NoiseRecord::load(tmp / "noise.safetensors");  // list from __metadata__
  ASSERT_EQ(back.draws.size(), f.noise->draws.size());
  for (size_t k = 0; k < back.draws.size(); ++k) {
    const NoiseDraw &a = back.draws[k], &b = f.noise->draws[k];
    EXPECT_EQ(a.role, b.role) << k;
    EXPECT_EQ(a.shape, b.shape) << k;
    EXPECT_EQ(a.used, b.used) << k;
    EXPECT_EQ(a.values, b.values) << k;
  }
}
