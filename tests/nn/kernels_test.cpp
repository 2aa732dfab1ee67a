// Kernel tests against direct double-precision loops written from the
// definitions (independent of the blocked/BLAS code paths), plus properties.
#include <cmath>
#include <cstring>
#include <array>
#include <cstdio>
#include <random>
#include <vector>

#include "blendedpc/core/threads.hpp"
#include "blendedpc/nn/attention.hpp"
#include "blendedpc/nn/ops.hpp"
#include "testing/testing.hpp"

using namespace bpc::nn;

using bpc::testing::randv;

namespace {

// Reference attention in double, straight from the definition.
std::vector<float> naive_attention(const AttentionSpec& sp, const std::vector<float>& qkv, int t,
                                   const float* logw) {
  int w = sp.width, dh = sp.head_dim();
  std::vector<float> out(size_t(t) * w);
  for (int h = 0; h < sp.heads; ++h) {
    auto at = [&](int tok, int which, int c) {
      int off = sp.layout == QkvLayout::PerHeadFused ? 3 * dh * h + which * dh : which * w + h * dh;
      return double(qkv[size_t(tok) * 3 * w + off + c]);
    };
    for (int i = 0; i < t; ++i) {
      std::vector<double> s(t);
      double m = -1e300;
      for (int j = 0; j < t; ++j) {
        double d = 0;
        for (int c = 0; c < dh; ++c) d += at(i, 0, c) * at(j, 1, c);
        s[j] = d / std::sqrt(double(dh)) + (logw ? logw[j] : 0.0);
        if (sp.causal && j > i) s[j] = -1e300;
        m = std::max(m, s[j]);
      }
      double z = 0;
      for (int j = 0; j < t; ++j) z += s[j] <= -1e299 ? 0 : std::exp(s[j] - m);
      for (int c = 0; c < dh; ++c) {
        double o = 0;
        for (int j = 0; j < t; ++j) o += (s[j] <= -1e299 ? 0 : std::exp(s[j] - m)) / z * at(j, 2, c);
        out[size_t(i) * w + h * dh + c] = float(o);
      }
    }
  }
  return out;
}
}  // namespace

TEST(Linear, MatchesDefinitionWithAndWithoutAccumulate) {
  int in = 7, out = 5, rows = 3;
  auto w = randv(size_t(in) * out, 1), b = randv(out, 2), x = randv(size_t(rows) * in, 3);
  Linear l{w.data(), b.data(), in, out};
  std::vector<float> y(size_t(rows) * out, 0.5f), y2 = y;
  l.forward(x.data(), rows, y.data());
  l.forward(x.data(), rows, y2.data(), true);
  for (int r = 0; r < rows; ++r)
    for (int o = 0; o < out; ++o) {
      double ref = b[o];
      for (int i = 0; i < in; ++i) ref += double(x[r * in + i]) * w[o * in + i];
      EXPECT_NEAR(y[r * out + o], ref, 1e-5);
      EXPECT_NEAR(y2[r * out + o], ref + 0.5, 1e-5);
    }
}

TEST(LayerNorm, NormalisesWithPopulationVarianceAndEps) {
  std::vector<float> x = {1, 2, 3, 4}, w = {1, 1, 2, 1}, b = {0, 0, 0, 1}, y(4);
  LayerNorm n{w.data(), b.data(), 4, 1e-5f};
  n.forward(x.data(), 1, y.data());
  double var = 1.25, rstd = 1 / std::sqrt(var + 1e-5);
  EXPECT_NEAR(y[0], -1.5 * rstd, 1e-6);
  EXPECT_NEAR(y[2], 2 * 0.5 * rstd, 1e-6);
  EXPECT_NEAR(y[3], 1.5 * rstd + 1, 1e-6);
}

