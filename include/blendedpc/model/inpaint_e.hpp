#pragma once
// Inpaint-E: Point-E base40M-textvec (CLIPImagePointDiffusionTransformer) with
// BlendedPC's cross-entity control blocks (TAU-VAILab/BlendedPC
// point_e/models/transformer.py create_control_layers), and the plain Point-E
// forward over backbone.resblocks of the same file.
//
// Inputs / outputs (batch B, N points, T = N + 2 tokens):
//   x          [B, 6, N]  channel-first (the sampler's scaled noisy sample times c_in)
//   t          [B]        integer timesteps 0..1023
//   embeddings [B, 768]   L2-normalised CLIP text vectors (all-zero row = unconditional)
//   guidance   [B, 6, N]  the guide cloud, UNSCALED encode() layout (xyz raw, RGB 0..255)
//   out        [B, C, N]  C = out_channels (12: eps 0..5, variance values 6..11; 6: eps only)
//
// Guided forward per control block i, with g = tok(guidance) never updated:
//   a = ln_1(h); q = c_q1(a) + ZC(c_q2(ln1_guidance(g))); qkv = [q | c_kv(a)]
//   h += c_proj(attention(qkv)); h += mlp(ln_2(h))
// ZC (zero_conv, [T,T,1]) mixes token positions. g's rows 2.. depend on the
// guidance cloud only, so GuidanceCache keeps per layer
//   C_l = zc_bias 1^T + W_l[:, 2:] c_q2(ln1_guidance(g[2:]))
// and a call adds the rank-2 term W_l[:, 0:2] c_q2(ln1_guidance(g[0:2])) for
// the text and time rows: exact up to reassociation (docs/performance.md).
//
// Config, weights (views into the mapped file) and scratch are kept apart;
// forwards allocate nothing once the scratch fits the batch.
#include <cstdint>
#include <filesystem>
#include <memory>
#include <span>
#include <vector>

#include "blendedpc/model/common.hpp"

namespace bpc::model {

struct InpaintEConfig {
  int width = 0;     // ln_pre.weight [W]
  int layers = 0;    // count of backbone.ctrl_resblocks.{i}
  int heads = 0;     // config "heads" or LoadOptions::heads
  int n_points = 0;  // zero_conv.weight [T, T, 1], T = n_points + 2
  int clip_dim = 768;        // clip_embed.weight [W, clip_dim]
  int in_channels = 6;
  int out_channels = 12;
  bool plain_blocks = true;  // backbone.resblocks.* present (forward_plain available)
  int tokens() const { return n_points + 2; }
  int mlp_width() const { return 4 * width; }
};

// backbone.ctrl_resblocks.{i}: ResidualCrossEntityAttentionBlock.
struct CrossEntityBlockWeights {
  nn::LayerNorm ln_1, ln1_guidance, ln_2;
  nn::Linear c_q1;    // attn.c_q1 [W, W]: fused qkv channels [0, W) from the x stream
  nn::Linear c_q2;    // attn.c_q2 [W, W]: the same channels from the guidance stream
  nn::Linear c_kv;    // attn.c_kv [2W, W]: fused channels [W, 3W)
  nn::Linear c_proj;  // attn.c_proj [W, W]
  const float* zero_conv_weight = nullptr;  // attn.zero_conv.weight [T, T, 1] (row o, column i)
  const float* zero_conv_bias = nullptr;    // attn.zero_conv.bias [T]
  nn::Linear mlp_c_fc, mlp_c_proj;          // [4W, W], [W, 4W]
};

struct InpaintEWeights {
  TrunkWeights trunk;
  nn::Linear clip_embed;  // clip_embed [W, clip_dim]
  std::vector<CrossEntityBlockWeights> ctrl;  // backbone.ctrl_resblocks
  std::vector<nn::BlockWeights> plain;        // backbone.resblocks (empty if absent)
};

// Per-guidance-cloud precomputation (once per sampling pass). Holds G clouds.
class GuidanceCache {
 public:
  int clouds() const { return clouds_; }
  size_t bytes() const { return (point_tokens_.size() + base_.size()) * sizeof(float); }

