#pragma once
// Eval-mode BatchNorm1d read from a weight file, for the PointNet networks
// (part segmenter, shape classifier) that fold or apply it.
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

}  // namespace bpc::nn
