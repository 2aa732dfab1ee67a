#include "blendedpc/nn/ops.hpp"

#include <cblas.h>
#include <omp.h>

#include <Eigen/Core>
#include <unsupported/Eigen/SpecialFunctions>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstring>

#include "blendedpc/core/error.hpp"
#include "blendedpc/nn/kernel_path.hpp"
#include "gemm_avx512.hpp"
#include "gemm_bf16.hpp"

// Eigen's AVX-512 packet math (the vectorised erf of gelu_erf, the max/min of
// softmax_rows) trips GCC 12's "__Y may be used uninitialized" inside the
// intrinsics headers: the false positive of GCC bug 105593 (see kernel_common.hpp).
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"

namespace bpc::nn {

// Row chunks of a product: a fixed size, so the pieces (and their rounding)
// are the same whatever the thread count.
constexpr int kGemmRowChunk = 256;

extern "C" char* openblas_get_corename(void);
extern "C" void openblas_set_num_threads(int);

namespace {
std::atomic<Precision> g_precision{Precision::F32};
}

void set_precision(Precision p) {
  g_precision = p == Precision::BF16 && detail::bf16_gemm_available() ? Precision::BF16 : Precision::F32;
}
Precision precision() {
  // bf16 runs on the avx512 path only (a test or bench may force another path after set_precision)
  const Precision p = g_precision.load(std::memory_order_relaxed);
  return p == Precision::BF16 && detail::bf16_gemm_available() ? Precision::BF16 : Precision::F32;
}
const char* precision_name(Precision p) { return p == Precision::BF16 ? "bf16" : "fp32"; }

namespace detail {
const Fp32Kernels* gemm_kernels() {
  switch (kernel_path()) {
    case KernelPath::Avx512: return &avx512_kernels();
    // OpenBLAS 0.3.21's Zen sgemm against our AVX2 GEMM, in one run on a
    // shared 2-core Zen 3 ([1026, 512] x [512, 1536], bench --paths): about
    // 1.6x faster, so it is the default (avx2_own_gemm() picks ours).
    case KernelPath::Avx2: return avx2_own_gemm() ? &avx2_kernels() : nullptr;
    case KernelPath::Portable: return nullptr;
  }
  return nullptr;
}
const Fp32Kernels* attention_kernels() {
  switch (kernel_path()) {
    case KernelPath::Avx512: return &avx512_kernels();
    case KernelPath::Avx2: return &avx2_kernels();
    case KernelPath::Portable: return nullptr;
  }
  return nullptr;
}
}  // namespace detail

std::string gemm_backend() {
  if (const auto* k = detail::gemm_kernels()) return k->name;  // "avx512" or "avx2"
  const char* core = openblas_get_corename();
  return std::string("openblas-") + (core ? core : "?");
}

void gemm(bool trans_a, bool trans_b, int m, int n, int k, float alpha, const float* a, int lda,
          const float* b, int ldb, float beta, float* c, int ldc) {
  if (m == 0 || n == 0) return;
  if (const auto* kern = detail::gemm_kernels()) {
    kern->gemm({trans_a, trans_b, m, n, k, alpha, a, lda, b, ldb, beta, c, ldc});
    return;
  }
  // OpenBLAS single-threaded inside our row chunks, also where nothing called
  // set_num_threads (a program or test using the library directly): its own
  // pool would change the rounding with the thread count, and its idle workers
  // yield in a loop beside our OpenMP threads (an oracle replay on 2 cores: 74 s
  // with the pool, 22 s without).
  static const bool blas_single = (openblas_set_num_threads(1), true);
  (void)blas_single;
  const int chunks = (m + kGemmRowChunk - 1) / kGemmRowChunk;
  auto piece = [&](int ci) {
    const int r0 = ci * kGemmRowChunk, mr = std::min(kGemmRowChunk, m - r0);
    // op(A) row r0: row r0 of A, or column r0 of a transposed A.
    const float* ac = trans_a ? a + r0 : a + size_t(r0) * lda;
    cblas_sgemm(CblasRowMajor, trans_a ? CblasTrans : CblasNoTrans, trans_b ? CblasTrans : CblasNoTrans, mr, n, k,
                alpha, ac, lda, b, ldb, beta, c + size_t(r0) * ldc, ldc);
  };
  if (chunks == 1 || omp_in_parallel()) {
    for (int ci = 0; ci < chunks; ++ci) piece(ci);
    return;
  }
#pragma omp parallel for schedule(dynamic, 1)
  for (int ci = 0; ci < chunks; ++ci) piece(ci);
}

Linear Linear::load(const weights::SafeTensorsFile& f, const std::string& prefix, int in, int out,
                    bool with_bias) {
  Linear l;
  l.in = in;
  l.out = out;
  l.weight = f.floats(prefix + ".weight", {out, in}).data;
  if (with_bias) l.bias = f.floats(prefix + ".bias", {out}).data;
  return l;
}

Linear Linear::load_named(const weights::SafeTensorsFile& f, const std::string& weight_name,
                          const std::string& bias_name, int in, int out) {
  Linear l;
  l.in = in;
  l.out = out;
  l.weight = f.floats(weight_name, {out, in}).data;
  if (!bias_name.empty()) l.bias = f.floats(bias_name, {out}).data;
  return l;
}

Linear Linear::rows(int row0, int nrows) const {
  Linear l = *this;
  l.bf16 = detail::new_bf16_slot();  // another matrix: its own packing
  l.weight = weight + size_t(row0) * in;
  l.bias = bias ? bias + row0 : nullptr;
  l.out = nrows;
  return l;
}

void Linear::forward(const float* x, int nrows, float* y, bool accumulate, int ldx, int ldy) const {
  if (!ldx) ldx = in;
  if (!ldy) ldy = out;
  if (nrows == 0) return;
  if (precision() == Precision::BF16) {
    detail::bf16_linear(nrows, out, in, x, ldx, weight, bias, accumulate ? 1.f : 0.f, y, ldy, bf16.get());
    return;
  }
  if (const auto* kern = detail::gemm_kernels()) {  // the bias is added in the kernel: y is written once
    kern->gemm({false, true, nrows, out, in, 1.f, x, ldx, weight, in, accumulate ? 1.f : 0.f, y, ldy, bias});
    return;
  }
  if (bias) {
    if (accumulate) {
      for (int r = 0; r < nrows; ++r) {
        float* yr = y + size_t(r) * ldy;
        for (int o = 0; o < out; ++o) yr[o] += bias[o];
      }
    } else {
      for (int r = 0; r < nrows; ++r) std::memcpy(y + size_t(r) * ldy, bias, sizeof(float) * out);
    }
    gemm(false, true, nrows, out, in, 1.f, x, ldx, weight, in, 1.f, y, ldy);
  } else {
    gemm(false, true, nrows, out, in, 1.f, x, ldx, weight, in, accumulate ? 1.f : 0.f, y, ldy);
  }
}

LayerNorm LayerNorm::load(const weights::SafeTensorsFile& f, const std::string& prefix, int dim,
                          float eps) {
  LayerNorm n;
  n.dim = dim;
  n.eps = eps;
  n.weight = f.floats(prefix + ".weight", {dim}).data;
  n.bias = f.floats(prefix + ".bias", {dim}).data;
  return n;
}

void LayerNorm::forward(const float* x, int rows, float* y, int ldx, int ldy) const {
  if (!ldx) ldx = dim;
  if (!ldy) ldy = dim;
  // Rows are independent: the same result on any number of threads.
#pragma omp parallel for schedule(static) if (rows >= 64 && !omp_in_parallel())
  for (int r = 0; r < rows; ++r) {
    const float* xr = x + size_t(r) * ldx;
    float* yr = y + size_t(r) * ldy;
    // Sums in double over 8 fixed lanes, then the lanes in order: vectorises,
    // and the order (so the rounding) never depends on alignment or threads.
    auto lane_sum = [&](auto term) {
      double lane[8] = {0, 0, 0, 0, 0, 0, 0, 0};
      int i = 0;
      for (; i + 8 <= dim; i += 8)
        for (int k = 0; k < 8; ++k) lane[k] += term(double(xr[i + k]));
      for (int k = 0; i < dim; ++i, ++k) lane[k] += term(double(xr[i]));
      double s = 0;
      for (double l : lane) s += l;
      return s;
    };
    const double mean = lane_sum([](double x) { return x; }) / dim;
    const double v = lane_sum([mean](double x) { return (x - mean) * (x - mean); });
    const float rstd = float(1.0 / std::sqrt(v / dim + double(eps)));
    const float m = float(mean);
    for (int i = 0; i < dim; ++i) yr[i] = (xr[i] - m) * rstd * weight[i] + bias[i];
  }
}

namespace {
// Applies f to x[0..n) in chunks of 16 copied into an aligned fixed-size
// array, the tail zero-padded. Every element goes through the same packet
// code whatever the buffer's address: Eigen's dynamic maps peel unaligned
// heads with scalar code (another rounding), which would make results depend
// on where malloc put a buffer, and runs not bit-reproducible.
using Chunk = Eigen::Array<float, 16, 1>;
template <class F>
void for_chunks(float* x, size_t n, F&& f) {
  Chunk buf;
  size_t i = 0;
  for (; i + 16 <= n; i += 16) {
    std::memcpy(buf.data(), x + i, sizeof(Chunk));
    f(buf);
    std::memcpy(x + i, buf.data(), sizeof(Chunk));
  }
  if (i < n) {
    const size_t r = n - i;
    buf.setZero();
    std::memcpy(buf.data(), x + i, r * sizeof(float));
    f(buf);
    std::memcpy(x + i, buf.data(), r * sizeof(float));
  }
}
}  // namespace

void gelu_erf(float* x, size_t n) {
  // Eigen's vectorised erf (a rational fit, a couple of ulp): scalar std::erf
  // cost ~8 % of an Inpaint-E forward. Pieces of 16 Ki elements on the threads
  // (elementwise, so the same result on any number of threads).
  constexpr size_t kPiece = 16384;
  const long pieces = long((n + kPiece - 1) / kPiece);
#pragma omp parallel for schedule(static) if (pieces > 1 && !omp_in_parallel())
  for (long i = 0; i < pieces; ++i) {
    const size_t b = size_t(i) * kPiece;
    for_chunks(x + b, std::min(kPiece, n - b), [](Chunk& a) { a = 0.5f * a * (1.f + (a * float(M_SQRT1_2)).erf()); });
  }
}

void quick_gelu(float* x, size_t n) {
  for (size_t i = 0; i < n; ++i) x[i] = x[i] / (1.f + std::exp(-1.702f * x[i]));
}

void relu(float* x, size_t n) {
  for (size_t i = 0; i < n; ++i) x[i] = x[i] > 0.f ? x[i] : 0.f;
}

void activate(Activation act, float* x, size_t n) {
  switch (act) {
    case Activation::GeluErf: gelu_erf(x, n); break;
    case Activation::QuickGelu: quick_gelu(x, n); break;
    case Activation::Relu: relu(x, n); break;
  }
}

void timestep_embedding(double t, int dim, float* out) {
  const int half = dim / 2;
  const float tf = float(t);
  for (int k = 0; k < half; ++k) {
    // float32 as torch: exp(-log(10000) * arange(half) / half)
    float freq = std::exp(-std::log(10000.f) * float(k) / float(half));
    float a = tf * freq;
    out[k] = std::cos(a);
    out[half + k] = std::sin(a);
  }
  if (dim % 2) out[dim - 1] = 0.f;
}

void softmax_rows(float* x, int rows, int cols) {
  // Vectorised (Eigen's packet exp): the attention scores' softmax is
  // T^2 * heads exps per layer, a fifth of a forward with scalar expf.
  for (int r = 0; r < rows; ++r) {
    float* xr = x + size_t(r) * cols;
    float m = -INFINITY;
    for (int j = 0; j < cols; ++j) m = std::max(m, xr[j]);
    for_chunks(xr, size_t(cols), [m](Chunk& a) { a = (a - m).exp(); });  // exp(-inf) = 0: masked keys drop out
    // A fixed summation order (16 lanes, then the lanes in order): bit-reproducible.
    float lane[16] = {0};
    int j = 0;
    for (; j + 16 <= cols; j += 16)
      for (int k = 0; k < 16; ++k) lane[k] += xr[j + k];
    for (int k = 0; j < cols; ++j, ++k) lane[k] += xr[j];
    float s = 0.f;
    for (float v : lane) s += v;
    const float inv = 1.f / s;
    for (j = 0; j < cols; ++j) xr[j] *= inv;
  }
}

void log_softmax_rows(float* x, int rows, int cols) {
  for (int r = 0; r < rows; ++r) {
    float* xr = x + size_t(r) * cols;
    float m = -INFINITY;
    for (int j = 0; j < cols; ++j) m = std::max(m, xr[j]);
    double s = 0;
    for (int j = 0; j < cols; ++j) s += std::exp(double(xr[j] - m));
    const float lse = m + float(std::log(s));
    for (int j = 0; j < cols; ++j) xr[j] -= lse;
  }
}

}  // namespace bpc::nn
