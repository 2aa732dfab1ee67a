#pragma once
// The Point-E upsampler (point_e/models/transformer.py
// CLIPImageGridUpsamplePointDiffusionTransformer, config "upsample").
//
//   x       [B, 6, N]  the new points being denoised (N = 3072)
//   t       [B]        integer timesteps
//   low_res [B, 6, M]  the base stage's output, UNSCALED (M = 1024); scaled
//                      here by the channel_scales / channel_biases buffers
//   out     [B, C, N]  C = out_channels (12, or 6 for eps only)
//
// Sequence: [time (1), grid (256), low_res (M), x (N)], plain pre-LN blocks,
// ln_post, the last N rows through output_proj. BlendedPC never passes an
// image, so the grid is all zeros: every grid token is
// clip_embed.1(LN(0)) = clip_embed.1(clip_embed.0.bias), the same vector.
// Identical tokens stay identical through every block (all ops are per token
// and their attention queries are equal), so the stream carries ONE grid token
// whose key counts 256 times (score + log 256): exact, and 255 fewer rows.
#include <filesystem>
#include <span>
#include <vector>

#include "blendedpc/model/common.hpp"

namespace bpc::model {

struct UpsamplerConfig {
  int width = 0;          // ln_pre.weight [W]
  int layers = 0;         // count of backbone.resblocks.{i}
  int heads = 0;          // config "heads" or LoadOptions::heads
  int n_points = 3072;    // config "n_points"
  int cond_points = 1024; // config "cond_points"
  int grid_tokens = 256;  // config "grid_tokens" (16 x 16 ViT-L/14 patches)
  int grid_dim = 1024;    // clip_embed.0.weight [grid_dim]
  int in_channels = 6;
  int out_channels = 12;
  // Tokens of the upstream sequence and of ours (grid collapsed to one token).
  int tokens() const { return 1 + grid_tokens + cond_points + n_points; }
  int collapsed_tokens() const { return 2 + cond_points + n_points; }
  int mlp_width() const { return 4 * width; }
};

struct UpsamplerWeights {
  TrunkWeights trunk;
  nn::Linear cond_point_proj;        // cond_point_proj [W, 6]
  nn::LayerNorm clip_embed_ln;       // clip_embed.0 [grid_dim]
  nn::Linear clip_embed_proj;        // clip_embed.1 [W, grid_dim]
  const float* channel_scales = nullptr;  // [6]
  const float* channel_biases = nullptr;  // [6]
  std::vector<nn::BlockWeights> blocks;   // backbone.resblocks
};

class Upsampler {
 public:
  static Upsampler load(const std::filesystem::path& path, const LoadOptions& options = {});
  Upsampler(UpsamplerConfig config, UpsamplerWeights weights, WeightStorage storage, int max_batch = 1);

  const UpsamplerConfig& config() const { return cfg_; }
  void set_debug_hook(DebugHook hook) { debug_ = std::move(hook); }

  void forward(std::span<const float> x, std::span<const int> t, std::span<const float> low_res,
               std::span<float> out, int out_channels = 12);

  // FLOPs of one forward as computed here (grid collapsed), and of the
  // upstream sequence with all grid tokens.
  double forward_flops(int batch) const;
  double upstream_forward_flops(int batch) const;

 private:
  void reserve(int batch);

  UpsamplerConfig cfg_;
  UpsamplerWeights w_;
  WeightStorage storage_;
  nn::BlockConfig block_cfg_;
  std::vector<float> grid_token_;       // [W] clip_embed.1(clip_embed.0.bias)
  std::vector<float> key_log_weight_;   // [T'] log(256) at the grid token, else 0
  struct Scratch {
    int batch = 0;
    std::vector<float> h;      // [B, T', W] residual stream
    nn::BlockScratch block;    // x_ln, qkv, attn, mlp for B*T' rows
    std::vector<float> small;  // [5W]
  } s_;
  DebugHook debug_;
};

// The loader behind load_upsampler, on any tensor source (synth/random_weights.hpp
// generates through it): the upstream state_dict order.
namespace detail {
class TensorSource;
UpsamplerWeights load_upsampler_weights(TensorSource& src, const UpsamplerConfig& cfg);
}  // namespace detail

}  // namespace bpc::model
