#include "blendedpc/model/clip_vision.hpp"

#include <cmath>
#include <cstring>

#include "blendedpc/core/error.hpp"

namespace bpc::model {

ClipVisionEncoder::ClipVisionEncoder(std::shared_ptr<const weights::SafeTensorsFile> file, int heads_override,
                                     const std::string& prefix)
    : file_(std::move(file)) {
  const auto& f = *file_;
  const std::string where = f.path().string();
  const std::string p = prefix == "auto" ? (f.has("visual.conv1.weight") ? "visual." : "") : prefix;
  if (!f.has(p + "conv1.weight"))
    throw InputError(where, "no tensor '" + p + "conv1.weight': not a CLIP vision tower");
  auto conv = f.floats(p + "conv1.weight");
  if (conv.shape.size() != 4 || conv.shape[1] != 3 || conv.shape[2] != conv.shape[3])
    throw InputError(where, "tensor '" + p + "conv1.weight' has shape " + weights::shape_str(conv.shape) +
                                ", expected [width, 3, patch, patch]");
  cfg_.width = int(conv.shape[0]);
  cfg_.patch = int(conv.shape[2]);
  const int w = cfg_.width;
  auto pe = f.floats(p + "positional_embedding");
  if (pe.shape.size() != 2 || pe.shape[1] != w)
    throw InputError(where, "tensor '" + p + "positional_embedding' has shape " + weights::shape_str(pe.shape) +
                                ", expected [grid^2 + 1, " + std::to_string(w) + "]");
  const int64_t tokens = pe.shape[0];
  cfg_.grid = int(std::lround(std::sqrt(double(tokens - 1))));
  if (int64_t(cfg_.grid) * cfg_.grid + 1 != tokens || cfg_.grid < 1)
    throw InputError(where, "tensor '" + p + "positional_embedding' has " + std::to_string(tokens) +
                                " rows, expected grid^2 + 1 (one class token plus a square patch grid)");
  cfg_.resolution = cfg_.grid * cfg_.patch;
  auto ce = f.floats(p + "class_embedding", {w});
  auto proj = f.floats(p + "proj");
  if (proj.shape.size() != 2 || proj.shape[0] != w)
    throw InputError(where, "tensor '" + p + "proj' has shape " + weights::shape_str(proj.shape) + ", expected [" +
                                std::to_string(w) + ", embed_dim]");
  cfg_.embed_dim = int(proj.shape[1]);
  cfg_.layers = nn::count_blocks(f, p + "transformer.resblocks");
  if (cfg_.layers == 0) throw InputError(where, "no '" + p + "transformer.resblocks.0.*' tensors");
  if (heads_override > 0)
    cfg_.heads = heads_override;
  else if (f.config().contains("heads"))
    cfg_.heads = f.config_int("heads", 0);
  else
    cfg_.heads = w / 64;  // openai/CLIP build_model: vision_heads = vision_width // 64
  if (cfg_.heads <= 0 || w % cfg_.heads)
    throw InputError(where, "heads " + std::to_string(cfg_.heads) + " does not divide width " + std::to_string(w) +
                                (heads_override <= 0 && !f.config().contains("heads")
                                     ? " (no config 'heads': inferred as width / 64)"
                                     : ""));
  conv1_ = conv.data;
  positional_embedding_ = pe.data;
  class_embedding_ = ce.data;
  proj_ = proj.data;
  ln_pre_ = nn::LayerNorm::load(f, p + "ln_pre", w);
  ln_post_ = nn::LayerNorm::load(f, p + "ln_post", w);
  block_cfg_ = {w, cfg_.heads, 4 * w, nn::QkvLayout::Split, nn::Activation::QuickGelu, false};
  for (int i = 0; i < cfg_.layers; ++i)
    blocks_.push_back(nn::BlockWeights::load(f, p + "transformer.resblocks." + std::to_string(i), block_cfg_,
                                             nn::BlockNames::clip()));
}

std::vector<float> ClipVisionEncoder::encode(const std::vector<float>& pixel_values, ClipVisionDebug* debug) const {
  const int w = cfg_.width, P = cfg_.patch, G = cfg_.grid, R = cfg_.resolution, T = cfg_.tokens();
  if (pixel_values.size() != size_t(3) * R * R)
    throw InputError("clip vision", "expected pixel_values [3, " + std::to_string(R) + ", " + std::to_string(R) +
                                        "], got " + std::to_string(pixel_values.size()) + " values");
  // conv1 with kernel = stride = P: each patch flattened (channel, ky, kx), grid row-major.
  const int K = 3 * P * P;
  std::vector<float> patches(size_t(G) * G * K);
  for (int gy = 0; gy < G; ++gy)
    for (int gx = 0; gx < G; ++gx) {
      float* dst = &patches[(size_t(gy) * G + gx) * K];
      for (int c = 0; c < 3; ++c)
        for (int ky = 0; ky < P; ++ky)
          std::memcpy(dst + (size_t(c) * P + ky) * P,
                      &pixel_values[(size_t(c) * R + size_t(gy * P + ky)) * R + size_t(gx * P)], sizeof(float) * P);
    }
  std::vector<float> h(size_t(T) * w);
  std::memcpy(h.data(), class_embedding_, sizeof(float) * w);
  // rows 1.. = patches [G^2, K] x conv1^T [K, W]
  nn::gemm(false, true, G * G, w, K, 1.f, patches.data(), K, conv1_, K, 0.f, h.data() + w, w);
  for (size_t i = 0; i < h.size(); ++i) h[i] += positional_embedding_[i];
  if (debug) debug->embed = h;
  ln_pre_.forward(h.data(), T, h.data());
  if (debug) debug->ln_pre = h;
  nn::BlockScratch scratch;
  scratch.reserve(block_cfg_, T);
  for (int l = 0; l < cfg_.layers; ++l) {
    nn::residual_block(blocks_[size_t(l)], block_cfg_, h.data(), T, scratch);  // no mask
    if (debug) debug->after_block.push_back(h);
  }
  std::vector<float> cls(static_cast<size_t>(w));
  ln_post_.forward(h.data(), 1, cls.data());  // token 0 only
  if (debug) debug->ln_post_cls = cls;
  std::vector<float> out(size_t(cfg_.embed_dim));
  // x @ proj, [W] x [W, E] (a raw parameter, not a Linear: no transpose)
  nn::gemm(false, false, 1, cfg_.embed_dim, w, 1.f, cls.data(), w, proj_, cfg_.embed_dim, 0.f, out.data(),
           cfg_.embed_dim);
  return out;
}

// --- tiny random weights ---------------------------------------------------

}  // namespace bpc::model