TEST(Activations, MatchHandComputedValues) {
  std::vector<float> g = {0.f, 1.f, -1.f, 3.f};
  gelu_erf(g.data(), g.size());
  EXPECT_NEAR(g[1], 0.8413447460685429, 1e-6);  // Phi(1)
  EXPECT_NEAR(g[2], -0.15865525393145707, 1e-6);
  EXPECT_NEAR(g[3], 2.9959507790, 1e-6);
  std::vector<float> q = {1.f, -2.f};
  quick_gelu(q.data(), 2);
  EXPECT_NEAR(q[0], 1.0 / (1.0 + std::exp(-1.702)), 1e-6);
  EXPECT_NEAR(q[1], -2.0 / (1.0 + std::exp(3.404)), 1e-6);
}

TEST(TimestepEmbedding, IsCosThenSin) {
  std::vector<float> e(8);
  timestep_embedding(3, 8, e.data());
  for (int k = 0; k < 4; ++k) {
    double f = std::exp(-std::log(10000.0) * k / 4);
    EXPECT_NEAR(e[k], std::cos(3 * f), 1e-6);
    EXPECT_NEAR(e[4 + k], std::sin(3 * f), 1e-6);
  }
}

class AttentionLayouts : public ::testing::TestWithParam<std::tuple<QkvLayout, bool, int>> {};

TEST_P(AttentionLayouts, MatchesDefinition) {
  auto [layout, causal, t] = GetParam();
  AttentionSpec sp{32, 4, layout, causal};
  auto qkv = randv(size_t(t) * 96, 7);
  std::vector<float> out(size_t(t) * 32);
  AttentionScratch s;
  attention(sp, qkv.data(), t, out.data(), s);
  auto ref = naive_attention(sp, qkv, t, nullptr);
  BPC_EXPECT_CLOSE("attention", out.data(), ref.data(), out.size(), 1e-5);
}

INSTANTIATE_TEST_SUITE_P(All, AttentionLayouts,
                         ::testing::Combine(::testing::Values(QkvLayout::PerHeadFused, QkvLayout::Split),
                                            ::testing::Bool(), ::testing::Values(5, 300)));

TEST(Attention, KeyLogWeightEqualsDuplicatedKeys) {
  // Keys 0..2 repeated m times == one copy with + log(m) on its score.
  AttentionSpec sp{16, 2, QkvLayout::PerHeadFused, false};
  int base = 20, m = 5;
  auto qkv = randv(size_t(base) * 48, 11);
  // Expanded: token 0 duplicated m times at the front.
  std::vector<float> big;
  for (int r = 0; r < m; ++r) big.insert(big.end(), qkv.begin(), qkv.begin() + 48);
  big.insert(big.end(), qkv.begin() + 48, qkv.end());
  int tb = base + m - 1;
  std::vector<float> out_big(size_t(tb) * 16), out(size_t(base) * 16), logw(base, 0.f);
  logw[0] = std::log(float(m));
  AttentionScratch s;
  attention(sp, big.data(), tb, out_big.data(), s);
  attention(sp, qkv.data(), base, out.data(), s, 0, -1, logw.data());
  // Rows after the duplicates correspond one to one.
  BPC_EXPECT_CLOSE("collapsed keys", out.data() + 16, out_big.data() + size_t(m) * 16,
                   size_t(base - 1) * 16, 1e-5);
}

// Bit-reproducibility: the vectorised kernels give the same bits wherever the
// buffer starts (Eigen's dynamic maps would peel unaligned heads with scalar code).
TEST(Kernels, ResultsDoNotDependOnBufferAlignment) {
  auto base = randv(1000, 21, 3.f);
  std::vector<float> ref_gelu, ref_soft;
  for (int off = 0; off < 8; ++off) {
    std::vector<float> buf(1000 + 8);
    std::copy(base.begin(), base.end(), buf.begin() + off);
    std::vector<float> g(buf.begin() + off, buf.begin() + off + 1000);
    gelu_erf(buf.data() + off, 1000);
    std::vector<float> gv(buf.begin() + off, buf.begin() + off + 1000);
    std::copy(base.begin(), base.end(), buf.begin() + off);
    softmax_rows(buf.data() + off, 4, 250);
    std::vector<float> sv(buf.begin() + off, buf.begin() + off + 1000);
    if (off == 0) {
      ref_gelu = gv;
      ref_soft = sv;
    } else {
      EXPECT_EQ(gv, ref_gelu) << "offset " << off;
      EXPECT_EQ(sv, ref_soft) << "offset " << off;
    }
  }
  double s = 0;
  for (int j = 0; j < 250; ++j) s += ref_soft[size_t(j)];
  EXPECT_NEAR(s, 1.0, 1e-6);
}

