// Our own single-precision GEMM for AVX-512 CPUs.
//
// Why: the BLAS this project links (Debian 12's OpenBLAS 0.3.21) runs its AVX2
// "Haswell" kernels on AMD's AVX-512 chips (the environment pins
// OPENBLAS_CORETYPE there, since that build's AVX-512 kernels are not trusted
// on them), which is half of what the cores can do. This is a plain
// GotoBLAS-style product: C is cut into MR x NR register tiles, K into blocks
// of kKc, B is packed once per K block and shared by the threads; A is read
// in place or (transposed, or rows 4 KiB apart) packed by each thread for its
// own rows.
//
// Reproducibility: every element of C is the same sequence of fused
// multiply-adds over k in increasing order (restarting at each K block, the
// blocks added to C in order), whatever tile, thread or tail path computes it,
// so results do not depend on the thread count or on how M and N are split.
#include "gemm_avx512.hpp"
#include "kernel_common.hpp"

#include "blendedpc/nn/kernel_path.hpp"

#if defined(__x86_64__)

#include <immintrin.h>
#include <omp.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <mutex>
#include <new>
#include <utility>


namespace bpc::nn::detail {

namespace {

thread_local AlignedBuf<float> t_pack_a;
thread_local AlignedBuf<float> t_pack_b;  // B panels when the product runs on one thread
AlignedBuf<float> g_pack_b;               // shared B panels of the parallel path
std::mutex g_pack_b_mutex;

// Packs rows [i0, i0 + mb) x k-range [p0, p0 + kc) of op(A) into tiles of kMr
// rows: tile t holds kc groups of kMr values (row-padded with zeros). Rows of
// A (no transpose) go through 16 x 16 register transposes, 16 k at a time.
BPC_AVX512 void pack_a(const float* a, int lda, bool trans, int i0, int mb, int p0, int kc, float* dst) {
  static_assert(kMr <= 16, "one transpose covers a tile's rows");
  for (int t0 = 0; t0 < mb; t0 += kMr) {
    const int rows = std::min(kMr, mb - t0);
    float* d = dst + size_t(t0) * kc;
    if (!trans) {
      const __mmask16 out = __mmask16((1u << kMr) - 1);
      for (int pb = 0; pb < kc; pb += 16) {
        const int w = std::min(16, kc - pb);
        const __mmask16 in = w == 16 ? __mmask16(0xFFFF) : __mmask16((1u << w) - 1);
        __m512 r[16];
        for (int i = 0; i < 16; ++i)
          r[i] = i < rows ? _mm512_maskz_loadu_ps(in, a + size_t(i0 + t0 + i) * lda + p0 + pb) : _mm512_setzero_ps();
        transpose16(r);
        for (int q = 0; q < w; ++q) _mm512_mask_storeu_ps(d + size_t(pb + q) * kMr, out, r[q]);
      }
      continue;
    }
    for (int p = 0; p < kc; ++p) {
      const float* src = a + size_t(p0 + p) * lda + i0 + t0;
      for (int r = 0; r < rows; ++r) d[size_t(p) * kMr + r] = src[r];
    }
    for (int r = rows; r < kMr; ++r)
      for (int p = 0; p < kc; ++p) d[size_t(p) * kMr + r] = 0.f;
  }
}

// Packs columns [j0, j0 + kNr) (clipped to n) x k-range of op(B): kc rows of
// kNr. op(B) = B^T (rows of B are columns of op(B)) goes through 16 x 16
// register transposes.
BPC_AVX512 void pack_b_panel(const float* b, int ldb, bool trans, int n, int j0, int p0, int kc, float* dst) {
  const int cols = std::min(kNr, n - j0);
  if (!trans) {
    for (int p = 0; p < kc; ++p) {
      const float* src = b + size_t(p0 + p) * ldb + j0;
      float* d = dst + size_t(p) * kNr;
      std::memcpy(d, src, sizeof(float) * cols);
      for (int c = cols; c < kNr; ++c) d[c] = 0.f;
    }
    return;
  }
  for (int pb = 0; pb < kc; pb += 16) {
    const int w = std::min(16, kc - pb);
    const __mmask16 in = w == 16 ? __mmask16(0xFFFF) : __mmask16((1u << w) - 1);
    for (int h = 0; h < kNr; h += 16) {
      __m512 r[16];
      for (int i = 0; i < 16; ++i)
        r[i] = h + i < cols ? _mm512_maskz_loadu_ps(in, b + size_t(j0 + h + i) * ldb + p0 + pb) : _mm512_setzero_ps();
      transpose16(r);
      for (int q = 0; q < w; ++q) _mm512_storeu_ps(dst + size_t(pb + q) * kNr + h, r[q]);
    }
  }
}

// C tile (R rows x cols valid) (=|+=) alpha * A * Bpanel, R accumulator rows:
// a short tile costs only its rows, and each element is computed as in a full
// one. first: this is the first K block, C = alpha*acc + beta*C (beta 0: C not
// read). A is read packed (pack_a: kc groups of kMr, a[p * kMr + i]; lda
// unused) or, kInPlace, in place (row i at a + i * lda, k contiguous); both
// do the same fused multiply-adds in the same order.
template <int R, bool kInPlace>
BPC_AVX512 void tile(int kc, const float* __restrict a, int lda, const float* __restrict b, float* c, int ldc,
                     int cols, float alpha, float beta, bool first, const float* bias) {
  __m512 acc0[R], acc1[R];
  #pragma GCC unroll 16
  for (int i = 0; i < R; ++i) acc0[i] = acc1[i] = _mm512_setzero_ps();
  for (int p = 0; p < kc; ++p) {
    const __m512 b0 = _mm512_loadu_ps(b + size_t(p) * kNr);
    const __m512 b1 = _mm512_loadu_ps(b + size_t(p) * kNr + 16);
    #pragma GCC unroll 16
    for (int i = 0; i < R; ++i) {
      const __m512 av = _mm512_set1_ps(kInPlace ? a[size_t(i) * lda + p] : a[size_t(p) * kMr + i]);
      acc0[i] = _mm512_fmadd_ps(av, b0, acc0[i]);
      acc1[i] = _mm512_fmadd_ps(av, b1, acc1[i]);
    }
  }
  const TileStore st(cols, alpha, beta, first, bias);
  #pragma GCC unroll 16
  for (int i = 0; i < R; ++i) st.row(c + size_t(i) * ldc, acc0[i], acc1[i]);
}

using TileFn = void (*)(int, const float*, int, const float*, float*, int, int, float, float, bool, const float*);
template <bool kInPlace, int... R>
constexpr auto make_tiles(std::integer_sequence<int, R...>) {
  return std::array<TileFn, sizeof...(R)>{&tile<R + 1, kInPlace>...};
}
// k...Tiles[r - 1]: the tile of r rows.
constexpr auto kPackedTiles = make_tiles<false>(std::make_integer_sequence<int, kMr>{});
constexpr auto kInPlaceTiles = make_tiles<true>(std::make_integer_sequence<int, kMr>{});

// Rows [i0, i0 + mb) of C for one K block, against packed B (all n panels).
// A without transpose is read in place (rows contiguous in k), unless its
// rows are a multiple of 4 KiB apart: then the 12 rows of a tile fall in the
// same L1 sets (measured: [4098, 2048] x [2048, 512] runs 10 % slower in
// place, [4098, 512] x [512, 512] 10 % faster) and A is packed first, as a
// transposed A always is. Both tile kinds do the same fused multiply-adds.
void rows_block(const Gemm& g, int i0, int mb, int p0, int kc, const float* bp, float* ap) {
  const bool direct = !g.trans_a && size_t(g.lda) * sizeof(float) % 4096 != 0;
  if (!direct) pack_a(g.a, g.lda, g.trans_a, i0, mb, p0, kc, ap);
  const bool first = p0 == 0;
  const int panels = (g.n + kNr - 1) / kNr;
  for (int jp = 0; jp < panels; ++jp) {
    const float* b = bp + size_t(jp) * kc * kNr;
    const int j0 = jp * kNr, cols = std::min(kNr, g.n - j0);
    const float* bias = g.bias ? g.bias + j0 : nullptr;
    for (int t0 = 0; t0 < mb; t0 += kMr) {
      const int rows = std::min(kMr, mb - t0);
      float* c = g.c + size_t(i0 + t0) * g.ldc + j0;
      if (direct)
        kInPlaceTiles[rows - 1](kc, g.a + size_t(i0 + t0) * g.lda + p0, g.lda, b, c, g.ldc, cols, g.alpha, g.beta, first,
                                bias);
      else
        kPackedTiles[rows - 1](kc, ap + size_t(t0) * kc, 0, b, c, g.ldc, cols, g.alpha, g.beta, first, bias);
    }
  }
}

// 2^x on 16 lanes: 2^n * p(r), n = round(x), r = x - n (exact), |r| <= 1/2,
// p Cephes' exp2f polynomial (relative error below 1e-7 on [-1/2, 1/2]);
// lanes below -126 (incl. -inf: masked keys) give exactly 0.
BPC_AVX512 inline __m512 exp2_16(__m512 x) {
  const __mmask16 live = _mm512_cmp_ps_mask(x, _mm512_set1_ps(-126.f), _CMP_GE_OQ);
  const __m512 n = _mm512_roundscale_ps(x, _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC);
  const __m512 r = _mm512_sub_ps(x, n);
  __m512 p = _mm512_set1_ps(1.535336188319500e-4f);
  p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(1.339887440266574e-3f));
  p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(9.618437357674640e-3f));
  p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(5.550332471162809e-2f));
  p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(2.402264791363012e-1f));
  p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(6.931472028550421e-1f));
  p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(1.f));
  return _mm512_maskz_scalef_ps(live, p, n);  // masked lanes: 0 (their NaN from -inf - -inf dropped)
}

}  // namespace

