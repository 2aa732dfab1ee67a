#include "blendedpc/nn/transformer.hpp"

#include <algorithm>

namespace bpc::nn {

BlockWeights BlockWeights::load(const weights::SafeTensorsFile& f, const std::string& prefix,
                                const BlockConfig& cfg, const BlockNames& n) {
  const std::string p = prefix + ".";
  BlockWeights b;
  b.ln_1 = LayerNorm::load(f, p + n.ln_1, cfg.width);
  b.ln_2 = LayerNorm::load(f, p + n.ln_2, cfg.width);
  b.qkv = Linear::load_named(f, p + n.qkv_weight, p + n.qkv_bias, cfg.width, 3 * cfg.width);
  b.attn_out = Linear::load(f, p + n.attn_out, cfg.width, cfg.width);
  b.mlp_fc = Linear::load(f, p + n.mlp_fc, cfg.width, cfg.mlp_width);
  b.mlp_proj = Linear::load(f, p + n.mlp_proj, cfg.mlp_width, cfg.width);
  return b;
}

void BlockScratch::reserve(const BlockConfig& cfg, int max_tokens) {
  if (max_tokens <= capacity) return;
  capacity = max_tokens;
  size_t t = size_t(max_tokens);
  x_ln.resize(t * cfg.width);
  qkv.resize(t * 3 * cfg.width);
  attn.resize(t * cfg.width);
  mlp.resize(t * cfg.mlp_width);
  att.reserve(128, max_tokens);
}

void mlp_residual(const LayerNorm& ln_2, const Linear& mlp_fc, const Linear& mlp_proj, const BlockConfig& cfg,
                  float* h, int t, BlockScratch& s) {
  ln_2.forward(h, t, s.x_ln.data());
  mlp_fc.forward(s.x_ln.data(), t, s.mlp.data());
  activate(cfg.act, s.mlp.data(), size_t(t) * cfg.mlp_width);
  mlp_proj.forward(s.mlp.data(), t, h, /*accumulate=*/true);
}

void mlp_residual(const BlockWeights& w, const BlockConfig& cfg, float* h, int t, BlockScratch& s) {
  mlp_residual(w.ln_2, w.mlp_fc, w.mlp_proj, cfg, h, t, s);
}

void residual_block(const BlockWeights& w, const BlockConfig& cfg, float* h, int t, BlockScratch& s,
                    const float* key_log_weight) {
  s.reserve(cfg, t);
  w.ln_1.forward(h, t, s.x_ln.data());
  w.qkv.forward(s.x_ln.data(), t, s.qkv.data());
  attention(cfg.attention(), s.qkv.data(), t, s.attn.data(), s.att, 0, t, key_log_weight);
  w.attn_out.forward(s.attn.data(), t, h, /*accumulate=*/true);
  mlp_residual(w, cfg, h, t, s);
}

int count_blocks(const weights::SafeTensorsFile& f, const std::string& prefix, const std::string& probe) {
  int n = 0;
  while (f.has(prefix + "." + std::to_string(n) + "." + probe)) ++n;
  return n;
}

}  // namespace bpc::nn
