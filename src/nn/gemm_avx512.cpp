// Our own single-precision GEMM for AVX-512 CPUs.
//
// Why: the BLAS this project links (Debian 12's OpenBLAS 0.3.21) runs its AVX2
// "Haswell" kernels on AMD's AVX-512 chips (the environment pins
// OPENBLAS_CORETYPE there, since that build's AVX-512 kernels are not trusted
// on them), which is half of what the cores can do. This is a plain
// GotoBLAS-style product: C is cut into MR x NR register tiles, K into blocks
// of kKc, B is packed once per K block and shared by the threads, each thread
// packs its own A rows.
//
// Reproducibility: every element of C is the same sequence of fused
// multiply-adds over k in increasing order (restarting at each K block, the
// blocks added to C in order), whatever tile, thread or tail path computes it,
// so results do not depend on the thread count or on how M and N are split.
#include "gemm_avx512.hpp"

#include <immintrin.h>
#include <omp.h>

#include <algorithm>
#include <array>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <mutex>
#include <new>
#include <utility>

#define BPC_AVX512 __attribute__((target("avx512f,avx512bw,avx512dq,avx512vl,fma")))

namespace bpc::nn::detail {

namespace {

constexpr int kMr = 12;    // rows per register tile (24 accumulators)
constexpr int kNr = 32;    // columns per register tile (two zmm)
constexpr int kKc = 256;   // K block: a packed B panel is kKc * kNr * 4 = 32 KiB (L1)
constexpr int kMb = 120;   // rows of A packed per task (10 tiles): 120 KiB (L2)

// A growable 64-byte aligned buffer; grows, never shrinks (no allocation once warm).
struct AlignedBuf {
  float* p = nullptr;
  size_t cap = 0;
  float* get(size_t n) {
    if (n > cap) {
      std::free(p);
      cap = n;
      p = static_cast<float*>(std::aligned_alloc(64, (n * sizeof(float) + 63) / 64 * 64));
      if (!p) throw std::bad_alloc();
    }
    return p;
  }
  ~AlignedBuf() { std::free(p); }
};

thread_local AlignedBuf t_pack_a;
thread_local AlignedBuf t_pack_b;  // B panels when the product runs on one thread
AlignedBuf g_pack_b;               // shared B panels of the parallel path
std::mutex g_pack_b_mutex;

// Packs rows [i0, i0 + mb) x k-range [p0, p0 + kc) of op(A) into tiles of kMr
// rows: tile t holds kc groups of kMr values (row-padded with zeros).
void pack_a(const float* a, int lda, bool trans, int i0, int mb, int p0, int kc, float* dst) {
  for (int t0 = 0; t0 < mb; t0 += kMr) {
    const int rows = std::min(kMr, mb - t0);
    float* d = dst + size_t(t0) * kc;
    if (!trans) {
      for (int r = 0; r < rows; ++r) {
        const float* src = a + size_t(i0 + t0 + r) * lda + p0;
        for (int p = 0; p < kc; ++p) d[size_t(p) * kMr + r] = src[p];
      }
    } else {
      for (int p = 0; p < kc; ++p) {
        const float* src = a + size_t(p0 + p) * lda + i0 + t0;
        for (int r = 0; r < rows; ++r) d[size_t(p) * kMr + r] = src[r];
      }
    }
    for (int r = rows; r < kMr; ++r)
      for (int p = 0; p < kc; ++p) d[size_t(p) * kMr + r] = 0.f;
  }
}

// Packs columns [j0, j0 + kNr) (clipped to n) x k-range of op(B): kc rows of kNr.
void pack_b_panel(const float* b, int ldb, bool trans, int n, int j0, int p0, int kc, float* dst) {
  const int cols = std::min(kNr, n - j0);
  if (!trans) {
    for (int p = 0; p < kc; ++p) {
      const float* src = b + size_t(p0 + p) * ldb + j0;
      float* d = dst + size_t(p) * kNr;
      std::memcpy(d, src, sizeof(float) * cols);
      for (int c = cols; c < kNr; ++c) d[c] = 0.f;
    }
  } else {
    for (int c = 0; c < cols; ++c) {
      const float* src = b + size_t(j0 + c) * ldb + p0;
      for (int p = 0; p < kc; ++p) dst[size_t(p) * kNr + c] = src[p];
    }
    for (int c = cols; c < kNr; ++c)
      for (int p = 0; p < kc; ++p) dst[size_t(p) * kNr + c] = 0.f;
  }
}

// C tile (rows x cols valid) (=|+=) alpha * Apanel * Bpanel.
// first: this is the first K block, C = alpha*acc + beta*C (beta 0: C not read).
template <int R>
BPC_AVX512 void tile(int kc, const float* __restrict a, const float* __restrict b, float* c, int ldc, int rows,
                     int cols, float alpha, float beta, bool first) {
  __m512 acc0[R], acc1[R];
  for (int i = 0; i < R; ++i) acc0[i] = acc1[i] = _mm512_setzero_ps();
  for (int p = 0; p < kc; ++p) {
    const __m512 b0 = _mm512_load_ps(b + size_t(p) * kNr);
    const __m512 b1 = _mm512_load_ps(b + size_t(p) * kNr + 16);
    const float* ap = a + size_t(p) * kMr;
    for (int i = 0; i < R; ++i) {
      const __m512 av = _mm512_set1_ps(ap[i]);
      acc0[i] = _mm512_fmadd_ps(av, b0, acc0[i]);
      acc1[i] = _mm512_fmadd_ps(av, b1, acc1[i]);
    }
  }
  const __mmask16 m0 = cols >= 16 ? __mmask16(0xFFFF) : __mmask16((1u << cols) - 1);
  const __mmask16 m1 = cols >= 32 ? __mmask16(0xFFFF) : cols <= 16 ? __mmask16(0) : __mmask16((1u << (cols - 16)) - 1);
  const __m512 va = _mm512_set1_ps(alpha);
  const __m512 vb = _mm512_set1_ps(first ? beta : 1.f);
  const bool read_c = !(first && beta == 0.f);
  for (int i = 0; i < R && i < rows; ++i) {
    float* cr = c + size_t(i) * ldc;
    __m512 r0 = _mm512_mul_ps(va, acc0[i]), r1 = _mm512_mul_ps(va, acc1[i]);
    if (read_c) {
      r0 = _mm512_fmadd_ps(vb, _mm512_maskz_loadu_ps(m0, cr), r0);
      r1 = _mm512_fmadd_ps(vb, _mm512_maskz_loadu_ps(m1, cr + 16), r1);
    }
    _mm512_mask_storeu_ps(cr, m0, r0);
    _mm512_mask_storeu_ps(cr + 16, m1, r1);
  }
}

using TileFn = void (*)(int, const float*, const float*, float*, int, int, int, float, float, bool);
template <int... R>
constexpr auto make_tiles(std::integer_sequence<int, R...>) {
  return std::array<TileFn, sizeof...(R)>{&tile<R + 1>...};
}
// tiles[r - 1] computes a tile of r valid rows with r accumulator rows: a
// short tile costs only its rows, and each element is computed as in a full one.
constexpr auto kTiles = make_tiles(std::make_integer_sequence<int, kMr>{});

// Rows [i0, i0 + mb) of C for one K block, against packed B (all n panels).
void rows_block(const Gemm& g, int i0, int mb, int p0, int kc, const float* bp, float* ap) {
  pack_a(g.a, g.lda, g.trans_a, i0, mb, p0, kc, ap);
  const bool first = p0 == 0;
  const int panels = (g.n + kNr - 1) / kNr;
  for (int jp = 0; jp < panels; ++jp) {
    const float* b = bp + size_t(jp) * kc * kNr;
    const int j0 = jp * kNr, cols = std::min(kNr, g.n - j0);
    for (int t0 = 0; t0 < mb; t0 += kMr) {
      const int rows = std::min(kMr, mb - t0);
      kTiles[rows - 1](kc, ap + size_t(t0) * kc, b, g.c + size_t(i0 + t0) * g.ldc + j0, g.ldc, rows, cols, g.alpha,
                       g.beta, first);
    }
  }
}

}  // namespace

bool avx512_gemm_available() {
  static const bool ok = __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512bw") &&
                         __builtin_cpu_supports("avx512dq") && __builtin_cpu_supports("avx512vl") &&
                         __builtin_cpu_supports("fma") && std::getenv("BLENDEDPC_GEMM") == nullptr;
  return ok;
}

void avx512_gemm(const Gemm& g) {
  const int panels = (g.n + kNr - 1) / kNr;
  const int mblocks = (g.m + kMb - 1) / kMb;
  const bool parallel = !omp_in_parallel() && omp_get_max_threads() > 1 && size_t(g.m) * g.n * g.k >= (1u << 21);
  if (g.k == 0) {  // C = beta * C
    for (int i = 0; i < g.m; ++i)
      for (int j = 0; j < g.n; ++j) {
        float& c = g.c[size_t(i) * g.ldc + j];
        c = g.beta == 0.f ? 0.f : g.beta * c;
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
  std::lock_guard<std::mutex> lock(g_pack_b_mutex);  // one parallel product at a time owns g_pack_b
  float* bp = g_pack_b.get(size_t(panels) * kKc * kNr);
#pragma omp parallel
  {
    float* ap = t_pack_a.get(size_t(kMb) * kKc);
    for (int p0 = 0; p0 < g.k; p0 += kKc) {
      const int kc = std::min(kKc, g.k - p0);
#pragma omp for schedule(static)
      for (int jp = 0; jp < panels; ++jp) pack_b_panel(g.b, g.ldb, g.trans_b, g.n, jp * kNr, p0, kc, bp + size_t(jp) * kc * kNr);
      // (implicit barrier: B packed)
#pragma omp for schedule(dynamic, 1)
      for (int mb = 0; mb < mblocks; ++mb) rows_block(g, mb * kMb, std::min(kMb, g.m - mb * kMb), p0, kc, bp, ap);
      // (implicit barrier: this K block done before B is repacked)
    }
  }
}

}  // namespace bpc::nn::detail
