// Schedules, sigma -> t and the Karras ladder; see schedule.hpp.
// Each formula mirrors the float64 numpy / float32 torch op order of upstream.
// torch and numpy round every op separately: no FMA contraction here.
#if defined(__clang__)
#pragma STDC FP_CONTRACT OFF
#elif defined(__GNUC__)
#pragma GCC optimize("fp-contract=off")
#endif
#include "blendedpc/diffusion/schedule.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "blendedpc/core/error.hpp"

namespace bpc::diffusion {

const char* schedule_name(ScheduleKind kind) {
  return kind == ScheduleKind::cosine ? "cosine" : "linear";
}

ScheduleKind parse_schedule(const std::string& name) {
  if (name == "cosine") return ScheduleKind::cosine;
  if (name == "linear") return ScheduleKind::linear;
  throw InputError("schedule", "expected \"cosine\" or \"linear\", got \"" + name + "\"");
}

// abar(s) = cos((s + 0.008) / 1.008 * pi / 2) ** 2, left to right as Python evaluates it
// (point_e/diffusion/gaussian_diffusion.py get_named_beta_schedule "cosine").
static double cosine_alpha_bar(double s) {
  double c = std::cos((s + 0.008) / 1.008 * std::numbers::pi / 2);
  return c * c;
}

Schedule Schedule::make(ScheduleKind kind, int num_timesteps) {
  if (num_timesteps < 2)
    throw InputError("schedule", "num_timesteps must be at least 2, got " +
                                     std::to_string(num_timesteps));
  const int T = num_timesteps;
  Schedule s;
  s.kind_ = kind;
  s.betas_.resize(T);
  if (kind == ScheduleKind::cosine) {
    // betas_for_alpha_bar(T, abar, max_beta=0.999)
    for (int i = 0; i < T; ++i) {
      double t1 = static_cast<double>(i) / T, t2 = static_cast<double>(i + 1) / T;
      s.betas_[i] = std::min(1 - cosine_alpha_bar(t2) / cosine_alpha_bar(t1), 0.999);
    }
  } else {
    // np.linspace(scale*1e-4, scale*0.02, T): i*step + start, last = stop exactly.
    double scale = 1000.0 / T;
    double start = scale * 0.0001, stop = scale * 0.02;
    double step = (stop - start) / (T - 1);
    for (int i = 0; i < T; ++i) s.betas_[i] = static_cast<double>(i) * step + start;
    s.betas_[T - 1] = stop;
  }
  s.alphas_cumprod_.resize(T);
  s.sqrt_recip_ac_.resize(T);
  s.sqrt_recipm1_ac_.resize(T);
  double prod = 1.0;
  for (int i = 0; i < T; ++i) {
    prod = i == 0 ? (1.0 - s.betas_[0]) : prod * (1.0 - s.betas_[i]);  // np.cumprod
    s.alphas_cumprod_[i] = prod;
    s.sqrt_recip_ac_[i] = std::sqrt(1.0 / prod);
    s.sqrt_recipm1_ac_[i] = std::sqrt(1.0 / prod - 1);
  }
  return s;
}

double Schedule::sigma_to_t_continuous(float sigma) const {
  const std::vector<double>& ac = alphas_cumprod_;
  const int T = num_timesteps();
  // numpy: the float32 sigma is promoted, sigma**2 + 1 and the division are float64.
  double sd = static_cast<double>(sigma);
  double a = 1.0 / (sd * sd + 1);
  if (a > ac[0]) return 0;
  if (a <= ac[T - 1]) return T - 1;
  // interp1d over the ascending-sorted table delegates to np.interp: with
  // xp = ᾱ reversed, find j with xp[j] <= a < xp[j+1]; in table order that is
  // i with ᾱ_{i+1} <= a < ᾱ_i, and the value is slope*(a - ᾱ_{i+1}) + (i+1),
  // slope = (i - (i+1)) / (ᾱ_i - ᾱ_{i+1}); a == ᾱ_{i+1} gives i+1 exactly.
  // ᾱ is strictly decreasing: binary search for the first index with ᾱ_k <= a.
  int lo = 0, hi = T - 1;  // ᾱ_lo > a >= ᾱ_hi holds here (a in (ᾱ_{T-1}, ᾱ_0])
  if (a == ac[0]) return 0;
  while (hi - lo > 1) {
    int mid = lo + (hi - lo) / 2;
    if (ac[mid] <= a)
      hi = mid;
    else
      lo = mid;
  }
  const int i = lo;  // ᾱ_{i+1} <= a < ᾱ_i
  const double x_lo = ac[i + 1], x_hi = ac[i];
  if (a == x_lo) return i + 1;
  const double y_lo = i + 1, y_hi = i;
  const double slope = (y_hi - y_lo) / (x_hi - x_lo);
  return slope * (a - x_lo) + y_lo;
}

int64_t Schedule::sigma_to_t(float sigma) const {
  return static_cast<int64_t>(sigma_to_t_continuous(sigma));  // toward zero, as torch.long
}

float Schedule::coef_x(int64_t t) const { return static_cast<float>(sqrt_recip_ac_.at(t)); }
float Schedule::coef_eps(int64_t t) const { return static_cast<float>(sqrt_recipm1_ac_.at(t)); }

std::vector<float> torch_linspace(float start, float end, int n) {
  std::vector<float> out(std::max(n, 0));
  if (n <= 0) return out;
  if (n == 1) {
    out[0] = start;
    return out;
  }
  // aten/src/ATen/native/cpu/RangeFactoriesKernel.cpp linspace_kernel, AVX2 build:
  // the kernel's scalar expressions are FMA-contracted, the vector arange is not.
  const float step = (end - start) / static_cast<float>(n - 1);
  const int64_t halfway = n / 2;
  auto scalar_at = [&](int64_t idx) {
    return idx < halfway ? std::fma(step, static_cast<float>(idx), start)
                         : std::fma(-step, static_cast<float>(n - idx - 1), end);
  };
  constexpr int W = 8;  // Vectorized<float>::size() with AVX2
  int64_t i = 0;
  for (; i + 2 * W <= n; i += 2 * W) {
    for (int64_t c = i; c < i + 2 * W; c += W) {
      const float base = scalar_at(c);
      for (int k = 0; k < W; ++k) out[c + k] = base + static_cast<float>(k) * step;
    }
  }
  for (; i < n; ++i) out[i] = scalar_at(i);
  return out;
}

std::vector<float> karras_sigmas(int n, double sigma_min, double sigma_max, double rho) {
  if (n < 1) throw InputError("karras_sigmas", "steps must be at least 1, got " + std::to_string(n));
  if (!(sigma_min > 0) || !(sigma_max > sigma_min) || !(rho > 0))
    throw InputError("karras_sigmas", "need 0 < sigma_min < sigma_max and rho > 0");
  const std::vector<float> ramp = torch_linspace(0.0f, 1.0f, n);
  // Python floats; torch casts each scalar operand to float32.
  const double min_inv_rho = std::pow(sigma_min, 1 / rho);
  const double max_inv_rho = std::pow(sigma_max, 1 / rho);
  const float span = static_cast<float>(min_inv_rho - max_inv_rho);
  const float base = static_cast<float>(max_inv_rho);
  const double exponent = static_cast<double>(static_cast<float>(rho));
  std::vector<float> sigmas(n + 1);
  for (int i = 0; i < n; ++i) {
    const float v = base + ramp[i] * span;
    sigmas[i] = static_cast<float>(std::pow(static_cast<double>(v), exponent));
  }
  sigmas[n] = 0.0f;  // append_zero
  return sigmas;
}

}  // namespace bpc::diffusion
