#pragma once
// Numeric kernels shared by every network (CLIP text/vision, Inpaint-E, the
// upsampler, PointNet). Activations are row-major [rows, features] float32
// buffers; weights are float32 views into a mapped safetensors file, in the
// PyTorch layout (Linear weight [out, in]).
//
// Nothing here allocates on the hot path: callers own the output buffers.
#include <cstdint>
#include <memory>
#include <string>

#include "blendedpc/weights/safetensors.hpp"

namespace bpc::nn {

// C[M,N] = alpha * op(A) op(B) + beta * C, row-major. The kernel path in
// effect (nn/kernel_path.hpp) decides: our AVX-512 kernel (nn/gemm_avx512.cpp),
// our AVX2 one where asked for (nn/gemm_avx2.cpp), else BLAS sgemm in fixed
// 256-row chunks; always on the OpenMP threads, with results independent of
// the thread count.
void gemm(bool trans_a, bool trans_b, int m, int n, int k, float alpha, const float* a, int lda,
          const float* b, int ldb, float beta, float* c, int ldc);

// Precision of the transformer products (Linear layers and attention).
// F32: full fidelity, the default. BF16 (the fast profile): operands rounded
// to bfloat16, products accumulated in fp32 (AVX512-BF16 on the avx512 kernel
// path; elsewhere it falls back to F32). Set once at start-up, before any model runs.
enum class Precision { F32, BF16 };
void set_precision(Precision p);
Precision precision();            // what is in effect (BF16 only where the CPU has it)
const char* precision_name(Precision p);

// Which product nn::gemm runs here: "avx512", "avx2" or "openblas-<core>".
std::string gemm_backend();

namespace detail {
struct Bf16Slot;  // the bf16 fast profile's packed copy of a Linear's weight
std::shared_ptr<Bf16Slot> new_bf16_slot();
}  // namespace detail

// y = x W^T + b (torch.nn.Linear), W [out, in].
struct Linear {
  const float* weight = nullptr;  // [out, in]
  const float* bias = nullptr;    // [out] or null
  int in = 0, out = 0;
  // bf16 profile: the weight converted and packed on first use, shared by
  // copies of this Linear and freed with the last of them.
  std::shared_ptr<detail::Bf16Slot> bf16 = detail::new_bf16_slot();

  // Loads "<prefix>.weight" [out, in] and "<prefix>.bias" [out] (if with_bias).
  static Linear load(const weights::SafeTensorsFile& f, const std::string& prefix, int in, int out,
                     bool with_bias = true);
  // Loads explicitly named tensors (CLIP's in_proj_weight / in_proj_bias).
  static Linear load_named(const weights::SafeTensorsFile& f, const std::string& weight_name,
                           const std::string& bias_name, int in, int out);
  // A view of output rows [row0, row0 + rows) (a slice of a fused projection).
  Linear rows(int row0, int nrows) const;

  // y[rows, out] (row stride ldy, default out) = x[rows, in] (row stride ldx) W^T + b.
  // With accumulate, y += x W^T + b.
  void forward(const float* x, int rows, float* y, bool accumulate = false, int ldx = 0,
               int ldy = 0) const;
};

// torch.nn.LayerNorm over the last dim, population variance, eps inside the sqrt.
struct LayerNorm {
  const float* weight = nullptr;
  const float* bias = nullptr;
  int dim = 0;
  float eps = 1e-5f;

  static LayerNorm load(const weights::SafeTensorsFile& f, const std::string& prefix, int dim,
                        float eps = 1e-5f);
  // y may alias x. Row strides default to dim.
  void forward(const float* x, int rows, float* y, int ldx = 0, int ldy = 0) const;
};

enum class Activation { GeluErf, QuickGelu, Relu };
// In place over n values.
void activate(Activation act, float* x, size_t n);
void gelu_erf(float* x, size_t n);    // 0.5 x (1 + erf(x / sqrt 2)), nn.GELU()
void quick_gelu(float* x, size_t n);  // x sigmoid(1.702 x), CLIP
void relu(float* x, size_t n);

// Point-E's timestep_embedding (point_e/models/util.py): [cos(t f), sin(t f)],
// f_k = exp(-ln(10000) k / half) in float32, half = dim / 2, zero pad if odd.
void timestep_embedding(double t, int dim, float* out);

// Row-wise log-softmax / softmax in place over [rows, cols].
void softmax_rows(float* x, int rows, int cols);
void log_softmax_rows(float* x, int rows, int cols);

}  // namespace bpc::nn
