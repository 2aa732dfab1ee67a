#pragma once
// Internal pieces of the point diffusion transformer trunk shared by
// Inpaint-E, plain Point-E and the upsampler (point_e/models/transformer.py
// PointDiffusionTransformer._forward_with_cond).
#include <span>
#include <string>

#include "blendedpc/core/error.hpp"
#include "blendedpc/model/common.hpp"
#include "blendedpc/model/tensor_source.hpp"

namespace bpc::model::detail {

TrunkWeights load_trunk(TensorSource& src, int width);
nn::BlockWeights load_plain_block(TensorSource& src, const std::string& prefix, int width);

// time_embed(timestep_embedding(t, W)) -> out [W]; tmp holds 5W floats.
void time_token(const TrunkWeights& w, int t, int width, float* out, float* tmp);

// out[n, W] (row stride ldo) = input_proj(x^T) for channel-first x [C, n].
void point_tokens(const nn::Linear& proj, const float* x, int n, float* out, int ldo = 0);

// out[C, n] = output_proj(h)^T, first C output channels, h [n, W].
void output_channels(const nn::Linear& proj, const float* h, int n, int channels, float* out);

// A plain Point-E block over `batch` sequences of t tokens stored back to back
// in h [batch * t, W]: projections over all rows at once, attention per sequence.
void plain_block(const nn::BlockWeights& w, const nn::BlockConfig& cfg, float* h, int batch, int t,
                 nn::BlockScratch& s, const float* key_log_weight = nullptr);

// Resolves heads: the explicit option, else the file config "heads".
int resolve_heads(const weights::SafeTensorsFile& f, int option_heads, int width);
// Dimension `axis` of a tensor that must exist with rank `rank`.
int tensor_dim(const weights::SafeTensorsFile& f, const std::string& name, size_t rank, size_t axis);
// Checks an optional config value against what the tensors say.
void check_config_value(const weights::SafeTensorsFile& f, const char* key, int actual);

// Throws InputError "<what>: got <n> values, expected <want>" unless equal.
void check_size(const char* what, size_t n, size_t want);

}  // namespace bpc::model::detail
