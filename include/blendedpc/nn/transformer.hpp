#pragma once
// The residual pre-LN transformer block shared by CLIP and Point-E:
//   h <- h + attn_out(attention(qkv(ln_1(h))))
//   h <- h + mlp_proj(act(mlp_fc(ln_2(h))))
// What differs between the models is data: the qkv layout, the activation,
// the causal mask and the tensor names (BlockNames).
#include <string>
#include <vector>

#include "blendedpc/nn/attention.hpp"
#include "blendedpc/nn/ops.hpp"

namespace bpc::nn {

struct BlockConfig {
  int width = 0;
  int heads = 0;
  int mlp_width = 0;  // 4 * width in every model here
  QkvLayout layout = QkvLayout::PerHeadFused;
  Activation act = Activation::GeluErf;
  bool causal = false;
  AttentionSpec attention() const { return {width, heads, layout, causal}; }
};

// Tensor names of one block, relative to its prefix.
struct BlockNames {
  std::string ln_1 = "ln_1", ln_2 = "ln_2";
  std::string qkv_weight = "attn.c_qkv.weight", qkv_bias = "attn.c_qkv.bias";
  std::string attn_out = "attn.c_proj";
  std::string mlp_fc = "mlp.c_fc", mlp_proj = "mlp.c_proj";
  static BlockNames point_e() { return {}; }
  static BlockNames clip() {
    BlockNames n;
    n.qkv_weight = "attn.in_proj_weight";
    n.qkv_bias = "attn.in_proj_bias";
    n.attn_out = "attn.out_proj";
    return n;
  }
};

struct BlockWeights {
  LayerNorm ln_1, ln_2;
  Linear qkv;       // [3W, W]
  Linear attn_out;  // [W, W]
  Linear mlp_fc;    // [mlp, W]
  Linear mlp_proj;  // [W, mlp]
  static BlockWeights load(const weights::SafeTensorsFile& f, const std::string& prefix,
                           const BlockConfig& cfg, const BlockNames& names);
};

// Activation buffers for blocks of up to max_tokens tokens; allocated once.
struct BlockScratch {
  std::vector<float> x_ln;   // [T, W]
  std::vector<float> qkv;    // [T, 3W]
  std::vector<float> attn;   // [T, W]
  std::vector<float> mlp;    // [T, mlp] (or a row block of it)
  AttentionScratch att;
  int capacity = 0;
  void reserve(const BlockConfig& cfg, int max_tokens);
};

// MLP part only: h += mlp_proj(act(mlp_fc(ln_2(h)))).
void mlp_residual(const BlockWeights& w, const BlockConfig& cfg, float* h, int t, BlockScratch& s);
void mlp_residual(const LayerNorm& ln_2, const Linear& mlp_fc, const Linear& mlp_proj, const BlockConfig& cfg,
                  float* h, int t, BlockScratch& s);

// The whole block, in place on h [T, W].
void residual_block(const BlockWeights& w, const BlockConfig& cfg, float* h, int t, BlockScratch& s,
                    const float* key_log_weight = nullptr);

// Counts the blocks "<prefix>.<i>.*" present in a file (i = 0, 1, ...).
int count_blocks(const weights::SafeTensorsFile& f, const std::string& prefix,
                 const std::string& probe = "ln_1.weight");

}  // namespace bpc::nn
