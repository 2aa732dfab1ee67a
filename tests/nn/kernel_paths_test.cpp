// Every kernel path this CPU supports (nn/kernel_path.hpp), each forced in
// turn: products and attention against double-precision definitions, the
// thread-count bit-identity per path, and the paths against one another.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>
#include <string>
#include <vector>

#include "blendedpc/core/error.hpp"
#include "blendedpc/core/threads.hpp"
#include "blendedpc/nn/attention.hpp"
#include "blendedpc/nn/kernel_path.hpp"
#include "blendedpc/nn/ops.hpp"
#include "testing/testing.hpp"

using namespace bpc::nn;

using bpc::testing::randv;

namespace {


// Sets a path (and, for avx2, whose products) for one test, then the ones in
// effect before.
struct PathGuard {
  KernelPath keep = kernel_path();
  bool keep_own = avx2_own_gemm();
  explicit PathGuard(KernelPath p, bool own_gemm = false) {
    set_kernel_path(p);
    set_avx2_own_gemm(own_gemm);
  }
  ~PathGuard() {
    set_kernel_path(keep);
    set_avx2_own_gemm(keep_own);
    bpc::set_num_threads(0);
  }
};

// A path and, on avx2, whether the products are ours (gemm_avx2.cpp) or OpenBLAS's.
struct Variant {
  KernelPath path;
  bool own_gemm;
};
std::string variant_name(const Variant& v) {
  return std::string(kernel_path_name(v.path)) + (v.own_gemm ? "_own_gemm" : "");
}

// What each path computes on the same inputs (a product with bias, attention
// with key log weights and a causal one), for the comparisons across paths.
struct Outputs {
  std::vector<float> linear, attn, causal;
  std::vector<double> linear_mag;  // sum over k of |x w| plus |b|: the scale of each product's rounding
};

constexpr int kM = 300, kK = 520, kN = 200;  // K over three blocks; tails in every dimension
constexpr int kT = 333, kWidth = 128, kHeads = 4;

Outputs run_all() {
  Outputs o;
  auto x = randv(size_t(kM) * kK, 1), w = randv(size_t(kN) * kK, 2), b = randv(kN, 3);
  Linear lin;
  lin.weight = w.data();
  lin.bias = b.data();
  lin.in = kK;
  lin.out = kN;
  o.linear.assign(size_t(kM) * kN, 0.f);
  lin.forward(x.data(), kM, o.linear.data());
  o.linear_mag.assign(size_t(kM) * kN, 0.0);
  for (int i = 0; i < kM; ++i)
    for (int j = 0; j < kN; ++j) {
      double m = std::fabs(double(b[size_t(j)]));
      for (int p = 0; p < kK; ++p) m += std::fabs(double(x[size_t(i) * kK + p]) * w[size_t(j) * kK + p]);
      o.linear_mag[size_t(i) * kN + j] = m;
    }
  auto qkv = randv(size_t(kT) * 3 * kWidth, 4);
  auto logw = randv(kT, 5, 0.5f);
  AttentionScratch s;
  o.attn.assign(size_t(kT) * kWidth, 0.f);
  attention({kWidth, kHeads, QkvLayout::PerHeadFused, false}, qkv.data(), kT, o.attn.data(), s, 0, -1, logw.data());
  o.causal.assign(size_t(kT) * kWidth, 0.f);
  attention({kWidth, kHeads, QkvLayout::Split, true}, qkv.data(), kT, o.causal.data(), s);
  return o;
}

// Largest |a - b| / (1 + |b|).
double max_rel(const std::vector<float>& a, const std::vector<float>& b) {
  double w = 0;
  for (size_t i = 0; i < a.size(); ++i) w = std::max(w, std::fabs(double(a[i]) - b[i]) / (1.0 + std::fabs(double(b[i]))));
  return w;
}

class KernelPaths : public ::testing::TestWithParam<Variant> {
 protected:
  void SetUp() override {
    if (!kernel_path_supported(GetParam().path))
      GTEST_SKIP() << kernel_path_name(GetParam().path) << " kernels: not on this CPU (" << cpu_features() << ")";
  }
};

// C = alpha op(A) op(B) + beta C against the definition in double, every
// transposition, tails in M, N and K.
TEST_P(KernelPaths, GemmMatchesTheDefinition) {
  PathGuard g(GetParam().path, GetParam().own_gemm);
  struct Case {
    int m, n, k;
  };
  uint32_t seed = 10;
  for (const Case cs : {Case{1, 1, 1}, Case{13, 17, 300}, Case{130, 33, 600}, Case{7, 45, 70}})
    for (int ta = 0; ta < 2; ++ta)
      for (int tb = 0; tb < 2; ++tb) {
        const int m = cs.m, n = cs.n, k = cs.k;
        const int lda = (ta ? m : k) + 3, ldb = (tb ? k : n) + 5, ldc = n + 2;
        auto a = randv(size_t(ta ? k : m) * lda, ++seed), b = randv(size_t(tb ? n : k) * ldb, ++seed);
        auto c = randv(size_t(m) * ldc, ++seed), c0 = c;
        gemm(ta, tb, m, n, k, 0.75f, a.data(), lda, b.data(), ldb, 0.5f, c.data(), ldc);
        double worst = 0;
        for (int i = 0; i < m; ++i)
          for (int j = 0; j < ldc; ++j) {
            if (j >= n) {
              ASSERT_EQ(c[size_t(i) * ldc + j], c0[size_t(i) * ldc + j]) << "outside the product";
              continue;
            }
            double s = 0, mag = 0;
            for (int p = 0; p < k; ++p) {
              const double xv = ta ? a[size_t(p) * lda + i] : a[size_t(i) * lda + p];
              const double yv = tb ? b[size_t(j) * ldb + p] : b[size_t(p) * ldb + j];
              s += xv * yv;
              mag += std::fabs(xv * yv);
            }
            const double ref = 0.75 * s + 0.5 * c0[size_t(i) * ldc + j];
            worst = std::max(worst, std::fabs(c[size_t(i) * ldc + j] - ref) / (1e-30 + mag + std::fabs(ref)));
          }
        EXPECT_LT(worst, 4e-6 * std::sqrt(double(k))) << m << "x" << n << "x" << k << " ta " << ta << " tb " << tb;
      }
}

// Attention against the definition in double (softmax over all keys).
TEST_P(KernelPaths, AttentionMatchesTheDefinition) {
  PathGuard g(GetParam().path, GetParam().own_gemm);
  const int t = 77, w = 32, heads = 2, dh = w / heads;
  auto qkv = randv(size_t(t) * 3 * w, 9);
  std::vector<float> out(size_t(t) * w);
  AttentionScratch s;
  attention({w, heads, QkvLayout::Split, false}, qkv.data(), t, out.data(), s);
  double worst = 0;
  for (int h = 0; h < heads; ++h)
    for (int i = 0; i < t; ++i) {
      std::vector<double> e(t);
      double mx = -1e300, sum = 0;
      for (int j = 0; j < t; ++j) {
        double d = 0;
        for (int c = 0; c < dh; ++c)
          d += double(qkv[size_t(i) * 3 * w + h * dh + c]) * qkv[size_t(j) * 3 * w + w + h * dh + c];
        e[j] = d / std::sqrt(double(dh));
        mx = std::max(mx, e[j]);
      }
      for (auto& v : e) sum += (v = std::exp(v - mx));
      for (int c = 0; c < dh; ++c) {
        double r = 0;
        for (int j = 0; j < t; ++j) r += e[j] / sum * qkv[size_t(j) * 3 * w + 2 * w + h * dh + c];
        worst = std::max(worst, std::fabs(out[size_t(i) * w + h * dh + c] - r));
      }
    }
  EXPECT_LT(worst, 2e-6);
}

// Our kernels read A in place, or pack it first where its rows are a multiple
// of 4 KiB apart: the same fused multiply-adds in the same order, the same bits.
TEST_P(KernelPaths, PackedAndInPlaceAGiveTheSameBits) {
  PathGuard g(GetParam().path, GetParam().own_gemm);
  if (gemm_backend().rfind("openblas", 0) == 0) GTEST_SKIP() << "products through " << gemm_backend();
  const int m = 150, n = 70, k = 700;
  auto a0 = randv(size_t(m) * k, 5), b = randv(size_t(n) * k, 6);
  std::vector<std::vector<float>> got;
  for (int lda : {k + 3, 1024}) {
    std::vector<float> a(size_t(m) * lda, 0.f), c(size_t(m) * n);
    for (int i = 0; i < m; ++i) std::copy(a0.begin() + size_t(i) * k, a0.begin() + size_t(i + 1) * k, a.begin() + size_t(i) * lda);
    gemm(false, true, m, n, k, 1.f, a.data(), lda, b.data(), k, 0.f, c.data(), n);
    got.push_back(c);
  }
  EXPECT_EQ(got[0], got[1]);
}

// The thread count changes who computes a piece, never the pieces.
TEST_P(KernelPaths, IdenticalForAnyThreadCount) {
  PathGuard g(GetParam().path, GetParam().own_gemm);
  std::vector<Outputs> runs;
  for (int threads : {1, 2, 3}) {
    bpc::set_num_threads(threads);
    runs.push_back(run_all());
  }
  for (size_t r = 1; r < runs.size(); ++r) {
    EXPECT_EQ(runs[0].linear, runs[r].linear) << "linear, run " << r;
    EXPECT_EQ(runs[0].attn, runs[r].attn) << "attention, run " << r;
    EXPECT_EQ(runs[0].causal, runs[r].causal) << "causal attention, run " << r;
  }
}

// Paths differ by rounding only: fp32 sums in another order (and blocking),
// another exp approximation. Products: a K-term fp32 sum with rounding errors
// of random sign is within about 2^-24 sqrt(K) of the sum of the terms'
// magnitudes from the exact value, so two paths are within twice that
// (measured on Zen 3, avx2 against portable: 1.4e-7, a twentieth of it). Attention outputs are convex
// combinations of values ~ 1 over dot products of 32 terms: 2e-6 of 1 + |x|.
TEST(KernelPathsAgree, WithinRoundingOfEachOther) {
  std::vector<std::pair<Variant, Outputs>> got;
  for (Variant v : {Variant{KernelPath::Portable, false}, Variant{KernelPath::Avx2, false},
                    Variant{KernelPath::Avx2, true}, Variant{KernelPath::Avx512, false}}) {
    if (!kernel_path_supported(v.path)) continue;
    PathGuard g(v.path, v.own_gemm);
    got.emplace_back(v, run_all());
  }
  ASSERT_FALSE(got.empty());
  if (got.size() == 1) GTEST_SKIP() << "only the portable path on this CPU";
  const Outputs& ref = got[0].second;  // portable
  for (size_t i = 1; i < got.size(); ++i) {
    const std::string name = variant_name(got[i].first);
    double worst = 0;
    for (size_t e = 0; e < ref.linear.size(); ++e)
      worst = std::max(worst, std::fabs(double(got[i].second.linear[e]) - ref.linear[e]) / ref.linear_mag[e]);
    std::printf("[ paths ] %s vs portable: products max |d| / sum|terms| = %.3g\n", name.c_str(), worst);
    EXPECT_LT(worst, 2 * std::ldexp(1.0, -24) * std::sqrt(double(kK))) << name << " linear";
    if (got[i].first.own_gemm || got[i].first.path == KernelPath::Avx512) {  // OpenBLAS otherwise: the same products
      EXPECT_NE(got[i].second.linear, ref.linear) << name << ": another path should round differently somewhere";
    }
    EXPECT_LT(max_rel(got[i].second.attn, ref.attn), 2e-6) << name << " attention";
    EXPECT_LT(max_rel(got[i].second.causal, ref.causal), 2e-6) << name << " causal attention";
    EXPECT_NE(got[i].second.attn, ref.attn) << name << ": another path should round differently somewhere";
  }
}

TEST(KernelPathsAgree, UnsupportedPathIsRefusedWithTheCpuFeatures) {
  for (KernelPath p : {KernelPath::Avx2, KernelPath::Avx512}) {
    if (kernel_path_supported(p)) continue;
    try {
      set_kernel_path(p);
      ADD_FAILURE() << kernel_path_name(p) << " accepted on a CPU without it";
    } catch (const bpc::InputError& e) {
      EXPECT_NE(std::string(e.what()).find(kernel_path_name(p)), std::string::npos) << e.what();
    }
  }
  EXPECT_TRUE(kernel_path_supported(KernelPath::Portable));
  EXPECT_TRUE(kernel_path_supported(best_kernel_path()));
}

INSTANTIATE_TEST_SUITE_P(All, KernelPaths,
                         ::testing::Values(Variant{KernelPath::Portable, false}, Variant{KernelPath::Avx2, false},
                                           Variant{KernelPath::Avx2, true}, Variant{KernelPath::Avx512, false}),
                         [](const auto& info) { return variant_name(info.param); });

}  // namespace
