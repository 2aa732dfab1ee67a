#pragma once
// Diffusion schedules and the Karras sigma ladder (point_e/diffusion/gaussian_diffusion.py
// get_named_beta_schedule, k_diffusion.py get_sigmas_karras).
//
//   Schedule s = Schedule::make(ScheduleKind::cosine);      // base model, T = 1024
//   std::vector<float> sig = karras_sigmas(64, 1e-3, 120, 7); // 65 values, last 0
//   int64_t t = s.sigma_to_t(sig[3]);                        // integer t the model sees
//
// Tables are float64 (point_e/diffusion/gaussian_diffusion.py); the x0
// coefficients are gathered at the integer t and rounded to float32, as
// `_extract_into_tensor(...).float()` does.
#include <cstdint>
#include <string>
#include <vector>

namespace bpc::diffusion {

// Channels of a point-cloud latent: x, y, z, R, G, B (channel-first [6, N]).
inline constexpr int kChannels = 6;

enum class ScheduleKind { cosine, linear };
const char* schedule_name(ScheduleKind kind);
// "cosine" | "linear"; throws InputError otherwise.
ScheduleKind parse_schedule(const std::string& name);

class Schedule {
 public:
  // cosine: beta_i = min(1 - abar((i+1)/T)/abar(i/T), 0.999), abar(s) = cos²((s+0.008)/1.008·π/2);
  // linear: beta = numpy linspace(1e-4·1000/T, 0.02·1000/T, T). All float64.
  static Schedule make(ScheduleKind kind, int num_timesteps = 1024);

  ScheduleKind kind() const { return kind_; }
  int num_timesteps() const { return static_cast<int>(betas_.size()); }
  const std::vector<double>& betas() const { return betas_; }
  const std::vector<double>& alphas_cumprod() const { return alphas_cumprod_; }
  const std::vector<double>& sqrt_recip_alphas_cumprod() const { return sqrt_recip_ac_; }
  const std::vector<double>& sqrt_recipm1_alphas_cumprod() const { return sqrt_recipm1_ac_; }

  // GaussianToKarrasDenoiser.sigma_to_t before truncation: a = 1/(σ²+1) in
  // float64 from the float32 σ; 0 if a > ᾱ_0, T−1 if a <= ᾱ_{T−1}, else the
  // scipy interp1d value of the index over the (ascending-sorted) ᾱ table.
  double sigma_to_t_continuous(float sigma) const;
  // The integer t the model and the ᾱ lookups see: the value above truncated
  // toward zero (torch.long).
  int64_t sigma_to_t(float sigma) const;

  // x0 = coef_x(t)·x_in − coef_eps(t)·eps: sqrt(1/ᾱ_t) and sqrt(1/ᾱ_t − 1), float64 -> float32.
  float coef_x(int64_t t) const;
  float coef_eps(int64_t t) const;

 private:
  ScheduleKind kind_ = ScheduleKind::cosine;
  std::vector<double> betas_, alphas_cumprod_, sqrt_recip_ac_, sqrt_recipm1_ac_;
};

// torch.linspace(start, end, n) for float32 on an AVX2 CPU build of torch 1.13:
// step = (end−start)/(n−1) in float; 8-wide chunks (processed 16 at a time)
// start at fma(step, idx, start) below n/2 and fma(−step, n−1−idx, end) above,
// then add k·step; a tail shorter than 16 uses the scalar fma formula.
// Bit-exact against torch for the sizes tested (tests/diffusion/schedule_test.cpp).
std::vector<float> torch_linspace(float start, float end, int n);

// get_sigmas_karras (point_e/diffusion/k_diffusion.py) + append_zero: n + 1 values,
//   σ_i = (σmax^(1/ρ) + ramp_i·(σmin^(1/ρ) − σmax^(1/ρ)))^ρ, ramp = torch_linspace(0, 1, n),
// in float32 with the two scalars rounded to float (torch scalar ops); the last is 0.
// The power is correctly rounded (std::pow in double); torch's vectorised Sleef
// powf can differ by 1 ulp at a few entries (σ_10 of the base ladder, σ_13 of the
// upsampler's: see the oracle test output).
std::vector<float> karras_sigmas(int n, double sigma_min, double sigma_max, double rho = 7.0);

}  // namespace bpc::diffusion