// The thread count changes who computes a piece, never the pieces: bit-identical.
TEST(Kernels, GemmAndAttentionAreIdenticalForAnyThreadCount) {
  const int m = 700, k = 600, n = 130;  // K over several blocks of the AVX-512 kernel
  auto a = randv(size_t(m) * k, 31), b = randv(size_t(n) * k, 32);
  AttentionSpec sp{64, 4, QkvLayout::PerHeadFused, false};
  const int t = 600;
  auto qkv = randv(size_t(t) * 192, 33);
  std::vector<std::vector<float>> g, o;
  for (int threads : {1, 2, 3}) {
    bpc::set_num_threads(threads);
    std::vector<float> c(size_t(m) * n), out(size_t(t) * 64);
    gemm(false, true, m, n, k, 1.f, a.data(), k, b.data(), k, 0.f, c.data(), n);
    AttentionScratch s;
    attention(sp, qkv.data(), t, out.data(), s);
    g.push_back(c);
    o.push_back(out);
  }
  bpc::set_num_threads(0);
  EXPECT_EQ(g[0], g[1]);
  EXPECT_EQ(g[0], g[2]);
  EXPECT_EQ(o[0], o[1]);
  EXPECT_EQ(o[0], o[2]);
}

// nn::gemm against the definition in double: every transposition, tails in
// M, N and K (K over several blocks), leading dimensions wider than the
// operands, alpha and beta, and the serial and threaded paths.
TEST(Gemm, MatchesTheDefinitionForEveryShapeAndTransposition) {
  struct Case {
    int m, n, k;
  };
  const Case cases[] = {{1, 1, 1}, {13, 17, 300}, {37, 45, 70}, {130, 33, 600}, {300, 95, 257}, {5, 64, 4100}, {260, 520, 64}};
  std::printf("[ gemm ] backend %s\n", gemm_backend().c_str());
  uint32_t seed = 100;
  for (const auto& cs : cases)
    for (int ta = 0; ta < 2; ++ta)
      for (int tb = 0; tb < 2; ++tb)
        for (float beta : {0.f, 0.5f})
        // rows of A a multiple of 4 KiB apart too: the AVX-512 kernel packs such an A instead of reading it in place
        for (bool lda_4k : {false, true}) {
          const int m = cs.m, n = cs.n, k = cs.k;
          const int lda = lda_4k ? ((ta ? m : k) / 1024 + 1) * 1024 : (ta ? m : k) + 3;
          const int ldb = (tb ? k : n) + 5, ldc = n + 7;
          auto a = randv(size_t(ta ? k : m) * lda, ++seed), b = randv(size_t(tb ? n : k) * ldb, ++seed);
          auto c = randv(size_t(m) * ldc, ++seed);
          auto c0 = c;
          const float alpha = 0.75f;
          gemm(ta, tb, m, n, k, alpha, a.data(), lda, b.data(), ldb, beta, c.data(), ldc);
          double worst = 0;
          for (int i = 0; i < m; ++i)
            for (int j = 0; j < ldc; ++j) {
              if (j >= n) {  // outside the product: untouched
                ASSERT_EQ(c[size_t(i) * ldc + j], c0[size_t(i) * ldc + j]);
                continue;
              }
              double s = 0, mag = 0;
              for (int p = 0; p < k; ++p) {
                double x = ta ? a[size_t(p) * lda + i] : a[size_t(i) * lda + p];
                double y = tb ? b[size_t(j) * ldb + p] : b[size_t(p) * ldb + j];
                s += x * y;
                mag += std::fabs(x * y);
              }
              const double ref = alpha * s + beta * c0[size_t(i) * ldc + j];
              // fp32 accumulation: error within a few ulp of the sum of magnitudes
              const double err = std::fabs(c[size_t(i) * ldc + j] - ref) / (1e-30 + mag + std::fabs(ref));
              worst = std::max(worst, err);
            }
          EXPECT_LT(worst, 4e-6 * std::sqrt(double(k))) << m << "x" << n << "x" << k << " ta " << ta << " tb " << tb
                                                         << " lda " << lda;
        }
}

