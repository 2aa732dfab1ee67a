#pragma once
// The one place the thread count is set (BLAS, Eigen, and our own loops).
namespace bpc {
void set_num_threads(int n);  // n <= 0: the machine's core count
int num_threads();
}  // namespace bpc
