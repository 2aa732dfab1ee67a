// Schedules, sigma -> t and the Karras ladder against hand-checked values
// (point_e gaussian_diffusion.py get_named_beta_schedule, k_diffusion.py get_sigmas_karras) and torch bit patterns.
#include "blendedpc/diffusion/schedule.hpp"

#include <gtest/gtest.h>

#include <bit>
#include <cmath>
#include <cstdint>

#include "blendedpc/core/error.hpp"

using namespace bpc::diffusion;

TEST(Schedule, CosineMatchesSpecValues) {
  Schedule s = Schedule::make(ScheduleKind::cosine);
  ASSERT_EQ(s.num_timesteps(), 1024);
  EXPECT_NEAR(s.betas()[0], 4.0261e-5, 1e-9);
  EXPECT_NEAR(s.betas()[1022], 0.75, 1e-4);
  EXPECT_EQ(s.betas()[1023], 0.999);  // the only clipped beta
  EXPECT_LT(s.betas()[1022], 0.999);
  EXPECT_NEAR(s.alphas_cumprod()[0], 0.99995974, 1e-8);
  EXPECT_NEAR(s.alphas_cumprod()[1022] / 2.316e-6, 1.0, 1e-3);
  EXPECT_NEAR(s.alphas_cumprod()[1023] / 2.316e-9, 1.0, 1e-3);
  // sigma_t = sqrt(1/abar - 1) = sqrt_recipm1
  EXPECT_NEAR(s.sqrt_recipm1_alphas_cumprod()[0], 0.006345, 1e-6);
  EXPECT_NEAR(s.sqrt_recipm1_alphas_cumprod()[1023] / 20778.0, 1.0, 1e-4);
}

TEST(Schedule, LinearMatchesSpecValues) {
  Schedule s = Schedule::make(ScheduleKind::linear);
  EXPECT_DOUBLE_EQ(s.betas()[0], 9.765625e-5);
  EXPECT_DOUBLE_EQ(s.betas()[1023], 0.01953125);
  EXPECT_NEAR(s.alphas_cumprod()[0], 0.99990234, 1e-8);
  EXPECT_NEAR(s.alphas_cumprod()[1023] / 4.0423e-5, 1.0, 1e-4);
  EXPECT_NEAR(s.sqrt_recipm1_alphas_cumprod()[0], 0.009883, 1e-6);
  EXPECT_NEAR(s.sqrt_recipm1_alphas_cumprod()[1022], 155.74, 0.01);
  EXPECT_NEAR(s.sqrt_recipm1_alphas_cumprod()[1023], 157.28, 0.01);
}

TEST(Schedule, CoefficientsAreFloat64TablesRoundedToFloat) {
  Schedule s = Schedule::make(ScheduleKind::cosine);
  for (int t : {0, 1, 500, 1023}) {
    EXPECT_EQ(s.coef_x(t), static_cast<float>(std::sqrt(1.0 / s.alphas_cumprod()[t])));
    EXPECT_EQ(s.coef_eps(t), static_cast<float>(std::sqrt(1.0 / s.alphas_cumprod()[t] - 1)));
  }
}

TEST(SigmaToT, EdgesClampToFirstAndLastTimestep) {
  Schedule s = Schedule::make(ScheduleKind::linear);
  EXPECT_EQ(s.sigma_to_t(0.0f), 0);
  EXPECT_EQ(s.sigma_to_t(1e-4f), 0);       // a > abar_0
  EXPECT_EQ(s.sigma_to_t(160.0f), 1023);   // beyond sigma_1023 = 157.28
  EXPECT_EQ(s.sigma_to_t(1e6f), 1023);
  Schedule c = Schedule::make(ScheduleKind::cosine);
  EXPECT_EQ(c.sigma_to_t(1e5f), 1023);
}

TEST(SigmaToT, InterpolatesOverAlphaBarThenTruncates) {
  Schedule s = Schedule::make(ScheduleKind::cosine);
  // A sigma a quarter of the way in abar between t = 600 and 601.
  const auto& ac = s.alphas_cumprod();
  double a = ac[600] - 0.25 * (ac[600] - ac[601]);
  float sigma = static_cast<float>(std::sqrt(1.0 / a - 1.0));
  double tc = s.sigma_to_t_continuous(sigma);
  EXPECT_NEAR(tc, 600.25, 1e-3);
  EXPECT_EQ(s.sigma_to_t(sigma), 600);
  // Monotone: larger sigma, larger t.
  int64_t prev = -1;
  for (float sg = 0.001f; sg < 200; sg *= 1.01f) {
    int64_t t = s.sigma_to_t(sg);
    EXPECT_GE(t, prev);
    prev = t;
  }
}

