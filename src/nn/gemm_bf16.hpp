#pragma once
// Internal: the fast profile's bf16 x bf16 -> fp32 products (AVX512-BF16).
// See gemm_bf16.cpp. Row-major, like nn::gemm.
#include <cstddef>
#include <cstdint>
#include <memory>

namespace bpc::nn::detail {

bool bf16_gemm_available();  // AVX512-BF16 present

// y[m, n] = x[m, k] W^T + bias + beta * y, W [n, k] row-major (torch Linear).
// W is converted and packed into the Linear's slot on first use (repacked if
// the Linear now points elsewhere); without a slot, packed for this call only.
struct Bf16Slot;
void bf16_linear(int m, int n, int k, const float* x, int ldx, const float* w, const float* bias, float beta, float* y,
                 int ldy, Bf16Slot* slot);

// C = alpha * op(A) op(B) + beta * C with both operands rounded to bf16.
void bf16_gemm(bool trans_a, bool trans_b, int m, int n, int k, float alpha, const float* a, int lda, const float* b,
               int ldb, float beta, float* c, int ldc);

// Packed op(B) [k, n] for repeated products (attention); elements = uint16 bf16.
std::size_t bf16_packed_elems(int n, int k);
void bf16_pack_b(bool trans_b, int n, int k, const float* b, int ldb, std::uint16_t* dst);
// C[m, n] = alpha * A[m, :k] * B[:k, :n] + beta * C on the calling thread; B was
// packed as [bk, bn]; n <= bn, k <= bk; A row-major, rounded as it is packed.
void bf16_gemm_prepacked(int m, int n, int k, int bn, int bk, float alpha, const float* a, int lda,
                         const std::uint16_t* bp, float beta, float* c, int ldc);

}  // namespace bpc::nn::detail
