#pragma once
// Internal: the AVX-512 single-precision product behind nn::gemm (row-major,
// C = alpha * op(A) * op(B) + beta * C [+ bias]). See gemm_avx512.cpp.
#include <cstddef>

namespace bpc::nn::detail {

struct Gemm {
  bool trans_a = false, trans_b = false;
  int m = 0, n = 0, k = 0;
  float alpha = 1.f;
  const float* a = nullptr;
  int lda = 0;
  const float* b = nullptr;
  int ldb = 0;
  float beta = 0.f;
  float* c = nullptr;
  int ldc = 0;
  const float* bias = nullptr;  // optional [n]: C = alpha * AB + beta * C + bias
};

// True where the kernel path in effect (nn/kernel_path.hpp) is avx512.
bool avx512_gemm_available();

// B packed for repeated products (attention's keys and values): op(B) [k, n].
struct PackedB {
  const float* data = nullptr;
  int n = 0, k = 0;
};
std::size_t packed_b_floats(int n, int k);
void pack_b(bool trans_b, int n, int k, const float* b, int ldb, float* dst);  // on the calling thread

// C[m, n] = alpha * A[m, k] * op(B)[:k, :n] + beta * C, A row-major in place
// (row stride lda), on the calling thread; k <= bp.k and n <= bp.n.
void gemm_prepacked(int m, int n, int k, float alpha, const float* a, int lda, const PackedB& bp, float beta,
                    float* c, int ldc);

// Row-wise v = x (+ add, one value per column), x <- exp(v - max(v)) and
// sums[r] = sum of row r (lanes in a fixed order); -inf entries give 0. The
// caller divides by the sum.
void exp_rows_unnormalised(float* x, int rows, int cols, int ld, float* sums, const float* add = nullptr);

// Runs on the OpenMP threads when called outside a parallel region, on the
// calling thread inside one.
void avx512_gemm(const Gemm& g);

// One vector width's packed fp32 kernels (gemm_avx512.cpp, gemm_avx2.cpp), as
// the functions above; the attention path runs on whichever set is in effect.
struct Fp32Kernels {
  const char* name;
  int query_block;  // attention: query rows per scores block, a multiple of the tile rows
  std::size_t (*packed_b_floats)(int n, int k);
  void (*pack_b)(bool trans_b, int n, int k, const float* b, int ldb, float* dst);
  void (*gemm_prepacked)(int m, int n, int k, float alpha, const float* a, int lda, const PackedB& bp, float beta,
                         float* c, int ldc);
  void (*exp_rows_unnormalised)(float* x, int rows, int cols, int ld, float* sums, const float* add);
  void (*gemm)(const Gemm& g);
};
const Fp32Kernels& avx512_kernels();
const Fp32Kernels& avx2_kernels();

// The kernels of the path in effect: for nn::gemm and Linear (null: OpenBLAS)
// and for attention (null: nn::gemm + softmax_rows).
const Fp32Kernels* gemm_kernels();
const Fp32Kernels* attention_kernels();

}  // namespace bpc::nn::detail
