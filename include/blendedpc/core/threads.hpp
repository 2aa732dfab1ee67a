#pragma once
// The one place the thread count is set. Work is split into pieces whose
// shapes do not depend on the count (see nn::gemm, nn::attention), the pieces
// run on OpenMP threads and BLAS itself runs single-threaded, so every result
// is bit-identical whatever --threads says.
namespace bpc {
void set_num_threads(int n);  // n <= 0: the machine's core count
int num_threads();
}  // namespace bpc