size_t packed_b_floats(int n, int k) {
  const size_t panels = size_t((n + kNr - 1) / kNr);
  return panels * size_t(k) * kNr;
}

void pack_b(bool trans_b, int n, int k, const float* b, int ldb, float* dst) {
  const int panels = (n + kNr - 1) / kNr;
  for (int p0 = 0; p0 < k; p0 += kKc) {
    const int kc = std::min(kKc, k - p0);
    float* blk = dst + size_t(p0) * panels * kNr;
    for (int jp = 0; jp < panels; ++jp) pack_b_panel(b, ldb, trans_b, n, jp * kNr, p0, kc, blk + size_t(jp) * kc * kNr);
  }
}

void gemm_prepacked(int m, int n, int k, float alpha, const float* a, int lda, const PackedB& bp, float beta, float* c,
                    int ldc) {
  const int panels_all = (bp.n + kNr - 1) / kNr;
  const int panels = (n + kNr - 1) / kNr;
  for (int p0 = 0; p0 < k; p0 += kKc) {
    const int kc_packed = std::min(kKc, bp.k - p0);
    const int kc = std::min(kc_packed, k - p0);
    const float* blk = bp.data + size_t(p0) * panels_all * kNr;
    const bool first = p0 == 0;
    for (int jp = 0; jp < panels; ++jp) {
      const float* b = blk + size_t(jp) * kc_packed * kNr;
      const int j0 = jp * kNr, cols = std::min(kNr, n - j0);
      for (int i0 = 0; i0 < m; i0 += kMr) {
        const int rows = std::min(kMr, m - i0);
        kInPlaceTiles[rows - 1](kc, a + size_t(i0) * lda + p0, lda, b, c + size_t(i0) * ldc + j0, ldc, cols, alpha,
                                beta, first, nullptr);
      }
    }
  }
}

