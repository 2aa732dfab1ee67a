#pragma once
// Deterministic pseudo-random PointNet weights for tiny tests and tools/make-tiny-weights.
#include <cstdint>
#include <string>
#include <vector>

#include "blendedpc/model/shape_classifier.hpp"
#include "blendedpc/weights/safetensors.hpp"

namespace bpc::synth {

// Deterministic pseudo-random weights of the full architecture (it has fixed
// widths: about 1.67M parameters) for tiny tests and tools/make-tiny-weights.
// BatchNorm statistics are non-trivial (running_var in [0.5, 1.5]) so that the
// eval-mode path is exercised. Metadata: kind pointnet-seg, config {k, category, parts}.
// dtype F32 or F16 (F16 halves the file to about 3.3 MB).
weights::SafeTensorsWriter tiny_pointnet_seg_weights(int k, uint64_t seed, const std::string& category,
                                                     weights::DType dtype = weights::DType::F32);

// Deterministic pseudo-random weights of the full architecture (828,766
// parameters for 30 classes; the layout is fixed) for tiny tests and
// tools/make-tiny-weights; non-trivial BatchNorm statistics. Metadata: kind
// pointnet-cls, config {n_classes, class_names}. dtype F32 or F16.
weights::SafeTensorsWriter tiny_pointnet_cls_weights(uint64_t seed,
                                                     const std::vector<std::string>& class_names = model::shapetalk_classes(),
                                                     weights::DType dtype = weights::DType::F32);

}  // namespace bpc::synth
