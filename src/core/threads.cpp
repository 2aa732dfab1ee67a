#include "blendedpc/core/threads.hpp"

#include <omp.h>

#include <thread>

namespace bpc {
namespace {
int g_threads = 0;
}

void set_num_threads(int n) {
  if (n <= 0) n = int(std::thread::hardware_concurrency());
  if (n <= 0) n = 1;
  g_threads = n;
  // BLAS runs single-threaded inside our own fixed work decomposition (nn::gemm
  // sets that on its first product), so only OpenMP's count is set here.
  omp_set_num_threads(n);
}

int num_threads() {
  if (g_threads <= 0) set_num_threads(0);
  return g_threads;
}

}  // namespace bpc