BPC_AVX512 void exp_rows_unnormalised(float* x, int rows, int cols, int ld, float* sums, const float* add) {
  const int full = cols / 16, rem = cols % 16;
  const __mmask16 tail = __mmask16((1u << rem) - 1);
  const __m512 log2e = _mm512_set1_ps(1.44269504088896341f);
  // x (+ add), the same float sum in both passes
  auto value = [&](const float* xr, int j, __mmask16 m) BPC_AVX512 {
    __m512 v = _mm512_maskz_loadu_ps(m, xr + 16 * j);
    if (add) v = _mm512_add_ps(v, _mm512_maskz_loadu_ps(m, add + 16 * j));
    return v;
  };
  for (int r = 0; r < rows; ++r) {
    float* xr = x + size_t(r) * ld;
    __m512 mx = _mm512_set1_ps(-INFINITY);
    for (int j = 0; j < full; ++j) mx = _mm512_max_ps(mx, value(xr, j, 0xFFFF));
    if (rem) mx = _mm512_mask_max_ps(mx, tail, mx, value(xr, full, tail));
    const float m = _mm512_reduce_max_ps(mx);
    // e^(v - m) = 2^(v * log2 e - m * log2 e), one fused multiply-subtract
    const __m512 vm = _mm512_set1_ps(m == -INFINITY ? 0.f : m * 1.44269504088896341f);
    __m512 acc = _mm512_setzero_ps();
    for (int j = 0; j < full; ++j) {
      const __m512 e = exp2_16(_mm512_fmsub_ps(value(xr, j, 0xFFFF), log2e, vm));
      _mm512_storeu_ps(xr + 16 * j, e);
      acc = _mm512_add_ps(acc, e);
    }
    if (rem) {
      const __m512 e = _mm512_maskz_mov_ps(tail, exp2_16(_mm512_fmsub_ps(value(xr, full, tail), log2e, vm)));
      _mm512_mask_storeu_ps(xr + 16 * full, tail, e);
      acc = _mm512_add_ps(acc, e);
    }
    // the 16 lane sums added in lane order: a fixed order, bit-reproducible
    alignas(64) float lane[16];
    _mm512_store_ps(lane, acc);
    float s = 0.f;
    for (float v : lane) s += v;
    sums[r] = s;
  }
}

