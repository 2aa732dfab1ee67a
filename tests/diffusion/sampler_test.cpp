// The sampler with stand-in networks: CFG arithmetic and clamping, the call
// count, "a stage returns its last den", hooks, starting at step τ, noise use.
#include "blendedpc/diffusion/sampler.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "blendedpc/core/error.hpp"

using namespace bpc::diffusion;

namespace {

// eps = alpha·x_in + beta per branch (constants), records every call's t.
class AffineEps : public EpsModel {
 public:
  AffineEps(int n, float ac, float bc, float au, float bu) : n_(n), ac_(ac), bc_(bc), au_(au), bu_(bu) {}
  int num_points() const override { return n_; }
  void predict_eps(const float* x, int64_t t, float* ec, float* eu) override {
    ts.push_back(t);
    uncond_requested.push_back(eu != nullptr);
    for (int k = 0; k < kChannels * n_; ++k) {
      ec[k] = ac_ * x[k] + bc_;
      if (eu) eu[k] = au_ * x[k] + bu_;
    }
  }
  std::vector<int64_t> ts;
  std::vector<bool> uncond_requested;

 private:
  int n_;
  float ac_, bc_, au_, bu_;
};

// A smooth pure function of (x_in, t), different per branch: a deterministic
// "network" for trajectory tests.
class SmoothEps : public EpsModel {
 public:
  explicit SmoothEps(int n) : n_(n) {}
  int num_points() const override { return n_; }
  void predict_eps(const float* x, int64_t t, float* ec, float* eu) override {
    ++calls;
    const float s = 0.5f + 0.25f * std::sin(0.01f * static_cast<float>(t));
    for (int k = 0; k < kChannels * n_; ++k) {
      ec[k] = std::tanh(x[k]) * s + 0.01f * static_cast<float>(k % 7);
      if (eu) eu[k] = std::tanh(0.9f * x[k]) * s;
    }
  }
  int calls = 0;

 private:
  int n_;
};

StageConfig small_config(int steps = 8) {
  StageConfig c = StageConfig::base();
  c.steps = steps;
  return c;
}

}  // namespace

TEST(Denoiser, GuidedCombinesClampedBranchesOnX0AndDoesNotReclamp) {
  // x = 0 so x_in = 0 and x0 = -B_t·eps: eps_c = -1000 gives x0_c = +1 after
  // the clamp, eps_u = +1000 gives x0_u = -1; den = -1 + 3·(1 − (−1)) = 5.
  const int n = 3;
  AffineEps model(n, 0, -1000, 0, 1000);
  Schedule s = Schedule::make(ScheduleKind::cosine);
  GaussianToKarrasDenoiser d(model, s, 3.0, true);
  std::vector<float> x(kChannels * n, 0.0f), den(kChannels * n);
  d.denoise(x.data(), 5.0f, den.data());
  for (float v : den) EXPECT_EQ(v, 5.0f);
  EXPECT_TRUE(model.uncond_requested.back());
  EXPECT_EQ(d.calls(), 1);
  EXPECT_EQ(d.last_t(), s.sigma_to_t(5.0f));
}

TEST(Denoiser, X0UsesContinuousSigmaForInputAndIntegerTForCoefficients) {
  const int n = 2;
  AffineEps model(n, 0.5f, 0.1f, -0.25f, 0.2f);
  Schedule s = Schedule::make(ScheduleKind::cosine);
  GaussianToKarrasDenoiser d(model, s, 3.0, false);  // no clamp: the raw algebra
  std::vector<float> x(kChannels * n), den(kChannels * n);
  for (int k = 0; k < kChannels * n; ++k) x[k] = 0.3f * (k - 5);
  const float sigma = 2.5f;
  d.denoise(x.data(), sigma, den.data());
  const int64_t t = s.sigma_to_t(sigma);
  const double A = s.sqrt_recip_alphas_cumprod()[t], B = s.sqrt_recipm1_alphas_cumprod()[t];
  const double c_in = 1.0 / std::sqrt(2.5 * 2.5 + 1.0);
  for (int k = 0; k < kChannels * n; ++k) {
    double xin = x[k] * c_in;
    double xc = A * xin - B * (0.5 * xin + 0.1), xu = A * xin - B * (-0.25 * xin + 0.2);
    EXPECT_NEAR(den[k], xu + 3 * (xc - xu), 1e-5 * std::max(1.0, std::abs(xu + 3 * (xc - xu))));
  }
}

