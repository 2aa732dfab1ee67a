#pragma once
// Internal: the AVX-512 single-precision product behind nn::gemm (row-major,
// C = alpha * op(A) * op(B) + beta * C). See gemm_avx512.cpp.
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
};

// True where the CPU has AVX-512 F/BW/DQ/VL (and BLENDEDPC_GEMM is unset:
// BLENDEDPC_GEMM=blas selects the BLAS path, for comparisons).
bool avx512_gemm_available();

// Runs on the OpenMP threads when called outside a parallel region, on the
// calling thread inside one.
void avx512_gemm(const Gemm& g);

}  // namespace bpc::nn::detail
