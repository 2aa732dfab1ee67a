// The fast profile's product: bf16 operands, fp32 accumulation (AVX512-BF16
// vdpbf16ps: per lane, acc += a0*b0 + a1*b1 over a pair of k).
//
// The structure is the fp32 kernel's (gemm_avx512.cpp): 12 x 32 register
// tiles, K blocks of 256, B packed (here: converted to bf16 and interleaved by
// k pairs), A packed per task (converted, pairs as one 32-bit word to
// broadcast). Weights are converted and packed once per weight matrix and
// kept (a process-wide cache keyed by the weight's address); activations are
// rounded to bf16 as they are packed. Each C element is the same sequence of
// operations whatever the tile, thread or split: results are reproducible and
// independent of the thread count, like the fp32 path.
#include "gemm_avx512.hpp"
#include "gemm_bf16.hpp"
#include "kernel_common.hpp"

#include "blendedpc/nn/kernel_path.hpp"

#if defined(__x86_64__)

#include <immintrin.h>
#include <omp.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <map>
#include <memory>
#include <mutex>
#include <new>
#include <tuple>
#include <utility>
#include <vector>

#define BPC_BF16 __attribute__((target("avx512f,avx512bw,avx512dq,avx512vl,avx512bf16,fma")))

namespace bpc::nn::detail {

namespace {

// Round to nearest even (NaN stays NaN: quiet bit kept by the rounding add
// only for non-NaN inputs).
inline uint16_t to_bf16(float f) {
  uint32_t u;
  std::memcpy(&u, &f, 4);
  if ((u & 0x7fffffffu) > 0x7f800000u) return uint16_t((u >> 16) | 0x40);
  u += 0x7fffu + ((u >> 16) & 1u);
  return uint16_t(u >> 16);
}

thread_local AlignedBuf<uint32_t> t_pack_a;
thread_local AlignedBuf<uint16_t> t_pack_b;
AlignedBuf<uint16_t> g_pack_b;
std::mutex g_pack_b_mutex;

// op(A) rows [i0, i0+mb) x k [p0, p0+kc) -> row-major bf16 pairs: row r of
// the block is kp = ceil(kc/2) 32-bit words (low half the even k), the odd
// tail padded with zero.
BPC_BF16 void pack_a(const float* a, int lda, bool trans, int i0, int mb, int p0, int kc, uint32_t* dst) {
  const int kp = (kc + 1) / 2;
  for (int r = 0; r < mb; ++r) {
    uint32_t* d = dst + size_t(r) * kp;
    const int i = i0 + r;
    if (trans) {
      for (int q = 0; q < kp; ++q) {
        const int p = p0 + 2 * q;
        const float x0 = a[size_t(p) * lda + i];
        const float x1 = 2 * q + 1 < kc ? a[size_t(p + 1) * lda + i] : 0.f;
        d[q] = uint32_t(to_bf16(x0)) | (uint32_t(to_bf16(x1)) << 16);
      }
      continue;
    }
    const float* src = a + size_t(i) * lda + p0;
    int p = 0;
    for (; p + 32 <= kc; p += 32) {
      const __m512bh v = _mm512_cvtne2ps_pbh(_mm512_loadu_ps(src + p + 16), _mm512_loadu_ps(src + p));
      _mm512_storeu_si512(d + p / 2, (__m512i)v);
    }
    if (p < kc) {
      const int rem = kc - p;  // 1..31 floats -> ceil(rem/2) words
      const __mmask16 lo = rem >= 16 ? __mmask16(0xFFFF) : __mmask16((1u << rem) - 1);
      const __mmask16 hi = rem <= 16 ? __mmask16(0) : __mmask16((1u << (rem - 16)) - 1);
      const __m512bh v = _mm512_cvtne2ps_pbh(_mm512_maskz_loadu_ps(hi, src + p + 16), _mm512_maskz_loadu_ps(lo, src + p));
      const int words = (rem + 1) / 2;
      _mm512_mask_storeu_epi32(d + p / 2, __mmask16((1u << words) - 1), (__m512i)v);
    }
  }
}

// op(B) columns [j0, j0+32) x k [p0, p0+kc) -> kp rows of 32 (col) x 2 (k) bf16.
void pack_b_panel(const float* b, int ldb, bool trans, int n, int j0, int p0, int kc, uint16_t* dst) {
  const int cols = std::min(kNr, n - j0), kp = (kc + 1) / 2;
  for (int q = 0; q < kp; ++q)
    for (int c = 0; c < kNr; ++c)
      for (int e = 0; e < 2; ++e) {
        const int p = 2 * q + e;
        float v = 0.f;
        if (c < cols && p < kc) v = trans ? b[size_t(j0 + c) * ldb + p0 + p] : b[size_t(p0 + p) * ldb + j0 + c];
        dst[(size_t(q) * kNr + c) * 2 + e] = to_bf16(v);
      }
}

size_t block_offset(int p0, int panels) { return size_t(p0) * panels * kNr; }  // bf16 elements before block p0

// A: R rows of kp words at a stride of lda words.
template <int R>
BPC_BF16 void tile(int kp, const uint32_t* __restrict a, int lda, const uint16_t* __restrict b, float* c, int ldc,
                   int cols, float alpha, float beta, bool first, const float* bias) {
  __m512 acc0[R], acc1[R];
  #pragma GCC unroll 16
  for (int i = 0; i < R; ++i) acc0[i] = acc1[i] = _mm512_setzero_ps();
  for (int q = 0; q < kp; ++q) {
    const __m512bh b0 = (__m512bh)_mm512_loadu_si512(b + size_t(q) * 2 * kNr);
    const __m512bh b1 = (__m512bh)_mm512_loadu_si512(b + size_t(q) * 2 * kNr + 32);
    #pragma GCC unroll 16
    for (int i = 0; i < R; ++i) {
      const __m512bh av = (__m512bh)_mm512_set1_epi32(int(a[size_t(i) * lda + q]));
      acc0[i] = _mm512_dpbf16_ps(acc0[i], av, b0);
      acc1[i] = _mm512_dpbf16_ps(acc1[i], av, b1);
    }
  }
  const TileStore st(cols, alpha, beta, first, bias);
  #pragma GCC unroll 16
  for (int i = 0; i < R; ++i) st.row(c + size_t(i) * ldc, acc0[i], acc1[i]);
}

using TileFn = void (*)(int, const uint32_t*, int, const uint16_t*, float*, int, int, float, float, bool, const float*);
template <int... R>
constexpr auto make_tiles(std::integer_sequence<int, R...>) {
  return std::array<TileFn, sizeof...(R)>{&tile<R + 1>...};
}
constexpr auto kTiles = make_tiles(std::make_integer_sequence<int, kMr>{});

struct Op {
  int m, n, k;
  float alpha;
  const float* a;
  int lda;
  bool trans_a;
  const uint16_t* bp;  // packed, all K blocks, for bn columns
  int bn;
  float beta;
  float* c;
  int ldc;
  const float* bias;
};

// Rows [i0, i0+mb) through every K block.
void rows_all_k(const Op& o, int i0, int mb, uint32_t* ap) {
  const int panels_all = (o.bn + kNr - 1) / kNr, panels = (o.n + kNr - 1) / kNr;
  for (int p0 = 0; p0 < o.k; p0 += kKc) {
    const int kc = std::min(kKc, o.k - p0), kp = (kc + 1) / 2;
    pack_a(o.a, o.lda, o.trans_a, i0, mb, p0, kc, ap);
    const uint16_t* blk = o.bp + block_offset(p0, panels_all);
    for (int jp = 0; jp < panels; ++jp) {
      const uint16_t* b = blk + size_t(jp) * (2 * kp) * kNr;
      const int j0 = jp * kNr, cols = std::min(kNr, o.n - j0);
      for (int t0 = 0; t0 < mb; t0 += kMr) {
        const int rows = std::min(kMr, mb - t0);
        kTiles[rows - 1](kp, ap + size_t(t0) * kp, kp, b, o.c + size_t(i0 + t0) * o.ldc + j0, o.ldc, cols, o.alpha,
                         p0 == 0 ? o.beta : 1.f, p0 == 0, o.bias ? o.bias + j0 : nullptr);
      }
    }
  }
}

void run(const Op& o, bool parallel) {
  const int mblocks = (o.m + kMb - 1) / kMb;
  if (!parallel) {
    uint32_t* ap = t_pack_a.get(size_t(kMb) * (kKc / 2));
    for (int mb = 0; mb < mblocks; ++mb) rows_all_k(o, mb * kMb, std::min(kMb, o.m - mb * kMb), ap);
    return;
  }
#pragma omp parallel
  {
    uint32_t* ap = t_pack_a.get(size_t(kMb) * (kKc / 2));
#pragma omp for schedule(dynamic, 1)
    for (int mb = 0; mb < mblocks; ++mb) rows_all_k(o, mb * kMb, std::min(kMb, o.m - mb * kMb), ap);
  }
}

// Packed whole (every K block, each block's k rounded up to even).
size_t packed_elems(int n, int k) {
  const int panels = (n + kNr - 1) / kNr;
  size_t total = 0;
  for (int p0 = 0; p0 < k; p0 += kKc) total += size_t(panels) * kNr * 2 * ((std::min(kKc, k - p0) + 1) / 2);
  return total;
}
// Offsets assume full blocks are kKc (even) long, so block p0 starts at
// p0 * panels * kNr elements: holds since only the last block is short.

void pack_all(bool trans_b, int n, int k, const float* b, int ldb, uint16_t* dst, bool parallel) {
  const int panels = (n + kNr - 1) / kNr, kblocks = (k + kKc - 1) / kKc;
  auto one = [&](int pi) {
    const int p0 = (pi / panels) * kKc, jp = pi % panels;
    const int kc = std::min(kKc, k - p0), kp = (kc + 1) / 2;
    pack_b_panel(b, ldb, trans_b, n, jp * kNr, p0, kc, dst + block_offset(p0, panels) + size_t(jp) * 2 * kp * kNr);
  };
  if (!parallel) {
    for (int pi = 0; pi < kblocks * panels; ++pi) one(pi);
    return;
  }
#pragma omp parallel for schedule(static)
  for (int pi = 0; pi < kblocks * panels; ++pi) one(pi);
}

}  // namespace

bool bf16_gemm_available() {
  static const bool cpu = __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512bw") &&
                          __builtin_cpu_supports("avx512vl") && __builtin_cpu_supports("avx512bf16");
  return cpu && kernel_path() == KernelPath::Avx512;  // the other paths are fp32 only
}

struct Bf16Slot {
  std::mutex mutex;
  const float* w = nullptr;
  int n = 0, k = 0;
  std::unique_ptr<uint16_t[], decltype(&std::free)> data{nullptr, &std::free};
};

std::shared_ptr<Bf16Slot> new_bf16_slot() { return std::make_shared<Bf16Slot>(); }

void bf16_linear(int m, int n, int k, const float* x, int ldx, const float* w, const float* bias, float beta, float* y,
                 int ldy, Bf16Slot* slot) {
  const uint16_t* packed;
  if (slot) {
    // Packed once per Linear (the slot lives as long as the Linear and its
    // copies, so a freed model's packing can never be found by a new one).
    std::lock_guard<std::mutex> lock(slot->mutex);
    if (!slot->data || slot->w != w || slot->n != n || slot->k != k) {
      auto* p = static_cast<uint16_t*>(std::aligned_alloc(64, (packed_elems(n, k) * 2 + 63) / 64 * 64));
      if (!p) throw std::bad_alloc();
      pack_all(true, n, k, w, k, p, !omp_in_parallel());  // op(B) = W^T
      slot->data.reset(p);
      slot->w = w;
      slot->n = n;
      slot->k = k;
    }
    packed = slot->data.get();
  } else {
    uint16_t* p = t_pack_b.get(packed_elems(n, k));
    pack_all(true, n, k, w, k, p, false);
    packed = p;
  }
  const bool parallel = !omp_in_parallel() && omp_get_max_threads() > 1 && size_t(m) * n * k >= (1u << 21);
  run({m, n, k, 1.f, x, ldx, false, packed, n, beta, y, ldy, bias}, parallel);
}

void bf16_gemm(bool trans_a, bool trans_b, int m, int n, int k, float alpha, const float* a, int lda, const float* b,
               int ldb, float beta, float* c, int ldc) {
  const bool parallel = !omp_in_parallel() && omp_get_max_threads() > 1 && size_t(m) * n * k >= (1u << 21);
  uint16_t* bp;
  std::unique_lock<std::mutex> lock(g_pack_b_mutex, std::defer_lock);
  if (parallel) {
    lock.lock();
    bp = g_pack_b.get(packed_elems(n, k));
  } else {
    bp = t_pack_b.get(packed_elems(n, k));
  }
  pack_all(trans_b, n, k, b, ldb, bp, parallel);
  run({m, n, k, alpha, a, lda, trans_a, bp, n, beta, c, ldc, nullptr}, parallel);
}

size_t bf16_packed_elems(int n, int k) { return packed_elems(n, k); }

void bf16_pack_b(bool trans_b, int n, int k, const float* b, int ldb, uint16_t* dst) {
  pack_all(trans_b, n, k, b, ldb, dst, false);
}

void bf16_gemm_prepacked(int m, int n, int k_used, int bn, int bk, float alpha, const float* a, int lda,
                         const uint16_t* bp, float beta, float* c, int ldc) {
  (void)bk;
  // k_used <= bk: the blocks' packed k is bk's, the products stop at k_used.
  // Only the last block used may be shorter than packed; its pairs beyond
  // k_used meet zeros in A (pack_a pads), so they add nothing.
  const int panels_all = (bn + kNr - 1) / kNr, panels = (n + kNr - 1) / kNr;
  uint32_t* ap = t_pack_a.get(size_t(kMb) * (kKc / 2));
  for (int i0 = 0; i0 < m; i0 += kMb) {
    const int mb = std::min(kMb, m - i0);
    for (int p0 = 0; p0 < k_used; p0 += kKc) {
      const int kc_packed = std::min(kKc, bk - p0), kp_packed = (kc_packed + 1) / 2;
      const int kc = std::min(kc_packed, k_used - p0), kp = (kc + 1) / 2;
      pack_a(a, lda, false, i0, mb, p0, kc, ap);
      const uint16_t* blk = bp + block_offset(p0, panels_all);
      for (int jp = 0; jp < panels; ++jp) {
        const uint16_t* b = blk + size_t(jp) * (2 * kp_packed) * kNr;
        const int j0 = jp * kNr, cols = std::min(kNr, n - j0);
        for (int t0 = 0; t0 < mb; t0 += kMr) {
          const int rows = std::min(kMr, mb - t0);
          kTiles[rows - 1](kp, ap + size_t(t0) * kp, kp, b, c + size_t(i0 + t0) * ldc + j0, ldc, cols, alpha,
                           p0 == 0 ? beta : 1.f, p0 == 0, nullptr);
        }
      }
    }
  }
}

}  // namespace bpc::nn::detail

#else  // not x86-64: no bf16 kernels; set_precision keeps fp32, so none of these runs

#include <cstdio>
#include <cstdlib>

namespace bpc::nn::detail {
struct Bf16Slot {};
bool bf16_gemm_available() { return false; }
std::shared_ptr<Bf16Slot> new_bf16_slot() { return std::make_shared<Bf16Slot>(); }
[[noreturn]] static void no_bf16() {
  std::fprintf(stderr, "blendedpc: internal error: bf16 kernels called on a CPU without them\n");
  std::abort();
}
void bf16_linear(int, int, int, const float*, int, const float*, const float*, float, float*, int, Bf16Slot*) {
  no_bf16();
}
void bf16_gemm(bool, bool, int, int, int, float, const float*, int, const float*, int, float, float*, int) {
  no_bf16();
}
std::size_t bf16_packed_elems(int, int) { no_bf16(); }
void bf16_pack_b(bool, int, int, const float*, int, std::uint16_t*) { no_bf16(); }
void bf16_gemm_prepacked(int, int, int, int, int, float, const float*, int, const std::uint16_t*, float, float*, int) {
  no_bf16();
}
}  // namespace bpc::nn::detail

#endif
