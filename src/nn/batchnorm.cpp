// No FMA contraction in the layer epilogue: upstream (torch CPU) rounds every product.
#pragma GCC optimize("fp-contract=off")
#include "blendedpc/nn/batchnorm.hpp"

#include <algorithm>
#include <cmath>

#include "blendedpc/core/error.hpp"
#include "blendedpc/nn/ops.hpp"

namespace bpc::nn {

BatchNormStats load_batchnorm(const weights::SafeTensorsFile& f, const std::string& prefix, int channels, double eps) {
  auto gamma = f.floats(prefix + ".weight", {channels});
  auto beta = f.floats(prefix + ".bias", {channels});
  auto mean = f.floats(prefix + ".running_mean", {channels});
  auto var = f.floats(prefix + ".running_var", {channels});
  if (f.has(prefix + ".num_batches_tracked")) {
    size_t size = 0;
    f.bytes(prefix + ".num_batches_tracked", &size);  // training counter: not used in eval
  }
  BatchNormStats bn;
  bn.scale.resize(channels);
  bn.mean.resize(channels);
  bn.beta.resize(channels);
  for (int i = 0; i < channels; ++i) {
    if (!(var.data[i] >= 0))
      throw InputError(f.path().string(),
                       "tensor " + prefix + ".running_var: negative or NaN variance at " + std::to_string(i));
    bn.scale[i] = double(gamma.data[i]) / std::sqrt(double(var.data[i]) + eps);
    bn.mean[i] = mean.data[i];
    bn.beta[i] = beta.data[i];
  }
  return bn;
}

ConvBn load_conv_bn(const weights::SafeTensorsFile& f, const std::string& name, int out, int in, bool conv,
                    const std::string& bn, BnMode mode) {
  using RowMatrix = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  const weights::Shape wshape = conv ? weights::Shape{out, in, 1} : weights::Shape{out, in};
  auto w = f.floats(name + ".weight", wshape);
  auto b = f.floats(name + ".bias", {out});
  ConvBn l;
  l.weight = Eigen::Map<const RowMatrix>(w.data, out, in);
  l.bias = Eigen::Map<const Eigen::VectorXf>(b.data, out);
  if (mode == BnMode::none) return l;
  const auto stats = load_batchnorm(f, bn, out);
  if (mode == BnMode::fold) {
    for (int o = 0; o < out; ++o) {
      const double s = stats.scale[o];
      l.weight.row(o) *= static_cast<float>(s);
      l.bias[o] = static_cast<float>((double(l.bias[o]) - stats.mean[o]) * s + stats.beta[o]);
    }
  } else {
    l.scale.resize(out);
    l.shift.resize(out);
    for (int o = 0; o < out; ++o) {
      const double s = stats.scale[o];
      l.scale[o] = static_cast<float>(s);
      l.shift[o] = static_cast<float>(stats.beta[o] - stats.mean[o] * s);
    }
  }
  return l;
}

void conv_bn_forward(const ConvBn& l, const Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>& x,
                     Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>& y, bool relu) {
  if (x.cols() != l.in()) throw Error("conv_bn_forward", "input has " + std::to_string(x.cols()) + " channels, expected " +
                                                           std::to_string(l.in()));
  const int n = static_cast<int>(x.rows()), out = l.out();
  y.resize(n, out);
  gemm(false, true, n, out, l.in(), 1.0f, x.data(), l.in(), l.weight.data(), l.in(), 0.0f, y.data(), out);
  const bool affine = l.scale.size() > 0;
  const float* bias = l.bias.data();
  const float* scale = l.scale.data();
  const float* shift = l.shift.data();
  for (int i = 0; i < n; ++i) {
    float* r = y.row(i).data();
    for (int c = 0; c < out; ++c) {
      float v = r[c] + bias[c];
      if (affine) v = v * scale[c] + shift[c];
      r[c] = relu ? std::max(v, 0.0f) : v;
    }
  }
}

}  // namespace bpc::nn
