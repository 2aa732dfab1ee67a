#pragma once
// The Karras-Heun sampler of Point-E with classifier-free guidance on x0
// (point_e/diffusion/k_diffusion.py karras_sample_progressive, sample_heun,
// GaussianToKarrasDenoiser).
//
// Everything is in scaled model space, batch 1, channel-first [6, N] latents
// (x, y, z, R, G, B). Arithmetic follows torch's float32 ops one by one (no FMA
// contraction; the sources are built with fp-contract off); the ᾱ tables and
// sigma -> t are float64.
//
// Typical use (the edit module builds its passes on this):
//
//   StageConfig cfg = StageConfig::base();            // 64 steps, σmax 120, churn 3, CFG 3
//   SampleOptions opt;  opt.run = "copy";
//   opt.after_step = [&](int i, float* x) { trajectory[i].assign(x, x + 6 * n); };
//   StageResult r = sample_stage(model, noise, cfg, opt);   // r.den = last x0 prediction
//
// Edit pass from step τ on the copy trajectory (x_post[τ−1] is the state before
// step τ), pinning the kept points after each step:
//
//   opt.run = "edit";  opt.start_step = tau;  opt.start_x = trajectory[tau - 1].data();
//   opt.after_step = [&](int i, float* x) { for (c, k in kept) x[c*n+k] = trajectory[i][c*n+k]; };
//   ReplayNoise copy_noise(copy_record, ReplayOrder::by_role, "copy");
//   sample_stage(edit_model, copy_noise, cfg, opt);
//
// In upstream's flow the den of steps < τ is thrown away and the state is the
// copy's, so starting at τ gives the same result. τ = steps (the whole state on
// the copy trajectory) still uses the edit's last prediction: start at
// steps − 1 from x_post[steps − 2].
#include <cstdint>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include "blendedpc/core/progress.hpp"
#include "blendedpc/diffusion/noise.hpp"
#include "blendedpc/diffusion/schedule.hpp"

namespace bpc::diffusion {

// The network as the sampler sees it; the models implement it.
class EpsModel {
 public:
  virtual ~EpsModel() = default;
  // N, the points per latent.
  virtual int num_points() const = 0;
  // x_in: [6, N] latent in VP space (c_in·x), t: integer timestep in [0, T).
  // Writes ε (output channels 0..5; the variance channels are not wanted) of the
  // conditional branch to eps_cond [6, N] and, when eps_uncond is non-null, of
  // the unconditional branch (zero text vector, same guidance cloud) to
  // eps_uncond [6, N]. Both branches see the same x_in and t.
  virtual void predict_eps(const float* x_in, int64_t t, float* eps_cond, float* eps_uncond) = 0;
};

// D(x, σ): the x0 estimate for a VE-space state x [6, N] at noise level σ.
class Denoiser {
 public:
  virtual ~Denoiser() = default;
  virtual void denoise(const float* x, float sigma, float* den) = 0;
};

// GaussianToKarrasDenoiser (point_e/diffusion/k_diffusion.py) plus the guided
// wrapper of karras_sample_progressive:
//   t = schedule.sigma_to_t(σ);  x_in = x · (1/sqrt(σ²+1))   (continuous σ)
//   x0 = clamp(coef_x(t)·x_in − coef_eps(t)·ε, −1, 1) per branch (clip_denoised)
//   den = x0_u + s·(x0_c − x0_u), not clamped again; s ∈ {0, 1}: den = x0_c (one branch).
// Allocates its buffers at construction.
class GaussianToKarrasDenoiser : public Denoiser {
 public:
  GaussianToKarrasDenoiser(EpsModel& model, const Schedule& schedule, double guidance_scale,
                           bool clip_denoised);
  void denoise(const float* x, float sigma, float* den) override;
  bool guided() const { return guided_; }
  int64_t calls() const { return calls_; }   // denoiser (= predict_eps) calls
  int64_t last_t() const { return last_t_; }