TEST(SigmaToT, AppendixBTimestepsForBaseAndUpsampler) {
  // Appendix B: t(sigma_hat_i) and t(sigma_{i+1}) for the first steps.
  Schedule cos = Schedule::make(ScheduleKind::cosine);
  auto sb = karras_sigmas(64, 1e-3, 120, 7);
  const float g1 = static_cast<float>(1 + 3.0 / 64);
  EXPECT_EQ(cos.sigma_to_t(sb[0] * g1), 1017);
  EXPECT_EQ(cos.sigma_to_t(sb[1]), 1017);
  EXPECT_EQ(cos.sigma_to_t(sb[1] * g1), 1017);
  EXPECT_EQ(cos.sigma_to_t(sb[2]), 1016);
  EXPECT_EQ(cos.sigma_to_t(sb[12] * g1), 1006);
  EXPECT_EQ(cos.sigma_to_t(sb[13]), 1003);
  Schedule lin = Schedule::make(ScheduleKind::linear);
  auto su = karras_sigmas(64, 1e-3, 160, 7);
  EXPECT_EQ(lin.sigma_to_t(su[0]), 1023);
  EXPECT_EQ(lin.sigma_to_t(su[1]), 1015);
  EXPECT_EQ(lin.sigma_to_t(su[2]), 1005);
  EXPECT_EQ(lin.sigma_to_t(su[8]), 943);
}

TEST(TorchLinspace, MatchesTorchBitPatterns) {
  // torch.linspace(0, 1, 64) (torch 1.13, AVX2): entries where naive formulas differ.
  auto r = torch_linspace(0.0f, 1.0f, 64);
  ASSERT_EQ(r.size(), 64u);
  const std::pair<int, uint32_t> expect[] = {{11, 0x3e32cb2e}, {22, 0x3eb2cb2e}, {23, 0x3ebaebb0},
                                             {41, 0x3f269a69}, {48, 0x3f430c31}, {50, 0x3f4b2cb3},
                                             {55, 0x3f5f7df8}, {63, 0x3f800000}};
  for (auto [i, bits] : expect) EXPECT_EQ(std::bit_cast<uint32_t>(r[i]), bits) << "index " << i;
  EXPECT_EQ(r[0], 0.0f);
  // torch.linspace(0, 1, 10): a tail handled by the scalar path only.
  const uint32_t ten[] = {0x0, 0x3de38e39, 0x3e638e39, 0x3eaaaaab, 0x3ee38e39,
                          0x3f0e38e4, 0x3f2aaaab, 0x3f471c72, 0x3f638e39, 0x3f800000};
  auto r10 = torch_linspace(0.0f, 1.0f, 10);
  for (int i = 0; i < 10; ++i) EXPECT_EQ(std::bit_cast<uint32_t>(r10[i]), ten[i]) << "index " << i;
}

TEST(KarrasSigmas, HasTrailingZeroAndSpecEndpoints) {
  auto s = karras_sigmas(64, 1e-3, 120, 7);
  ASSERT_EQ(s.size(), 65u);
  EXPECT_EQ(s[64], 0.0f);
  EXPECT_NEAR(s[0], 120.0f, 1e-4);   // float32 rounding: 119.99998
  EXPECT_NEAR(s[1], 109.584f, 1e-3);
  EXPECT_NEAR(s[2], 99.9535f, 1e-3);
  EXPECT_NEAR(s[61], 0.0024568f, 1e-7);
  EXPECT_NEAR(s[62], 0.0015902f, 1e-7);
  EXPECT_NEAR(s[63], 0.001f, 1e-8);
  for (int i = 0; i + 1 < 64; ++i) EXPECT_GT(s[i], s[i + 1]);
  auto u = karras_sigmas(64, 1e-3, 160, 7);
  EXPECT_NEAR(u[1], 145.988f, 1e-3);
}

TEST(KarrasSigmas, RejectsBadArguments) {
  EXPECT_THROW(karras_sigmas(0, 1e-3, 120), bpc::InputError);
  EXPECT_THROW(karras_sigmas(64, 0, 120), bpc::InputError);
  EXPECT_THROW(karras_sigmas(64, 1, 0.5), bpc::InputError);
  EXPECT_THROW(parse_schedule("quadratic"), bpc::InputError);
}
