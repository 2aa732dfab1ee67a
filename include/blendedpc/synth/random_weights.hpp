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
#include "blendedpc/model/sdf.hpp"
#include "blendedpc/model/upsampler.hpp"
#include "blendedpc/weights/safetensors.hpp"

namespace bpc::synth {

// Tiny config helpers (width, layers, heads, points).
model::InpaintEConfig inpaint_e_config(int width, int layers, int heads, int n_points, bool plain_blocks = true);
model::UpsamplerConfig upsampler_config(int width, int layers, int heads, int n_points, int cond_points);

// Weight files (kind + config metadata set) ready to write().
weights::SafeTensorsWriter tiny_inpaint_e_weights(const model::InpaintEConfig& cfg, uint64_t seed);
weights::SafeTensorsWriter tiny_upsampler_weights(const model::UpsamplerConfig& cfg, uint64_t seed);

// The same values as models in memory (no file).
model::InpaintE random_inpaint_e(const model::InpaintEConfig& cfg, uint64_t seed, int max_batch = 2);
model::Upsampler random_upsampler(const model::UpsamplerConfig& cfg, uint64_t seed, int max_batch = 1);

// Plain Point-E (model/pointe_base.hpp), a file for the tiny CLI tests.
weights::SafeTensorsWriter tiny_pointe_base_weights(const model::InpaintEConfig& cfg, uint64_t seed);

// The SDF model (model/sdf.hpp): a "pointe-sdf" file for the tiny CLI tests, or the
// model in memory (bench).
model::SdfConfig sdf_config(int width, int encoder_layers, int encoder_heads, int decoder_layers, int decoder_heads,
                     int n_ctx);
model::SdfConfig real_sdf_config();  // point_e/models/configs.py MODEL_CONFIGS["sdf"]
weights::SafeTensorsWriter tiny_sdf_weights(const model::SdfConfig& cfg, uint64_t seed);
model::SdfModel random_sdf(const model::SdfConfig& cfg, uint64_t seed);

}  // namespace bpc::synth
