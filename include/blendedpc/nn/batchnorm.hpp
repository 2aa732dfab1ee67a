#pragma once
// Eval-mode BatchNorm1d read from a weight file, and the 1x1 conv + BatchNorm
// layer both PointNet networks (part segmenter, shape classifier) run.
#include <Eigen/Core>
#include <string>
#include <vector>

#include "blendedpc/weights/safetensors.hpp"

namespace bpc::nn {

// y = (x - mean) * scale + beta with scale = gamma / sqrt(var + eps), in double.
struct BatchNormStats {
  std::vector<double> scale;
  std::vector<double> mean, beta;
};

// Reads <prefix>.{weight,bias,running_mean,running_var}, each of shape [channels],
// and marks <prefix>.num_batches_tracked (a training counter) as read when present.
// eps: torch.nn.BatchNorm1d's default 1e-5. Throws InputError naming the file and
// tensor on a wrong shape or a negative or NaN variance.
BatchNormStats load_batchnorm(const weights::SafeTensorsFile& f, const std::string& prefix, int channels,
                              double eps = 1e-5);

// A pointwise layer: a Conv1d with kernel 1 ([out, in, 1]) or a Linear ([out, in])
// applied to every point (row), with the eval BatchNorm that follows it, either
// folded into weight and bias at load (scale and shift empty) or kept as a
// per-channel affine map y = v * scale + shift.
struct ConvBn {
  Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> weight;  // (out, in)
  Eigen::VectorXf bias;          // (out)
  Eigen::VectorXf scale, shift;  // (out), or empty when folded
  int out() const { return static_cast<int>(weight.rows()); }
  int in() const { return static_cast<int>(weight.cols()); }
};

enum class BnMode {
  none,    // no BatchNorm follows the layer
  fold,    // W' = s W, b' = (b - mean) s + beta (s = gamma / sqrt(var + eps)), in double, stored as float
  affine,  // scale = float(s), shift = float(beta - mean s)
};

// Loads <name>.weight ([out, in, 1] when conv, else [out, in]) and <name>.bias ([out]),
// and the BatchNorm <bn> (load_batchnorm) as `mode` says.
ConvBn load_conv_bn(const weights::SafeTensorsFile& f, const std::string& name, int out, int in, bool conv,
                    const std::string& bn, BnMode mode);

// y (N, out) = act((x W^T + b) * scale + shift) for x (N, in), act = ReLU when relu;
// without the affine map when scale is empty. The product is nn::gemm's; the rest is
// float32, each operation rounded (no contraction).
void conv_bn_forward(const ConvBn& layer, const Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>& x,
                     Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>& y, bool relu);

}  // namespace bpc::nn
