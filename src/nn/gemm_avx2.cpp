// Our own single-precision kernels for AVX2+FMA CPUs: the product and the
// attention pieces (packed B, the exponential with the row sums), compiled
// with target attributes and chosen at run time (nn/kernel_path.hpp).
//
// The same GotoBLAS-style blocking as gemm_avx512.cpp with 256-bit vectors:
// C is cut into 6 x 16 register tiles (12 accumulators, two B vectors and one
// broadcast: 15 of the 16 ymm registers), K into blocks of kKc, B is packed
// per K block, A is read in place or packed.
//
// Reproducibility: every element of C is the same sequence of fused
// multiply-adds over k in increasing order (restarting at each K block, the
// blocks added to C in order), whatever tile, thread or tail path computes it.
#include "gemm_avx512.hpp"
#include "kernel_common.hpp"

#if defined(__x86_64__)

#include <immintrin.h>
#include <omp.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <mutex>
#include <utility>

#define BPC_AVX2 __attribute__((target("avx2,fma")))

namespace bpc::nn::detail {

namespace {

constexpr int kRows = 6;     // rows per register tile
constexpr int kCols = 16;    // columns per register tile (two ymm)
constexpr int kDepth = 256;  // K block: a B panel is 16 KiB (L1)
constexpr int kRowBlock = 96;  // rows of A per task (16 tiles)

thread_local AlignedBuf<float> t_pack_a2;
thread_local AlignedBuf<float> t_pack_b2;
AlignedBuf<float> g_pack_b2;
std::mutex g_pack_b2_mutex;

// Masks of the first `n` (0..8) lanes.
BPC_AVX2 inline __m256i lanes(int n) {
  const __m256i idx = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
  return _mm256_cmpgt_epi32(_mm256_set1_epi32(n), idx);
}

// op(A) rows [i0, i0 + mb) x k [p0, p0 + kc) -> tiles of kRows rows, each kc
// groups of kRows values (rows beyond mb zero).
void pack_a(const float* a, int lda, bool trans, int i0, int mb, int p0, int kc, float* dst) {
  for (int t0 = 0; t0 < mb; t0 += kRows) {
    const int rows = std::min(kRows, mb - t0);
    float* d = dst + size_t(t0) * kc;
    for (int p = 0; p < kc; ++p) {
      float* dp = d + size_t(p) * kRows;
      for (int r = 0; r < rows; ++r)
        dp[r] = trans ? a[size_t(p0 + p) * lda + i0 + t0 + r] : a[size_t(i0 + t0 + r) * lda + p0 + p];
      for (int r = rows; r < kRows; ++r) dp[r] = 0.f;
    }
  }
}

// op(B) columns [j0, j0 + kCols) (clipped to n) x k [p0, p0 + kc) -> kc rows
// of kCols (columns beyond n zero).
void pack_b_panel(const float* b, int ldb, bool trans, int n, int j0, int p0, int kc, float* dst) {
  const int cols = std::min(kCols, n - j0);
  for (int p = 0; p < kc; ++p) {
    float* d = dst + size_t(p) * kCols;
    if (!trans) {
      std::memcpy(d, b + size_t(p0 + p) * ldb + j0, sizeof(float) * cols);
    } else {
      for (int c = 0; c < cols; ++c) d[c] = b[size_t(j0 + c) * ldb + p0 + p];
    }
    for (int c = cols; c < kCols; ++c) d[c] = 0.f;
  }
}

// C tile (R rows x cols valid) (=|+=) alpha * A * Bpanel; see gemm_avx512.cpp's
// tile(): A packed (a[p * kRows + i]) or in place (row i at a + i * lda), the
// same fused multiply-adds in the same order either way.
template <int R, bool kInPlace>
BPC_AVX2 void tile(int kc, const float* __restrict a, int lda, const float* __restrict b, float* c, int ldc, int cols,
                   float alpha, float beta, bool first, const float* bias) {
  __m256 acc0[R], acc1[R];
#pragma GCC unroll 8
  for (int i = 0; i < R; ++i) acc0[i] = acc1[i] = _mm256_setzero_ps();
  for (int p = 0; p < kc; ++p) {
    const __m256 b0 = _mm256_loadu_ps(b + size_t(p) * kCols);
    const __m256 b1 = _mm256_loadu_ps(b + size_t(p) * kCols + 8);
#pragma GCC unroll 8
    for (int i = 0; i < R; ++i) {
      const __m256 av = _mm256_broadcast_ss(kInPlace ? a + size_t(i) * lda + p : a + size_t(p) * kRows + i);
      acc0[i] = _mm256_fmadd_ps(av, b0, acc0[i]);
      acc1[i] = _mm256_fmadd_ps(av, b1, acc1[i]);
    }
  }
  const __m256i m0 = lanes(std::min(cols, 8)), m1 = lanes(std::max(0, cols - 8));
  const __m256 va = _mm256_set1_ps(alpha), vb = _mm256_set1_ps(first ? beta : 1.f);
  const bool read_c = !(first && beta == 0.f), add_bias = first && bias;
  const __m256 bias0 = add_bias ? _mm256_maskload_ps(bias, m0) : _mm256_setzero_ps();
  const __m256 bias1 = add_bias ? _mm256_maskload_ps(bias + 8, m1) : _mm256_setzero_ps();
#pragma GCC unroll 8
  for (int i = 0; i < R; ++i) {
    float* cr = c + size_t(i) * ldc;
    __m256 r0 = _mm256_mul_ps(va, acc0[i]), r1 = _mm256_mul_ps(va, acc1[i]);
    if (add_bias) {
      r0 = _mm256_add_ps(r0, bias0);
      r1 = _mm256_add_ps(r1, bias1);
    }
    if (read_c) {
      r0 = _mm256_fmadd_ps(vb, _mm256_maskload_ps(cr, m0), r0);
      r1 = _mm256_fmadd_ps(vb, _mm256_maskload_ps(cr + 8, m1), r1);
    }
    _mm256_maskstore_ps(cr, m0, r0);
    _mm256_maskstore_ps(cr + 8, m1, r1);
  }
}

using TileFn = void (*)(int, const float*, int, const float*, float*, int, int, float, float, bool, const float*);
template <bool kInPlace, int... R>
constexpr auto make_tiles(std::integer_sequence<int, R...>) {
  return std::array<TileFn, sizeof...(R)>{&tile<R + 1, kInPlace>...};
}
constexpr auto kPacked = make_tiles<false>(std::make_integer_sequence<int, kRows>{});
constexpr auto kInPlace = make_tiles<true>(std::make_integer_sequence<int, kRows>{});

// Rows [i0, i0 + mb) of C for one K block against packed B (all panels). A
// without transpose is read in place unless its rows are a multiple of 4 KiB
// apart (the tile's rows would share L1 sets; see gemm_avx512.cpp).
void rows_block(const Gemm& g, int i0, int mb, int p0, int kc, const float* bp, float* ap) {
  const bool direct = !g.trans_a && size_t(g.lda) * sizeof(float) % 4096 != 0;
  if (!direct) pack_a(g.a, g.lda, g.trans_a, i0, mb, p0, kc, ap);
  const bool first = p0 == 0;
  const int panels = (g.n + kCols - 1) / kCols;
  for (int jp = 0; jp < panels; ++jp) {
    const float* b = bp + size_t(jp) * kc * kCols;
    const int j0 = jp * kCols, cols = std::min(kCols, g.n - j0);
    const float* bias = g.bias ? g.bias + j0 : nullptr;
    for (int t0 = 0; t0 < mb; t0 += kRows) {
      const int rows = std::min(kRows, mb - t0);
      float* c = g.c + size_t(i0 + t0) * g.ldc + j0;
      if (direct)
        kInPlace[rows - 1](kc, g.a + size_t(i0 + t0) * g.lda + p0, g.lda, b, c, g.ldc, cols, g.alpha, g.beta, first,
                           bias);
      else
        kPacked[rows - 1](kc, ap + size_t(t0) * kc, 0, b, c, g.ldc, cols, g.alpha, g.beta, first, bias);
    }
  }
}

size_t packed_floats(int n, int k) { return size_t((n + kCols - 1) / kCols) * size_t(k) * kCols; }

void pack_all(bool trans_b, int n, int k, const float* b, int ldb, float* dst) {
  const int panels = (n + kCols - 1) / kCols;
  for (int p0 = 0; p0 < k; p0 += kDepth) {
    const int kc = std::min(kDepth, k - p0);
    float* blk = dst + size_t(p0) * panels * kCols;
    for (int jp = 0; jp < panels; ++jp) pack_b_panel(b, ldb, trans_b, n, jp * kCols, p0, kc, blk + size_t(jp) * kc * kCols);
  }
}

void prepacked(int m, int n, int k, float alpha, const float* a, int lda, const PackedB& bp, float beta, float* c,
               int ldc) {
  const int panels_all = (bp.n + kCols - 1) / kCols;
  const int panels = (n + kCols - 1) / kCols;
  for (int p0 = 0; p0 < k; p0 += kDepth) {
    const int kc_packed = std::min(kDepth, bp.k - p0);
    const int kc = std::min(kc_packed, k - p0);
    const float* blk = bp.data + size_t(p0) * panels_all * kCols;
    const bool first = p0 == 0;
    for (int jp = 0; jp < panels; ++jp) {
      const float* b = blk + size_t(jp) * kc_packed * kCols;
      const int j0 = jp * kCols, cols = std::min(kCols, n - j0);
      for (int i0 = 0; i0 < m; i0 += kRows) {
        const int rows = std::min(kRows, m - i0);
        kInPlace[rows - 1](kc, a + size_t(i0) * lda + p0, lda, b, c + size_t(i0) * ldc + j0, ldc, cols, alpha, beta,
                           first, nullptr);
      }
    }
  }
}

// 2^x on 8 lanes, as exp2_16 in gemm_avx512.cpp (the same Cephes polynomial;
// 2^n built in the exponent field, n in [-126, 0] for the x <= 0 used here);
// lanes below -126 (incl. -inf) give exactly 0.
BPC_AVX2 inline __m256 exp2_8(__m256 x) {
  const __m256 live = _mm256_cmp_ps(x, _mm256_set1_ps(-126.f), _CMP_GE_OQ);
  const __m256 xc = _mm256_min_ps(_mm256_max_ps(x, _mm256_set1_ps(-126.f)), _mm256_set1_ps(127.f));
  const __m256 n = _mm256_round_ps(xc, _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC);
  const __m256 r = _mm256_sub_ps(xc, n);
  __m256 p = _mm256_set1_ps(1.535336188319500e-4f);
  p = _mm256_fmadd_ps(p, r, _mm256_set1_ps(1.339887440266574e-3f));
  p = _mm256_fmadd_ps(p, r, _mm256_set1_ps(9.618437357674640e-3f));
  p = _mm256_fmadd_ps(p, r, _mm256_set1_ps(5.550332471162809e-2f));
  p = _mm256_fmadd_ps(p, r, _mm256_set1_ps(2.402264791363012e-1f));
  p = _mm256_fmadd_ps(p, r, _mm256_set1_ps(6.931472028550421e-1f));
  p = _mm256_fmadd_ps(p, r, _mm256_set1_ps(1.f));
  const __m256i e = _mm256_slli_epi32(_mm256_add_epi32(_mm256_cvtps_epi32(n), _mm256_set1_epi32(127)), 23);
  return _mm256_and_ps(_mm256_mul_ps(p, _mm256_castsi256_ps(e)), live);
}

BPC_AVX2 void exp_rows(float* x, int rows, int cols, int ld, float* sums, const float* add) {
  const int full = cols / 8, rem = cols % 8;
  const __m256i tail = lanes(rem);
  const __m256 log2e = _mm256_set1_ps(1.44269504088896341f);
  auto value = [&](const float* xr, int j, bool whole) BPC_AVX2 {
    __m256 v = whole ? _mm256_loadu_ps(xr + 8 * j) : _mm256_maskload_ps(xr + 8 * j, tail);
    if (add) v = _mm256_add_ps(v, whole ? _mm256_loadu_ps(add + 8 * j) : _mm256_maskload_ps(add + 8 * j, tail));
    return v;
  };
  for (int r = 0; r < rows; ++r) {
    float* xr = x + size_t(r) * ld;
    __m256 mx = _mm256_set1_ps(-INFINITY);
    for (int j = 0; j < full; ++j) mx = _mm256_max_ps(mx, value(xr, j, true));
    if (rem) mx = _mm256_max_ps(mx, _mm256_blendv_ps(_mm256_set1_ps(-INFINITY), value(xr, full, false),
                                                     _mm256_castsi256_ps(tail)));
    alignas(32) float lane[8];
    _mm256_store_ps(lane, mx);
    float m = lane[0];
    for (int l = 1; l < 8; ++l) m = std::max(m, lane[l]);
    const __m256 vm = _mm256_set1_ps(m == -INFINITY ? 0.f : m * 1.44269504088896341f);
    __m256 acc = _mm256_setzero_ps();
    for (int j = 0; j < full; ++j) {
      const __m256 e = exp2_8(_mm256_fmsub_ps(value(xr, j, true), log2e, vm));
      _mm256_storeu_ps(xr + 8 * j, e);
      acc = _mm256_add_ps(acc, e);
    }
    if (rem) {
      const __m256 e =
          _mm256_and_ps(exp2_8(_mm256_fmsub_ps(value(xr, full, false), log2e, vm)), _mm256_castsi256_ps(tail));
      _mm256_maskstore_ps(xr + 8 * full, tail, e);
      acc = _mm256_add_ps(acc, e);
    }
    _mm256_store_ps(lane, acc);  // the 8 lane sums in lane order: bit-reproducible
    float s = 0.f;
    for (float v : lane) s += v;
    sums[r] = s;
  }
}

void gemm_all(const Gemm& g) {
  const int panels = (g.n + kCols - 1) / kCols;
  const int mblocks = (g.m + kRowBlock - 1) / kRowBlock;
  const bool parallel = !omp_in_parallel() && omp_get_max_threads() > 1 && size_t(g.m) * g.n * g.k >= (1u << 21);
  if (g.k == 0) {  // C = beta * C (+ bias)
    for (int i = 0; i < g.m; ++i)
      for (int j = 0; j < g.n; ++j) {
        float& c = g.c[size_t(i) * g.ldc + j];
        c = (g.beta == 0.f ? 0.f : g.beta * c) + (g.bias ? g.bias[j] : 0.f);
      }
    return;
  }
  if (!parallel) {
    for (int p0 = 0; p0 < g.k; p0 += kDepth) {
      const int kc = std::min(kDepth, g.k - p0);
      float* bp = t_pack_b2.get(size_t(panels) * kc * kCols);
      for (int jp = 0; jp < panels; ++jp)
        pack_b_panel(g.b, g.ldb, g.trans_b, g.n, jp * kCols, p0, kc, bp + size_t(jp) * kc * kCols);
      float* ap = t_pack_a2.get(size_t(kRowBlock) * kDepth);
      for (int mb = 0; mb < mblocks; ++mb)
        rows_block(g, mb * kRowBlock, std::min(kRowBlock, g.m - mb * kRowBlock), p0, kc, bp, ap);
    }
    return;
  }
  std::lock_guard<std::mutex> lock(g_pack_b2_mutex);
  const int kblocks = (g.k + kDepth - 1) / kDepth;
  float* bp = g_pack_b2.get(packed_floats(g.n, g.k));
#pragma omp parallel
  {
#pragma omp for schedule(static)
    for (int pi = 0; pi < kblocks * panels; ++pi) {
      const int p0 = (pi / panels) * kDepth, jp = pi % panels;
      const int kc = std::min(kDepth, g.k - p0);
      pack_b_panel(g.b, g.ldb, g.trans_b, g.n, jp * kCols, p0, kc,
                   bp + size_t(p0) * panels * kCols + size_t(jp) * kc * kCols);
    }
    float* ap = t_pack_a2.get(size_t(kRowBlock) * kDepth);
#pragma omp for schedule(dynamic, 1)
    for (int mb = 0; mb < mblocks; ++mb)
      for (int p0 = 0; p0 < g.k; p0 += kDepth)
        rows_block(g, mb * kRowBlock, std::min(kRowBlock, g.m - mb * kRowBlock), p0, std::min(kDepth, g.k - p0),
                   bp + size_t(p0) * panels * kCols, ap);
  }
}

}  // namespace

const Fp32Kernels& avx2_kernels() {
  // 24 query rows: a scores block of 4096 keys is 390 KiB, inside a Zen 3 core's 512 KiB L2
  // (48 rows measured 3-12 % slower on the SDF grid there).
  static const Fp32Kernels k{"avx2", 24, &packed_floats, &pack_all, &prepacked, &exp_rows, &gemm_all};
  return k;
}

}  // namespace bpc::nn::detail

#else  // not x86-64: never selected (kernel_path_supported(Avx2) is false)

namespace bpc::nn::detail {
const Fp32Kernels& avx2_kernels() {
  static const Fp32Kernels k{"avx2", 48, nullptr, nullptr, nullptr, nullptr, nullptr};
  return k;
}
}  // namespace bpc::nn::detail

#endif