TEST(Denoiser, ScaleZeroOrOneRunsOneConditionalBranchClamped) {
  for (double scale : {0.0, 1.0}) {
    AffineEps model(1, 0, -1000, 0, 1000);
    Schedule s = Schedule::make(ScheduleKind::linear);
    GaussianToKarrasDenoiser d(model, s, scale, true);
    EXPECT_FALSE(d.guided());
    std::vector<float> x(kChannels, 0.0f), den(kChannels);
    d.denoise(x.data(), 1.0f, den.data());
    EXPECT_FALSE(model.uncond_requested.back());
    for (float v : den) EXPECT_EQ(v, 1.0f);  // clamped conditional x0
  }
}

TEST(HeunSampler, SixtyFourStepsMake127CallsWithTheLastStepEuler) {
  const int n = 4;
  AffineEps model(n, 0.1f, 0, 0.2f, 0);
  SeededNoise noise(0);
  StageResult r = sample_stage(model, noise, StageConfig::base(), {});
  EXPECT_EQ(r.denoiser_calls, 127);
  EXPECT_EQ(model.ts.size(), 127u);
  EXPECT_EQ(r.steps_run, 64);
  // point_e k_diffusion.py sample_heun: base 1017, 1017, 1017, 1016, 1016, 1015, ...; the last call (Euler) at σ̂_63.
  const int64_t head[] = {1017, 1017, 1017, 1016, 1016, 1015};
  for (int k = 0; k < 6; ++k) EXPECT_EQ(model.ts[k], head[k]) << k;
  AffineEps up(n, 0.1f, 0, 0, 0);
  StageResult ru = sample_stage(up, noise, StageConfig::upsampler(), {});
  EXPECT_EQ(ru.denoiser_calls, 127);
  const int64_t uhead[] = {1023, 1015, 1015, 1005, 1005, 996};
  for (int k = 0; k < 6; ++k) EXPECT_EQ(up.ts[k], uhead[k]) << k;
  // 5 steps: 2·5 − 1.
  AffineEps m5(n, 0.1f, 0, 0.2f, 0);
  EXPECT_EQ(sample_stage(m5, noise, small_config(5), {}).denoiser_calls, 9);
}

TEST(HeunSampler, StageReturnsTheLastPredictorDenNotTheState) {
  const int n = 5;
  SmoothEps model(n);
  SeededNoise noise(4);
  std::vector<float> last_pred;
  int pred_calls = 0;
  SampleOptions opt;
  opt.on_denoise = [&](const DenoiseCall& c) {
    if (!c.corrector) {
      last_pred.assign(c.den, c.den + kChannels * n);
      ++pred_calls;
    }
  };
  // The final Euler step to sigma = 0 lands on den up to rounding, so move the
  // final state with the hook: the output must still be the prediction.
  opt.after_step = [&](int i, float* x) {
    if (i == 7)
      for (int k = 0; k < kChannels * n; ++k) x[k] = 42.0f;
  };
  StageResult r = sample_stage(model, noise, small_config(), opt);
  EXPECT_EQ(pred_calls, 8);
  EXPECT_EQ(r.den, last_pred);
  EXPECT_EQ(r.x, std::vector<float>(kChannels * n, 42.0f));
}

TEST(HeunSampler, AfterStepSeesEveryStepAndItsEditsFeedTheNextStep) {
  const int n = 3;
  SmoothEps model(n);
  SeededNoise noise(1);
  StageConfig c = small_config();
  c.s_churn = 0;  // no churn: the next predictor input is exactly the hook's state
  std::vector<int> seen;
  std::vector<std::vector<float>> written(c.steps), pred_in(c.steps);
  SampleOptions opt;
  opt.after_step = [&](int i, float* x) {
    seen.push_back(i);
    for (int k = 0; k < kChannels * n; ++k) x[k] = 0.01f * static_cast<float>(k + i);
    written[i].assign(x, x + kChannels * n);
  };
  opt.on_denoise = [&](const DenoiseCall& call) {
    if (!call.corrector) pred_in[call.step].assign(call.x, call.x + kChannels * n);
  };
  StageResult r = sample_stage(model, noise, c, opt);
  ASSERT_EQ(seen.size(), 8u);
  for (int i = 0; i < 8; ++i) EXPECT_EQ(seen[i], i);
  for (int i = 1; i < 8; ++i) EXPECT_EQ(pred_in[i], written[i - 1]) << i;
  EXPECT_EQ(r.x, written[7]);
}

