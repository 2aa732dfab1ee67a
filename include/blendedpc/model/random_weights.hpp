#pragma once
// Deterministic generated weights with the names and layout of the real
// converted files: tiny files for the CLI tests and CI (tools/make-tiny-weights)
// and full-size in-memory models for `blendedpc bench`.
//
// Values: each tensor from its own stream (seed mixed with a hash of its
// name), so a tensor's values do not depend on which others exist. Uniform
// values with zero mean and standard deviation: Linear weights 1/sqrt(in),
// biases 0.02, LayerNorm weights 1 +- (0.05), zero_conv 0.1/sqrt(T); the
// upsampler's channel buffers get their fixed upstream values. Platform
// independent (splitmix64, no <random> distributions).
#include <cstdint>

#include "blendedpc/model/inpaint_e.hpp"
#include "blendedpc/model/upsampler.hpp"
#include "blendedpc/weights/safetensors.hpp"

namespace bpc::model {

// Tiny config helpers (width, layers, heads, points).
InpaintEConfig inpaint_e_config(int width, int layers, int heads, int n_points, bool plain_blocks = true);
UpsamplerConfig upsampler_config(int width, int layers, int heads, int n_points, int cond_points);

// Weight files (kind + config metadata set) ready to write().
weights::SafeTensorsWriter tiny_inpaint_e_weights(const InpaintEConfig& cfg, uint64_t seed);
weights::SafeTensorsWriter tiny_upsampler_weights(const UpsamplerConfig& cfg, uint64_t seed);

// The same values as models in memory (no file).
InpaintE random_inpaint_e(const InpaintEConfig& cfg, uint64_t seed, int max_batch = 2);
Upsampler random_upsampler(const UpsamplerConfig& cfg, uint64_t seed, int max_batch = 1);

}  // namespace bpc::model
