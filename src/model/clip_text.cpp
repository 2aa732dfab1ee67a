#include "blendedpc/model/clip_text.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "blendedpc/core/error.hpp"

namespace bpc::model {

ClipTextEncoder::ClipTextEncoder(std::shared_ptr<const weights::SafeTensorsFile> file, int heads_override,
                                 const std::string& prefix)
    : file_(std::move(file)) {
  const auto& f = *file_;
  const std::string p = prefix;
  auto te = f.floats(p + "token_embedding.weight");
  if (te.shape.size() != 2)
    throw InputError(f.path().string(), "tensor 'token_embedding.weight' must be 2-D [vocab, width]");
  cfg_.vocab = int(te.shape[0]);
  cfg_.width = int(te.shape[1]);
  auto pe = f.floats(p + "positional_embedding");
  if (pe.shape.size() != 2 || pe.shape[1] != cfg_.width)
    throw InputError(f.path().string(), "tensor 'positional_embedding' has shape " +
                                            weights::shape_str(pe.shape) + ", expected [context, " +
                                            std::to_string(cfg_.width) + "]");
  cfg_.context = int(pe.shape[0]);
  auto tp = f.floats(p + "text_projection");
  if (tp.shape.size() != 2 || tp.shape[0] != cfg_.width)
    throw InputError(f.path().string(), "tensor 'text_projection' has shape " + weights::shape_str(tp.shape) +
                                            ", expected [" + std::to_string(cfg_.width) + ", embed_dim]");
  cfg_.embed_dim = int(tp.shape[1]);
  cfg_.layers = nn::count_blocks(f, p + "transformer.resblocks");
  if (cfg_.layers == 0) throw InputError(f.path().string(), "no 'transformer.resblocks.0.*' tensors: not a CLIP text tower");
  if (heads_override > 0)
    cfg_.heads = heads_override;
  else if (f.config().contains("heads"))
    cfg_.heads = f.config_int("heads", 0);
  else
    cfg_.heads = cfg_.width / 64;  // openai/CLIP build_model: transformer_heads = width // 64
  if (cfg_.heads <= 0 || cfg_.width % cfg_.heads)
    throw InputError(f.path().string(), "heads " + std::to_string(cfg_.heads) + " does not divide width " +
                                            std::to_string(cfg_.width));
  token_embedding_ = te.data;
  positional_embedding_ = pe.data;
  text_projection_ = tp.data;
  block_cfg_ = {cfg_.width, cfg_.heads, 4 * cfg_.width, nn::QkvLayout::Split, nn::Activation::QuickGelu, true};
  for (int i = 0; i < cfg_.layers; ++i)
    blocks_.push_back(nn::BlockWeights::load(f, p + "transformer.resblocks." + std::to_string(i), block_cfg_,
                                             nn::BlockNames::clip()));
  ln_final_ = nn::LayerNorm::load(f, p + "ln_final", cfg_.width);
}

std::string ClipTextEncoder::embedded_merges() const {
  if (!file_->has("bpe_merges")) return {};
  size_t n = 0;
  const uint8_t* b = file_->bytes("bpe_merges", &n);
  return std::string(reinterpret_cast<const char*>(b), n);
}

int eot_position(const std::vector<int32_t>& tokens) {
  return int(std::max_element(tokens.begin(), tokens.end()) - tokens.begin());
}

std::vector<float> ClipTextEncoder::run(const std::vector<int32_t>& tokens, int rows, ClipTextDebug* debug) const {
  const int w = cfg_.width;
  if (int(tokens.size()) != cfg_.context)
    throw InputError("clip text", "expected " + std::to_string(cfg_.context) + " tokens, got " +
                                      std::to_string(tokens.size()));
  const int eot = eot_position(tokens);
  std::vector<float> h(size_t(rows) * w);
  for (int i = 0; i < rows; ++i) {
    int id = tokens[size_t(i)];
    if (id < 0 || id >= cfg_.vocab)
      throw InputError("clip text", "token id " + std::to_string(id) + " outside the vocabulary of " +
                                        std::to_string(cfg_.vocab));
    const float* e = token_embedding_ + size_t(id) * w;
    const float* pp = positional_embedding_ + size_t(i) * w;
    for (int c = 0; c < w; ++c) h[size_t(i) * w + c] = e[c] + pp[c];
  }
  if (debug) debug->x_embed = h;
  nn::BlockScratch scratch;
  scratch.reserve(block_cfg_, rows);
  for (int l = 0; l < cfg_.layers; ++l) {
    nn::residual_block(blocks_[size_t(l)], block_cfg_, h.data(), rows, scratch);
    if (debug) debug->after_block.push_back(h);
  }
  if (debug) {
    debug->ln_final.resize(h.size());
    ln_final_.forward(h.data(), rows, debug->ln_final.data());
  }
  std::vector<float> row(w);
  ln_final_.forward(h.data() + size_t(eot) * w, 1, row.data());
  std::vector<float> out(size_t(cfg_.embed_dim), 0.f);
  // x @ text_projection, [W] x [W, E] (a raw parameter, not a Linear: no transpose)
  nn::gemm(false, false, 1, cfg_.embed_dim, w, 1.f, row.data(), w, text_projection_, cfg_.embed_dim, 0.f,
           out.data(), cfg_.embed_dim);
  return out;
}

std::vector<float> ClipTextEncoder::encode(const std::vector<int32_t>& tokens) const {
  return run(tokens, eot_position(tokens) + 1, nullptr);
}

std::vector<float> ClipTextEncoder::encode_full(const std::vector<int32_t>& tokens, ClipTextDebug* debug) const {
  return run(tokens, cfg_.context, debug);
}

std::vector<float> l2_normalized(const std::vector<float>& v) {
  double s = 0;
  for (float x : v) s += double(x) * x;
  float inv = float(1.0 / std::sqrt(s));
  std::vector<float> r(v.size());
  for (size_t i = 0; i < v.size(); ++i) r[i] = v[i] * inv;
  return r;
}

}  // namespace bpc::model
