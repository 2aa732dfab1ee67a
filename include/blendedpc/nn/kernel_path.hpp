#pragma once
// Which vector kernels the numeric code runs. The library is compiled for the
// distribution baseline (x86-64, armv8-a); the AVX2+FMA and AVX-512 kernels
// are compiled with target attributes and chosen here at run time.
//
//   portable: OpenBLAS sgemm (it picks its own kernels for the CPU: NEON on
//             arm64, AVX2 on x86) and Eigen compiled for the baseline.
//   avx2:     our AVX2+FMA attention kernels (packed keys and values, the
//             exponential fused with the row sums); the other products through
//             OpenBLAS, which `blendedpc bench --paths` measured faster than
//             our AVX2 GEMM (gemm_avx2.cpp) on Zen 3; set_avx2_own_gemm or
//             BLENDEDPC_GEMM=own picks ours.
//   avx512:   our AVX-512 GEMM and attention, and the bf16 fast profile where
//             the CPU has AVX512-BF16.
//
// Each path is bit-identical for any thread count; paths differ from one
// another by rounding only (tests/nn/kernel_paths_test.cpp states the bound).
#include <string>

namespace bpc::nn {

enum class KernelPath { Portable, Avx2, Avx512 };

const char* kernel_path_name(KernelPath p);  // "portable", "avx2", "avx512"

// Whether this CPU (and this build's architecture) can run the path.
bool kernel_path_supported(KernelPath p);

// The fastest path this CPU supports.
KernelPath best_kernel_path();

// The path in effect. On first use it reads BLENDEDPC_KERNEL (portable, avx2,
// avx512, or auto / unset / empty: the best). BLENDEDPC_GEMM=blas (the older
// switch) means portable. Throws InputError for an unknown name or a path the
// CPU lacks; the CLI calls this once at start-up, before any model runs.
KernelPath kernel_path();

// Forces a path (tests, bench); throws InputError where it is not supported.
// Call between model runs, never while one is in flight.
void set_kernel_path(KernelPath p);

// The avx2 path's products (nn::gemm, Linear): OpenBLAS (false, the default)
// or our AVX2 GEMM (true; BLENDEDPC_GEMM=own at start-up). Set between model
// runs only.
void set_avx2_own_gemm(bool own);
bool avx2_own_gemm();

// The vector features this CPU reports that the kernels look at, e.g.
// "avx2 fma f16c avx512f avx512bw avx512dq avx512vl avx512bf16" or "neon".
std::string cpu_features();

}  // namespace bpc::nn
