#include "blendedpc/nn/kernel_path.hpp"

#include <atomic>
#include <cstdlib>
#include <cstring>
#include <mutex>

#include "blendedpc/core/error.hpp"

namespace bpc::nn {

namespace {

#if defined(__x86_64__) || defined(__i386__)
bool has_avx2() {
  static const bool ok = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
  return ok;
}
bool has_avx512() {
  static const bool ok = __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512bw") &&
                         __builtin_cpu_supports("avx512dq") && __builtin_cpu_supports("avx512vl") &&
                         __builtin_cpu_supports("fma");
  return ok;
}
#else
bool has_avx2() { return false; }
bool has_avx512() { return false; }
#endif

constexpr int kUnset = -1;
std::atomic<int> g_own_gemm{kUnset};
std::atomic<int> g_path{kUnset};
std::mutex g_init;

KernelPath from_environment() {
  const char* v = std::getenv("BLENDEDPC_KERNEL");
  if (v == nullptr || *v == 0 || std::strcmp(v, "auto") == 0) {
    const char* g = std::getenv("BLENDEDPC_GEMM");
    if (g && std::strcmp(g, "blas") == 0) return KernelPath::Portable;
    return best_kernel_path();
  }
  KernelPath p;
  if (std::strcmp(v, "portable") == 0)
    p = KernelPath::Portable;
  else if (std::strcmp(v, "avx2") == 0)
    p = KernelPath::Avx2;
  else if (std::strcmp(v, "avx512") == 0)
    p = KernelPath::Avx512;
  else
    throw InputError("BLENDEDPC_KERNEL", std::string("'") + v + "' is not one of auto, portable, avx2, avx512");
  if (!kernel_path_supported(p))
    throw InputError("BLENDEDPC_KERNEL", std::string(v) + " kernels need " +
                                             (p == KernelPath::Avx2 ? "AVX2 and FMA" : "AVX-512 F/BW/DQ/VL and FMA") +
                                             ", which this CPU lacks (it has: " + cpu_features() +
                                             "); use portable or auto");
  return p;
}

}  // namespace

const char* kernel_path_name(KernelPath p) {
  switch (p) {
    case KernelPath::Portable: return "portable";
    case KernelPath::Avx2: return "avx2";
    case KernelPath::Avx512: return "avx512";
  }
  return "?";
}

bool kernel_path_supported(KernelPath p) {
  switch (p) {
    case KernelPath::Portable: return true;
    case KernelPath::Avx2: return has_avx2();
    case KernelPath::Avx512: return has_avx512();
  }
  return false;
}

KernelPath best_kernel_path() {
  if (has_avx512()) return KernelPath::Avx512;
  if (has_avx2()) return KernelPath::Avx2;
  return KernelPath::Portable;
}

KernelPath kernel_path() {
  int v = g_path.load(std::memory_order_acquire);
  if (v != kUnset) return KernelPath(v);
  std::lock_guard<std::mutex> lock(g_init);
  v = g_path.load(std::memory_order_relaxed);
  if (v == kUnset) {
    v = int(from_environment());  // throws: g_path stays unset, the next call throws again
    g_path.store(v, std::memory_order_release);
  }
  return KernelPath(v);
}

void set_kernel_path(KernelPath p) {
  if (!kernel_path_supported(p))
    throw InputError("kernel path", std::string(kernel_path_name(p)) + " is not supported by this CPU (it has: " +
                                        cpu_features() + ")");
  g_path.store(int(p), std::memory_order_release);
}

void set_avx2_own_gemm(bool own) { g_own_gemm.store(own ? 1 : 0, std::memory_order_release); }

bool avx2_own_gemm() {
  int v = g_own_gemm.load(std::memory_order_acquire);
  if (v == kUnset) {
    const char* g = std::getenv("BLENDEDPC_GEMM");
    v = g && std::strcmp(g, "own") == 0 ? 1 : 0;
    g_own_gemm.store(v, std::memory_order_release);
  }
  return v == 1;
}

std::string cpu_features() {
  std::string s;
#if defined(__x86_64__) || defined(__i386__)
  auto add = [&s](const char* name, bool on) {
    if (!on) return;
    if (!s.empty()) s += ' ';
    s += name;
  };
  add("sse4.2", __builtin_cpu_supports("sse4.2"));
  add("avx", __builtin_cpu_supports("avx"));
  add("avx2", __builtin_cpu_supports("avx2"));
  add("fma", __builtin_cpu_supports("fma"));
  add("avx512f", __builtin_cpu_supports("avx512f"));
  add("avx512bw", __builtin_cpu_supports("avx512bw"));
  add("avx512dq", __builtin_cpu_supports("avx512dq"));
  add("avx512vl", __builtin_cpu_supports("avx512vl"));
  add("avx512bf16", __builtin_cpu_supports("avx512bf16"));
  if (s.empty()) s = "baseline x86-64";
#elif defined(__aarch64__)
  s = "neon";  // part of armv8-a
#else
  s = "baseline";
#endif
  return s;
}

}  // namespace bpc::nn