 private:
  EpsModel& model_;
  const Schedule& schedule_;
  float scale_;
  bool guided_, clip_;
  size_t size_;
  std::vector<float> x_in_, eps_c_, eps_u_;
  int64_t calls_ = 0, last_t_ = -1;
};

// One stage's settings (point_e/diffusion/sampler.py PointCloudSampler arguments).
struct StageConfig {
  std::string stage = "base";  // names the noise draws and the progress bar
  int steps = 64;
  double sigma_min = 1e-3;
  double sigma_max = 120;
  double rho = 7;
  double s_churn = 3;
  double s_tmin = 0;
  double s_tmax = std::numeric_limits<double>::infinity();
  double s_noise = 1;
  double guidance_scale = 3;  // 0 or 1: no CFG
  bool clip_denoised = true;
  ScheduleKind schedule = ScheduleKind::cosine;
  // Optional: use these steps + 1 sigmas (last 0) instead of karras_sigmas(...),
  // e.g. a recorded ladder for a bit-exact replay (ours can differ by 1 ulp).
  std::vector<float> sigmas;

  static StageConfig base();       // the defaults above
  static StageConfig upsampler();  // σmax 160, churn 0, guidance 0, linear schedule
  void validate() const;           // InputError naming the field
};

// One denoiser call, for observers: the step, predictor (first call) or Heun
// corrector, the σ it ran at (σ̂_i or σ_{i+1}), its input x and result den.
struct DenoiseCall {
  int step = 0;
  bool corrector = false;
  float sigma = 0;
  const float* x = nullptr;
  const float* den = nullptr;
};
using DenoiseObserver = std::function<void(const DenoiseCall&)>;
// Called after step i with the state x [6, N]; may overwrite it (blending).
using AfterStep = std::function<void(int step, float* x)>;

struct SampleOptions {
  std::string run = "sample";       // NoiseRole::run of the draws
  int start_step = 0;               // first step to run, 0..steps−1
  const float* start_x = nullptr;   // state before start_step ([6, N], copied);
                                    // required when start_step > 0. At step 0 it
                                    // replaces x_T·σmax (no x_T is drawn).
  AfterStep after_step;
  DenoiseObserver on_denoise;
  ProgressCallback progress;        // steps done / to do in this call
  std::string progress_stage;       // ProgressEvent::stage (default cfg.stage)
};

struct StageResult {
  std::vector<float> den;  // [6, N] the last step's predictor x0 (the stage output, scaled)
  std::vector<float> x;    // [6, N] the final state (after the last Euler step and hook)
  int steps_run = 0;
  int64_t denoiser_calls = 0;  // 2·steps − 1 from step 0
};

// Karras et al. 2022 Algorithm 2 as point_e/diffusion/k_diffusion.py sample_heun:
//   γ_i = min(s_churn/n, √2−1) if s_tmin ≤ σ_i ≤ s_tmax else 0;  σ̂ = σ_i(1+γ)
//   x += eps_i·s_noise·sqrt(σ̂² − σ_i²) if γ > 0;  d = (x − D(x, σ̂))/σ̂;  dt = σ_{i+1} − σ̂
//   last step (σ_{i+1} = 0): x += d·dt;  else x2 = x + d·dt, d2 = (x2 − D(x2, σ_{i+1}))/σ_{i+1},
//   x += (d + d2)/2·dt.
// Buffers are allocated at construction; step() and run() allocate nothing per step.
class HeunSampler {
 public:
  HeunSampler(const StageConfig& cfg, int num_points);

  const StageConfig& config() const { return cfg_; }
  int num_points() const { return n_; }
  const std::vector<float>& sigmas() const { return sigmas_; }  // steps + 1, last 0
  double gamma(int i) const;
  float sigma_hat(int i) const;

  // Step i in place on x [6, N]. eps: the step's raw standard normals (read
  // only when gamma(i) > 0; may be null otherwise). The predictor's den is
  // kept in den().
  void step(Denoiser& denoiser, int i, float* x, const float* eps,
            const DenoiseObserver& observer = {});
  const std::vector<float>& den() const { return den_; }

  // The whole loop from opt.start_step: draws x_T (unless start_x) and one eps
  // per step (skip() where γ = 0), calls after_step after every step.
  StageResult run(Denoiser& denoiser, NoiseSource& noise, const SampleOptions& opt);

 private:
  StageConfig cfg_;
  int n_;
  size_t size_;
  std::vector<float> sigmas_;
  std::vector<float> den_, d_, x2_, den2_, x_, eps_;
};

// Builds the schedule and the denoiser for cfg, checks the model's size, runs
// the stage. Throws InputError on a bad config or options.
StageResult sample_stage(EpsModel& model, NoiseSource& noise, const StageConfig& cfg,
                         const SampleOptions& opt = {});

}  // namespace bpc::diffusion
