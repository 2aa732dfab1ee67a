#pragma once
// Internal: what the fp32 (gemm_avx512.cpp) and bf16 (gemm_bf16.cpp) kernels
// share: the blocking, the scratch buffer, and the store of a register tile.
#include <cstddef>
#include <cstdlib>
#include <new>

#if defined(__x86_64__)
#include <immintrin.h>
#endif

#define BPC_AVX512 __attribute__((target("avx512f,avx512bw,avx512dq,avx512vl,fma")))

// GCC 12 warns "__Y may be used uninitialized" wherever an intrinsic passes
// _mm512_undefined_ps() as its merge source (shuffle_f32x4, roundscale,
// reduce_max, ...): a false positive, GCC bug 105593. Only the two kernel
// files include this header.
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"

namespace bpc::nn::detail {

constexpr int kMr = 12;   // rows per register tile (24 accumulators)
constexpr int kNr = 32;   // columns per register tile (two zmm)
constexpr int kKc = 256;  // K block (even: bf16 k pairs never straddle one); fp32 B panel 32 KiB (L1)
constexpr int kMb = 120;  // rows of A packed per task (10 tiles)

// A growable 64-byte aligned buffer; grows, never shrinks (no allocation once warm).
template <class T>
struct AlignedBuf {
  T* p = nullptr;
  std::size_t cap = 0;
  T* get(std::size_t n) {
    if (n > cap) {
      std::free(p);
      cap = n;
      p = static_cast<T*>(std::aligned_alloc(64, (n * sizeof(T) + 63) / 64 * 64));
      if (!p) throw std::bad_alloc();
    }
    return p;
  }
  ~AlignedBuf() { std::free(p); }
};

#if defined(__x86_64__)
// In-register transpose of a 16 x 16 block: r[i] lane j <- r[j] lane i.
BPC_AVX512 inline void transpose16(__m512* r) {
  __m512 t[16];
  for (int i = 0; i < 16; i += 2) {  // pairs of rows interleaved
    t[i] = _mm512_unpacklo_ps(r[i], r[i + 1]);
    t[i + 1] = _mm512_unpackhi_ps(r[i], r[i + 1]);
  }
  for (int i = 0; i < 16; i += 4) {  // 4 x 4 blocks within each 128-bit lane
    r[i] = _mm512_shuffle_ps(t[i], t[i + 2], 0x44);
    r[i + 1] = _mm512_shuffle_ps(t[i], t[i + 2], 0xEE);
    r[i + 2] = _mm512_shuffle_ps(t[i + 1], t[i + 3], 0x44);
    r[i + 3] = _mm512_shuffle_ps(t[i + 1], t[i + 3], 0xEE);
  }
  for (int i = 0; i < 4; ++i) {  // then the 128-bit lanes themselves
    t[i] = _mm512_shuffle_f32x4(r[i], r[i + 4], 0x88);
    t[i + 4] = _mm512_shuffle_f32x4(r[i], r[i + 4], 0xDD);
    t[i + 8] = _mm512_shuffle_f32x4(r[i + 8], r[i + 12], 0x88);
    t[i + 12] = _mm512_shuffle_f32x4(r[i + 8], r[i + 12], 0xDD);
  }
  for (int i = 0; i < 8; ++i) {
    r[i] = _mm512_shuffle_f32x4(t[i], t[i + 8], 0x88);
    r[i + 8] = _mm512_shuffle_f32x4(t[i], t[i + 8], 0xDD);
  }
}

// Stores one row of a 32-wide tile: C = alpha * acc (+ bias) (+ beta * C), the
// columns beyond `cols` untouched. first: the first K block (beta and bias
// apply; beta 0: C is not read); later blocks add to C.
struct TileStore {
  __mmask16 m0, m1;
  __m512 va, vb, bias0, bias1;
  bool read_c, add_bias;
  BPC_AVX512 TileStore(int cols, float alpha, float beta, bool first, const float* bias) {
    m0 = cols >= 16 ? __mmask16(0xFFFF) : __mmask16((1u << cols) - 1);
    m1 = cols >= 32 ? __mmask16(0xFFFF) : cols <= 16 ? __mmask16(0) : __mmask16((1u << (cols - 16)) - 1);
    va = _mm512_set1_ps(alpha);
    vb = _mm512_set1_ps(first ? beta : 1.f);
    read_c = !(first && beta == 0.f);
    add_bias = first && bias;
    bias0 = add_bias ? _mm512_maskz_loadu_ps(m0, bias) : _mm512_setzero_ps();
    bias1 = add_bias ? _mm512_maskz_loadu_ps(m1, bias + 16) : _mm512_setzero_ps();
  }
  BPC_AVX512 void row(float* cr, __m512 acc0, __m512 acc1) const {
    __m512 r0 = _mm512_mul_ps(va, acc0), r1 = _mm512_mul_ps(va, acc1);
    if (add_bias) {
      r0 = _mm512_add_ps(r0, bias0);
      r1 = _mm512_add_ps(r1, bias1);
    }
    if (read_c) {
      r0 = _mm512_fmadd_ps(vb, _mm512_maskz_loadu_ps(m0, cr), r0);
      r1 = _mm512_fmadd_ps(vb, _mm512_maskz_loadu_ps(m1, cr + 16), r1);
    }
    _mm512_mask_storeu_ps(cr, m0, r0);
    _mm512_mask_storeu_ps(cr + 16, m1, r1);
  }
};
#endif  // __x86_64__

}  // namespace bpc::nn::detail