TEST(HeunSampler, StartingAtTauFromTheRecordedStateReproducesTheTailBitForBit) {
  const int n = 6;
  StageConfig c = small_config(10);
  const int tau = 6;
  // Full run, recording the noise and the trajectory.
  SmoothEps model(n);
  SeededNoise gen(77);
  NoiseRecord rec;
  RecordingNoise recording(gen, rec);
  std::vector<std::vector<float>> traj(c.steps);
  SampleOptions full;
  full.run = "copy";
  full.after_step = [&](int i, float* x) { traj[i].assign(x, x + kChannels * n); };
  StageResult a = sample_stage(model, recording, c, full);
  ASSERT_EQ(rec.draws.size(), 1u + c.steps);  // x_T + one eps per step

  // From τ with the copy's noise, as the edit pass does.
  auto shared = std::make_shared<NoiseRecord>(rec);
  ReplayNoise replay(shared, ReplayOrder::by_role, "copy");
  NoiseRecord used;
  RecordingNoise watch(replay, used);
  std::vector<std::vector<float>> tail(c.steps);
  SampleOptions from_tau;
  from_tau.run = "edit";
  from_tau.start_step = tau;
  from_tau.start_x = traj[tau - 1].data();
  from_tau.after_step = [&](int i, float* x) { tail[i].assign(x, x + kChannels * n); };
  SmoothEps model2(n);
  StageResult b = sample_stage(model2, watch, c, from_tau);
  EXPECT_EQ(b.den, a.den);
  EXPECT_EQ(b.x, a.x);
  for (int i = tau; i < c.steps; ++i) EXPECT_EQ(tail[i], traj[i]) << i;
  EXPECT_EQ(b.steps_run, c.steps - tau);
  EXPECT_EQ(b.denoiser_calls, 2 * (c.steps - tau) - 1);
  EXPECT_EQ(model2.calls, 2 * (c.steps - tau) - 1);
  // Only eps_τ.. were consumed, no x_T.
  ASSERT_EQ(used.draws.size(), static_cast<size_t>(c.steps - tau));
  EXPECT_EQ(used.draws.front().role, NoiseRole::eps("edit", "base", tau));
}

TEST(HeunSampler, ReplayingTheSameRecordGivesTheSameStageBitForBit) {
  const int n = 4;
  SmoothEps m1(n), m2(n);
  SeededNoise gen(5);
  NoiseRecord rec;
  RecordingNoise recording(gen, rec);
  StageResult a = sample_stage(m1, recording, small_config(), {});
  ReplayNoise replay(std::make_shared<NoiseRecord>(rec), ReplayOrder::sequential);
  StageResult b = sample_stage(m2, replay, small_config(), {});
  EXPECT_EQ(a.den, b.den);
  EXPECT_EQ(a.x, b.x);
  EXPECT_EQ(replay.consumed(), rec.draws.size());
}

TEST(HeunSampler, ChurnFreeStagesSkipTheirEpsDraws) {
  SmoothEps model(2);
  SeededNoise gen(3);
  NoiseRecord rec;
  RecordingNoise recording(gen, rec);
  StageConfig c = StageConfig::upsampler();
  c.steps = 6;
  sample_stage(model, recording, c, {});
  ASSERT_EQ(rec.draws.size(), 7u);
  EXPECT_TRUE(rec.draws[0].used);
  EXPECT_EQ(rec.draws[0].role, NoiseRole::x_T("sample", "upsampler"));
  for (size_t k = 1; k < 7; ++k) {
    EXPECT_FALSE(rec.draws[k].used);
    EXPECT_EQ(rec.draws[k].role, NoiseRole::eps("sample", "upsampler", static_cast<int>(k - 1)));
  }
}