// A read in place and A packed are the same fused multiply-adds in the same
// order: the same bits.
TEST(Gemm, PackedAndInPlaceAGiveTheSameBits) {
  if (gemm_backend() != "avx512" && gemm_backend() != "avx2")
    GTEST_SKIP() << "a property of our own kernels; backend " << gemm_backend();
  const int m = 150, n = 70, k = 700;
  std::vector<float> first;
  for (int lda : {k + 3, 1024}) {
    auto a0 = randv(size_t(m) * k, 5), b = randv(size_t(n) * k, 6);
    std::vector<float> a(size_t(m) * lda, 0.f), c(size_t(m) * n);
    for (int i = 0; i < m; ++i)
      for (int p = 0; p < k; ++p) a[size_t(i) * lda + p] = a0[size_t(i) * k + p];
    gemm(false, true, m, n, k, 1.f, a.data(), lda, b.data(), k, 0.f, c.data(), n);
    if (first.empty())
      first = c;
    else
      EXPECT_EQ(0, std::memcmp(first.data(), c.data(), sizeof(float) * c.size())) << "lda " << lda;
  }
}

TEST(Gemm, ZeroKScalesC) {
  std::vector<float> c = {1.f, 2.f, std::nanf(""), 4.f};
  gemm(false, false, 2, 2, 0, 1.f, nullptr, 1, nullptr, 2, 0.f, c.data(), 2);
  EXPECT_EQ(c, std::vector<float>(4, 0.f));  // beta 0: C is overwritten, not read
  std::vector<float> d = {1.f, 2.f, 3.f, 4.f};
  gemm(false, false, 2, 2, 0, 1.f, nullptr, 1, nullptr, 2, 2.f, d.data(), 2);
  EXPECT_EQ(d, (std::vector<float>{2.f, 4.f, 6.f, 8.f}));
}

// A product run inside a parallel region (as attention's tasks do) gives the
// same bits as the threaded one outside.
TEST(Gemm, InsideAParallelRegionEqualsOutside) {
  const int m = 400, n = 200, k = 600;
  auto a = randv(size_t(m) * k, 71), b = randv(size_t(k) * n, 72);
  std::vector<float> outside(size_t(m) * n), inside(size_t(m) * n);
  bpc::set_num_threads(2);
  gemm(false, false, m, n, k, 1.f, a.data(), k, b.data(), n, 0.f, outside.data(), n);
#pragma omp parallel num_threads(2)
  {
#pragma omp single
    gemm(false, false, m, n, k, 1.f, a.data(), k, b.data(), n, 0.f, inside.data(), n);
  }
  bpc::set_num_threads(0);
  EXPECT_EQ(inside, outside);
}

namespace {
float round_bf16(float f) {  // round to nearest even, as the kernel packs
  uint32_t u;
  std::memcpy(&u, &f, 4);
  u += 0x7fffu + ((u >> 16) & 1u);
  u &= 0xffff0000u;
  std::memcpy(&f, &u, 4);
  return f;
}
struct PrecisionGuard {
  explicit PrecisionGuard(Precision p) { set_precision(p); }
  ~PrecisionGuard() { set_precision(Precision::F32); }
};
}  // namespace

