// Karras-Heun sampling with CFG on x0; see sampler.hpp.
// Every elementwise expression below is one torch float32 op per line of
// upstream, evaluated in the same order (point_e/diffusion/k_diffusion.py).
// torch and numpy round every op separately: no FMA contraction here.
#if defined(__clang__)
#pragma STDC FP_CONTRACT OFF
#elif defined(__GNUC__)
#pragma GCC optimize("fp-contract=off")
#endif
#include "blendedpc/diffusion/sampler.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "blendedpc/core/error.hpp"

namespace bpc::diffusion {

// ------------------------------------------------------------ the denoiser

GaussianToKarrasDenoiser::GaussianToKarrasDenoiser(EpsModel& model, const Schedule& schedule,
                                                   double guidance_scale, bool clip_denoised)
    : model_(model),
      schedule_(schedule),
      scale_(static_cast<float>(guidance_scale)),
      // karras_sample_progressive: guidance_scale != 0 and != 1 doubles the batch
      guided_(guidance_scale != 0 && guidance_scale != 1),
      clip_(clip_denoised) {
  if (model.num_points() <= 0) throw Error("denoiser", "the model reports no points");
  size_ = static_cast<size_t>(kChannels) * model.num_points();
  x_in_.resize(size_);
  eps_c_.resize(size_);
  if (guided_) eps_u_.resize(size_);
}

void GaussianToKarrasDenoiser::denoise(const float* x, float sigma, float* den) {
  const int64_t t = schedule_.sigma_to_t(sigma);
  // c_in = 1.0 / (sigma**2 + 1) ** 0.5: square, add, sqrt, reciprocal in float32.
  const float c_in = 1.0f / std::sqrt(sigma * sigma + 1.0f);
  for (size_t k = 0; k < size_; ++k) x_in_[k] = x[k] * c_in;
  model_.predict_eps(x_in_.data(), t, eps_c_.data(), guided_ ? eps_u_.data() : nullptr);
  ++calls_;
  last_t_ = t;
  // _predict_xstart_from_eps with the integer t's coefficients, then process_xstart's clamp.
  const float a = schedule_.coef_x(t), b = schedule_.coef_eps(t);
  auto x0 = [&](float xin, float e) {
    float v = a * xin - b * e;
    return clip_ ? std::clamp(v, -1.0f, 1.0f) : v;
  };
  if (!guided_) {
    for (size_t k = 0; k < size_; ++k) den[k] = x0(x_in_[k], eps_c_[k]);
    return;
  }
  // uncond_x_0 + guidance_scale * (cond_x_0 - uncond_x_0), not clamped again.
  for (size_t k = 0; k < size_; ++k) {
    const float xc = x0(x_in_[k], eps_c_[k]);
    const float xu = x0(x_in_[k], eps_u_[k]);
    den[k] = xu + scale_ * (xc - xu);
  }
}

// ------------------------------------------------------------ configs

StageConfig StageConfig::base() { return StageConfig{}; }

StageConfig StageConfig::upsampler() {
  StageConfig c;
  c.stage = "upsampler";
  c.sigma_max = 160;
  c.s_churn = 0;
  c.guidance_scale = 0;
  c.schedule = ScheduleKind::linear;
  return c;
}

void StageConfig::validate() const {
  auto bad = [&](const std::string& field, const std::string& what) {
    throw InputError("stage " + stage + ": " + field, what);
  };
  if (steps < 1) bad("steps", "must be at least 1, got " + std::to_string(steps));
  if (!(sigma_min > 0)) bad("sigma_min", "must be > 0");
  if (!(sigma_max > sigma_min)) bad("sigma_max", "must be > sigma_min");
  if (!(rho > 0)) bad("rho", "must be > 0");
  if (!(s_churn >= 0)) bad("s_churn", "must be >= 0");
  if (!(s_noise >= 0)) bad("s_noise", "must be >= 0");
  if (!std::isfinite(guidance_scale)) bad("guidance_scale", "must be finite");
  if (!sigmas.empty()) {
    if (static_cast<int>(sigmas.size()) != steps + 1)
      bad("sigmas", "expected steps + 1 = " + std::to_string(steps + 1) + " values, got " +
                        std::to_string(sigmas.size()));
    if (sigmas.back() != 0.0f) bad("sigmas", "the last sigma must be 0");
    for (int i = 0; i < steps; ++i)
      if (!(sigmas[i] > 0)) bad("sigmas", "sigma " + std::to_string(i) + " must be > 0");
  }
}

// ------------------------------------------------------------ Heun

HeunSampler::HeunSampler(const StageConfig& cfg, int num_points) : cfg_(cfg), n_(num_points) {
  cfg_.validate();
  if (num_points <= 0) throw InputError("stage " + cfg.stage, "num_points must be positive");
  size_ = static_cast<size_t>(kChannels) * num_points;
  sigmas_ = cfg_.sigmas.empty() ? karras_sigmas(cfg_.steps, cfg_.sigma_min, cfg_.sigma_max, cfg_.rho)
                                 : cfg_.sigmas;
  for (auto* v : {&den_, &d_, &x2_, &den2_, &x_, &eps_}) v->assign(size_, 0.0f);
}

double HeunSampler::gamma(int i) const {
  // min(s_churn / (len(sigmas) - 1), 2**0.5 - 1) if s_tmin <= sigmas[i] <= s_tmax else 0.
  // The tensor comparison casts the Python floats to float32.
  const float s = sigmas_.at(i);
  if (static_cast<float>(cfg_.s_tmin) <= s && s <= static_cast<float>(cfg_.s_tmax))
    return std::min(cfg_.s_churn / cfg_.steps, std::sqrt(2.0) - 1);
  return 0.0;
}

float HeunSampler::sigma_hat(int i) const {
  return sigmas_.at(i) * static_cast<float>(gamma(i) + 1);  // sigmas[i] * (gamma + 1)
}

void HeunSampler::step(Denoiser& denoiser, int i, float* x, const float* eps,
                       const DenoiseObserver& observer) {
  if (i < 0 || i >= cfg_.steps)
    throw InputError("stage " + cfg_.stage, "step " + std::to_string(i) + " outside 0.." +
                                                std::to_string(cfg_.steps - 1));
  const float sigma = sigmas_[i];
  const double g = gamma(i);
  const float sh = sigma * static_cast<float>(g + 1);
  if (g > 0) {
    if (!eps) throw Error("stage " + cfg_.stage, "step " + std::to_string(i) + " needs its churn noise");
    // x + (randn * s_noise) * (sigma_hat**2 - sigmas[i]**2) ** 0.5
    const float s_noise = static_cast<float>(cfg_.s_noise);
    const float amount = std::sqrt(sh * sh - sigma * sigma);
    for (size_t k = 0; k < size_; ++k) x[k] = x[k] + (eps[k] * s_noise) * amount;
  }
  denoiser.denoise(x, sh, den_.data());
  if (observer) observer(DenoiseCall{i, false, sh, x, den_.data()});
  // to_d: (x - denoised) / sigma
  for (size_t k = 0; k < size_; ++k) d_[k] = (x[k] - den_[k]) / sh;
  const float sigma_next = sigmas_[i + 1];
  const float dt = sigma_next - sh;
  if (sigma_next == 0.0f) {  // Euler on the last step
    for (size_t k = 0; k < size_; ++k) x[k] = x[k] + d_[k] * dt;
    return;
  }
  for (size_t k = 0; k < size_; ++k) x2_[k] = x[k] + d_[k] * dt;
  denoiser.denoise(x2_.data(), sigma_next, den2_.data());
  if (observer) observer(DenoiseCall{i, true, sigma_next, x2_.data(), den2_.data()});
  for (size_t k = 0; k < size_; ++k) {
    const float d2 = (x2_[k] - den2_[k]) / sigma_next;
    const float d_prime = (d_[k] + d2) / 2.0f;
    x[k] = x[k] + d_prime * dt;
  }
}

StageResult HeunSampler::run(Denoiser& denoiser, NoiseSource& noise, const SampleOptions& opt) {
  const int n_steps = cfg_.steps;
  if (opt.start_step < 0 || opt.start_step >= n_steps)
    throw InputError("stage " + cfg_.stage,
                     "start_step must be in 0.." + std::to_string(n_steps - 1) + ", got " +
                         std::to_string(opt.start_step) +
                         " (to keep every step on a trajectory, start at the last step)");
  if (opt.start_step > 0 && !opt.start_x)
    throw InputError("stage " + cfg_.stage, "start_step > 0 needs the state before that step (start_x)");

  if (opt.start_x) {
    std::memcpy(x_.data(), opt.start_x, size_ * sizeof(float));
  } else {
    // x_T = randn(shape) * sigma_max (the Python float, not sigmas[0])
    noise.randn(x_.data(), size_, NoiseRole::x_T(opt.run, cfg_.stage));
    const float smax = static_cast<float>(cfg_.sigma_max);
    for (size_t k = 0; k < size_; ++k) x_[k] = x_[k] * smax;
  }

  ProgressEvent ev;
  ev.stage = opt.progress_stage.empty() ? cfg_.stage : opt.progress_stage;
  ev.total = n_steps - opt.start_step;
  ev.step = 0;
  if (opt.progress) opt.progress(ev);

  StageResult res;
  for (int i = opt.start_step; i < n_steps; ++i) {
    // eps = randn_like(x) * s_noise, drawn every step even when gamma == 0
    const NoiseRole role = NoiseRole::eps(opt.run, cfg_.stage, i);
    const bool churn = gamma(i) > 0;
    if (churn)
      noise.randn(eps_.data(), size_, role);
    else
      noise.skip(size_, role);
    step(denoiser, i, x_.data(), churn ? eps_.data() : nullptr, opt.on_denoise);
    res.denoiser_calls += (sigmas_[i + 1] == 0.0f) ? 1 : 2;
    if (opt.after_step) opt.after_step(i, x_.data());
    ++res.steps_run;
    ev.step = res.steps_run;
    if (opt.progress) opt.progress(ev);
  }
  // A non-finite output is the model's failure (NaN weights, an extreme guidance scale),
  // a runtime error naming the stage, not something to write out and blame a file for.
  for (const float v : den_)
    if (!std::isfinite(v))
      throw Error(ev.stage + " (run " + opt.run + ")",
                  "the model produced NaN or Inf (weights with NaN/Inf, or a guidance scale too large in magnitude)");
  // The stage's output is the last predictor x0, not x (sample_heun's final yield).
  res.den = den_;
  res.x = x_;
  return res;
}

StageResult sample_stage(EpsModel& model, NoiseSource& noise, const StageConfig& cfg,
                         const SampleOptions& opt) {
  const Schedule schedule = Schedule::make(cfg.schedule);
  HeunSampler sampler(cfg, model.num_points());
  GaussianToKarrasDenoiser denoiser(model, schedule, cfg.guidance_scale, cfg.clip_denoised);
  return sampler.run(denoiser, noise, opt);
}

}  // namespace bpc::diffusion