TEST(HeunSampler, ChurnGammaAndSigmaHatFollowTheSpec) {
  HeunSampler base(StageConfig::base(), 1);
  EXPECT_DOUBLE_EQ(base.gamma(0), 3.0 / 64);
  EXPECT_DOUBLE_EQ(base.gamma(63), 3.0 / 64);
  EXPECT_NEAR(base.sigma_hat(63), 1.046875e-3, 1e-9);
  EXPECT_EQ(base.sigma_hat(63), base.sigmas()[63] * 1.046875f);
  HeunSampler up(StageConfig::upsampler(), 1);
  EXPECT_EQ(up.gamma(0), 0.0);
  EXPECT_EQ(up.sigma_hat(63), up.sigmas()[63]);
  StageConfig big = StageConfig::base();
  big.s_churn = 1000;  // capped at sqrt(2) - 1
  EXPECT_DOUBLE_EQ(HeunSampler(big, 1).gamma(5), std::sqrt(2.0) - 1);
  StageConfig window = StageConfig::base();
  window.s_tmin = 1.0;  // churn only where s_tmin <= sigma_i <= s_tmax
  HeunSampler w(window, 1);
  EXPECT_GT(w.gamma(0), 0.0);
  EXPECT_EQ(w.gamma(63), 0.0);
}

TEST(HeunSampler, XTIsScaledBySigmaMaxNotTheFirstSigma) {
  const int n = 2;
  AffineEps model(n, 0, 0, 0, 0);
  StageConfig c = StageConfig::upsampler();  // no churn: the first input is x_T·σmax
  c.steps = 3;
  SeededNoise noise(8), same(8);
  std::vector<float> z(kChannels * n);
  same.randn(z.data(), z.size(), {});
  std::vector<float> first;
  SampleOptions opt;
  opt.on_denoise = [&](const DenoiseCall& call) {
    if (first.empty()) first.assign(call.x, call.x + kChannels * n);
  };
  sample_stage(model, noise, c, opt);
  for (int k = 0; k < kChannels * n; ++k) EXPECT_EQ(first[k], z[k] * 160.0f);
}

TEST(HeunSampler, ProgressReportsStepsOfThisCall) {
  SmoothEps model(1);
  SeededNoise noise(0);
  std::vector<bpc::ProgressEvent> evs;
  SampleOptions opt;
  opt.progress = [&](const bpc::ProgressEvent& e) { evs.push_back(e); };
  opt.progress_stage = "copy pass";
  sample_stage(model, noise, small_config(4), opt);
  ASSERT_EQ(evs.size(), 5u);
  EXPECT_EQ(evs.front().step, 0);
  EXPECT_EQ(evs.back().step, 4);
  EXPECT_EQ(evs.back().total, 4);
  EXPECT_EQ(evs.back().stage, "copy pass");
}

TEST(HeunSampler, RejectsBadStartAndConfig) {
  SmoothEps model(1);
  SeededNoise noise(0);
  SampleOptions opt;
  opt.start_step = 3;  // no start_x
  EXPECT_THROW(sample_stage(model, noise, small_config(), opt), bpc::InputError);
  std::vector<float> x(kChannels, 0.0f);
  opt.start_x = x.data();
  opt.start_step = 8;  // == steps
  EXPECT_THROW(sample_stage(model, noise, small_config(), opt), bpc::InputError);
  StageConfig c = small_config();
  c.sigma_max = 1e-4;
  EXPECT_THROW(sample_stage(model, noise, c, {}), bpc::InputError);
  c = small_config();
  c.sigmas = {3, 2, 1};  // needs steps + 1 values
  EXPECT_THROW(HeunSampler(c, 1), bpc::InputError);
}

TEST(HeunSampler, UsesGivenSigmasWhenSupplied) {
  StageConfig c = small_config(3);
  c.sigmas = {10.0f, 1.0f, 0.1f, 0.0f};
  HeunSampler s(c, 1);
  EXPECT_EQ(s.sigmas(), c.sigmas);
}