// The fast profile's Linear: exactly the product of the bf16-rounded operands
// (computed here in double), up to fp32 accumulation; odd K, tails, bias, accumulate.
TEST(Bf16, LinearIsTheProductOfRoundedOperands) {
  PrecisionGuard g(Precision::BF16);
  if (precision() != Precision::BF16) GTEST_SKIP() << "no AVX512-BF16 on this CPU";
  for (auto [rows, in, out] : {std::array<int, 3>{1, 3, 5}, {37, 301, 70}, {260, 512, 96}, {700, 33, 130}}) {
    auto w = randv(size_t(out) * in, 81 + in), b = randv(size_t(out), 82), x = randv(size_t(rows) * in, 83 + out);
    Linear lin;
    lin.in = in;
    lin.out = out;
    lin.weight = w.data();
    lin.bias = b.data();
    for (bool acc : {false, true}) {
      std::vector<float> y = randv(size_t(rows) * out, 84), y0 = y;
      lin.forward(x.data(), rows, y.data(), acc);
      double worst = 0;
      for (int r = 0; r < rows; ++r)
        for (int o = 0; o < out; ++o) {
          double s = 0, mag = 0;
          for (int i = 0; i < in; ++i) {
            double p = double(round_bf16(x[size_t(r) * in + i])) * round_bf16(w[size_t(o) * in + i]);
            s += p;
            mag += std::fabs(p);
          }
          const double ref = s + b[size_t(o)] + (acc ? y0[size_t(r) * out + o] : 0.0);
          worst = std::max(worst, std::fabs(y[size_t(r) * out + o] - ref) / (1e-30 + mag + std::fabs(ref)));
        }
      EXPECT_LT(worst, 4e-6 * std::sqrt(double(in))) << rows << "x" << in << "x" << out << " acc " << acc;
    }
  }
}

// bf16 attention against the fp32 definition: the deviation bf16 rounding
// allows (scores and weights rounded to 8 bits), and bit-identical for any
// thread count.
TEST(Bf16, AttentionIsCloseToDefinitionAndThreadInvariant) {
  PrecisionGuard g(Precision::BF16);
  if (precision() != Precision::BF16) GTEST_SKIP() << "no AVX512-BF16 on this CPU";
  for (bool causal : {false, true}) {
    AttentionSpec sp{64, 4, causal ? QkvLayout::Split : QkvLayout::PerHeadFused, causal};
    const int t = 301;
    auto qkv = randv(size_t(t) * 192, 91);
    auto ref = naive_attention(sp, qkv, t, nullptr);
    std::vector<std::vector<float>> outs;
    for (int threads : {1, 2, 3}) {
      bpc::set_num_threads(threads);
      std::vector<float> out(size_t(t) * 64);
      AttentionScratch s;
      attention(sp, qkv.data(), t, out.data(), s);
      outs.push_back(out);
    }
    bpc::set_num_threads(0);
    double worst = 0, mx = 0;
    for (size_t i = 0; i < ref.size(); ++i) {
      worst = std::max(worst, double(std::fabs(outs[0][i] - ref[i])));
      mx = std::max(mx, double(std::fabs(ref[i])));
    }
    std::printf("[ bf16 ] attention causal=%d max|d| = %.3e (max|ref| %.3f)\n", int(causal), worst, mx);
    EXPECT_LT(worst, 3e-2 * std::max(1.0, mx));
    EXPECT_EQ(outs[0], outs[1]);
    EXPECT_EQ(outs[0], outs[2]);
  }
}

// The bf16 packing belongs to the Linear: a new Linear over a buffer that once
// held other weights (a model freed and another loaded at the same address)
// never sees the old packing.
TEST(Bf16, PackedWeightsBelongToTheLinearNotTheAddress) {
  PrecisionGuard g(Precision::BF16);
  if (precision() != Precision::BF16) GTEST_SKIP() << "no AVX512-BF16 on this CPU";
  const int in = 64, out = 48, rows = 5;
  std::vector<float> buf = randv(size_t(out) * in, 201), x = randv(size_t(rows) * in, 202);
  auto run = [&](const Linear& l) {
    std::vector<float> y(size_t(rows) * out);
    l.forward(x.data(), rows, y.data());
    return y;
  };
  Linear a;
  a.in = in, a.out = out, a.weight = buf.data();
  const auto ya = run(a);
  const std::vector<float> other = randv(size_t(out) * in, 203);
  std::copy(other.begin(), other.end(), buf.begin());
  Linear b;
  b.in = in, b.out = out, b.weight = buf.data();
  const auto yb = run(b);
  EXPECT_NE(ya, yb);
  Linear c;  // reference: a fresh buffer with the second weights
  std::vector<float> fresh = other;
  c.in = in, c.out = out, c.weight = fresh.data();
  EXPECT_EQ(yb, run(c));
}
