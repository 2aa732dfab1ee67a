#include "blendedpc/nn/batchnorm.hpp"

#include <cmath>

#include "blendedpc/core/error.hpp"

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

}  // namespace bpc::nn