 private:
  friend class InpaintE;
  int clouds_ = 0, layers_ = 0, n_points_ = 0, width_ = 0;
  std::vector<float> point_tokens_;  // [G, N, W]: ln_pre(input_proj(guidance^T)) = rows 2.. of g
  std::vector<float> base_;          // [G, L, T, W]: C_l above
};

class InpaintE {
 public:
  // Loads an "inpaint-e" file. Every expected tensor is checked by name and
  // shape; any other tensor is an error. backbone.resblocks.* are optional.
  static InpaintE load(const std::filesystem::path& path, const LoadOptions& options = {});
  // From weights already resolved (the loaders and the random generators use this).
  InpaintE(InpaintEConfig config, InpaintEWeights weights, WeightStorage storage, int max_batch = 2);

  const InpaintEConfig& config() const { return cfg_; }
  const InpaintEWeights& weights() const { return w_; }
  void set_debug_hook(DebugHook hook) { debug_ = std::move(hook); }

  // Prepares G = guidance.size() / (6 N) clouds [G, 6, N].
  GuidanceCache prepare_guidance(std::span<const float> guidance);
  void prepare_guidance(std::span<const float> guidance, GuidanceCache& cache);

  // Guided forward on prepared guidance. cloud_of[b] picks item b's cloud; empty:
  // item b uses cloud b when G == B, cloud 0 when G == 1.
  void forward(std::span<const float> x, std::span<const int> t, std::span<const float> embeddings,
               const GuidanceCache& cache, std::span<const int> cloud_of, std::span<float> out,
               int out_channels = 12);
  // Guided forward with the guidance given per item [B, 6, N]; prepares the
  // distinct clouds into an internal cache (a CFG pair's shared guidance once).
  void forward(std::span<const float> x, std::span<const int> t, std::span<const float> embeddings,
               std::span<const float> guidance, std::span<float> out, int out_channels = 12);
  // The same math without the cache (full c_q2 and zero_conv every call): the
  // reference the cached path is checked against.
  void forward_uncached(std::span<const float> x, std::span<const int> t,
                        std::span<const float> embeddings, std::span<const float> guidance,
                        std::span<float> out, int out_channels = 12);
  // Plain Point-E base40M-textvec over backbone.resblocks (text-to-point-cloud).
  void forward_plain(std::span<const float> x, std::span<const int> t,
                     std::span<const float> embeddings, std::span<float> out, int out_channels = 12);

  // Floating-point operations of one guided forward of `batch` items (cached
  // guidance when `cached`), counting a multiply-add as 2.
  double forward_flops(int batch, bool cached) const;

 private:
  struct Scratch {
    int batch = 0;
    std::vector<float> h;       // [B, T, W] residual stream
    nn::BlockScratch block;     // x_ln, qkv, attn, mlp for B*T rows
    std::vector<float> cond;    // [B, 2, W] tokens 0, 1 after ln_pre (shared by h and g)
    std::vector<float> g;       // [B, T, W] guidance tokens (uncached path only)
    std::vector<float> q01;     // [2, W]
    std::vector<float> g_ln;    // [T, W]
    std::vector<float> gq;      // [T, W]
    std::vector<float> small;   // [clip_dim + 5W]
    GuidanceCache own_cache;
    std::vector<int> cloud_of;
    std::vector<const float*> distinct;  // [B] distinct guidance clouds of a call
  };
  enum class Mode { Cached, Uncached, Plain };
  void reserve(int batch);
  void run(Mode mode, std::span<const float> x, std::span<const int> t,
           std::span<const float> embeddings, std::span<const float> guidance,
           const GuidanceCache* cache, std::span<const int> cloud_of, std::span<float> out,
           int out_channels);
  void prepare_cloud(const float* guidance, GuidanceCache& cache, int cloud);

  InpaintEConfig cfg_;
  InpaintEWeights w_;
  WeightStorage storage_;
  nn::BlockConfig block_cfg_;
  Scratch s_;
  DebugHook debug_;
};

// The loader behind load_inpaint_e, on any tensor source (synth/random_weights.hpp
// generates through it): the upstream state_dict order.
namespace detail {
class TensorSource;
InpaintEWeights load_inpaint_e_weights(TensorSource& src, const InpaintEConfig& cfg);
}  // namespace detail

}  // namespace bpc::model