bool avx512_gemm_available() { return kernel_path() == KernelPath::Avx512; }

void avx512_gemm(const Gemm& g) {
  const int panels = (g.n + kNr - 1) / kNr;
  const int mblocks = (g.m + kMb - 1) / kMb;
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
    for (int p0 = 0; p0 < g.k; p0 += kKc) {
      const int kc = std::min(kKc, g.k - p0);
      float* bp = t_pack_b.get(size_t(panels) * kc * kNr);
      for (int jp = 0; jp < panels; ++jp) pack_b_panel(g.b, g.ldb, g.trans_b, g.n, jp * kNr, p0, kc, bp + size_t(jp) * kc * kNr);
      float* ap = t_pack_a.get(size_t(kMb) * kKc);
      for (int mb = 0; mb < mblocks; ++mb) rows_block(g, mb * kMb, std::min(kMb, g.m - mb * kMb), p0, kc, bp, ap);
    }
    return;
  }
  // B packed whole (every K block), shared; then each task takes a block of
  // rows through all K blocks: one barrier per product.
  std::lock_guard<std::mutex> lock(g_pack_b_mutex);  // one parallel product at a time owns g_pack_b
  const int kblocks = (g.k + kKc - 1) / kKc;
  float* bp = g_pack_b.get(packed_b_floats(g.n, g.k));
#pragma omp parallel
  {
#pragma omp for schedule(static)
    for (int pi = 0; pi < kblocks * panels; ++pi) {
      const int p0 = (pi / panels) * kKc, jp = pi % panels;
      const int kc = std::min(kKc, g.k - p0);
      pack_b_panel(g.b, g.ldb, g.trans_b, g.n, jp * kNr, p0, kc, bp + size_t(p0) * panels * kNr + size_t(jp) * kc * kNr);
    }
    // (implicit barrier: B packed)
    float* ap = t_pack_a.get(size_t(kMb) * kKc);
#pragma omp for schedule(dynamic, 1)
    for (int mb = 0; mb < mblocks; ++mb)
      for (int p0 = 0; p0 < g.k; p0 += kKc)
        rows_block(g, mb * kMb, std::min(kMb, g.m - mb * kMb), p0, std::min(kKc, g.k - p0),
                   bp + size_t(p0) * panels * kNr, ap);
  }
}

const Fp32Kernels& avx512_kernels() {
  // attention: scores blocks of 48 rows ([48, T] is 768 KiB at T = 4098: L2-resident)
  static const Fp32Kernels k{"avx512", 48, &packed_b_floats, &pack_b, &gemm_prepacked, &exp_rows_unnormalised,
                             &avx512_gemm};
  return k;
}

}  // namespace bpc::nn::detail

#else  // not x86-64: never selected (kernel_path_supported(Avx512) is false)

namespace bpc::nn::detail {
bool avx512_gemm_available() { return false; }
const Fp32Kernels& avx512_kernels() {
  static const Fp32Kernels k{"avx512", 48, nullptr, nullptr, nullptr, nullptr, nullptr};
  return k;
}
}  // namespace bpc::nn::detail

#endif
