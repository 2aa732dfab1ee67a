#include "trunk.hpp"

#include <cstring>

namespace bpc::model::detail {

TrunkWeights load_trunk(TensorSource& src, int width) {
  TrunkWeights w;
  w.time_embed_c_fc = src.linear("time_embed.c_fc", width, 4 * width);
  w.time_embed_c_proj = src.linear("time_embed.c_proj", 4 * width, width);
  w.ln_pre = src.layer_norm("ln_pre", width);
  return w;  // input_proj, ln_post, output_proj: loaded by the caller in file order
}

nn::BlockWeights load_plain_block(TensorSource& src, const std::string& prefix, int width) {
  // BlendedPC's restructured blocks register attn.c_proj before attn.c_qkv (BlendedPC point_e/models/transformer.py).
  nn::BlockWeights b;
  b.attn_out = src.linear(prefix + ".attn.c_proj", width, width);
  b.qkv = src.linear(prefix + ".attn.c_qkv", width, 3 * width);
  b.ln_1 = src.layer_norm(prefix + ".ln_1", width);
  b.mlp_fc = src.linear(prefix + ".mlp.c_fc", width, 4 * width);
  b.mlp_proj = src.linear(prefix + ".mlp.c_proj", 4 * width, width);
  b.ln_2 = src.layer_norm(prefix + ".ln_2", width);
  return b;
}

void time_token(const TrunkWeights& w, int t, int width, float* out, float* tmp) {
  float* emb = tmp;           // [W]
  float* hidden = tmp + width;  // [4W]
  nn::timestep_embedding(double(t), width, emb);
  w.time_embed_c_fc.forward(emb, 1, hidden);
  nn::gelu_erf(hidden, size_t(4) * width);
  w.time_embed_c_proj.forward(hidden, 1, out);
}

void point_tokens(const nn::Linear& proj, const float* x, int n, float* out, int ldo) {
  const int w = proj.out, c = proj.in;
  if (!ldo) ldo = w;
  for (int r = 0; r < n; ++r) std::memcpy(out + size_t(r) * ldo, proj.bias, sizeof(float) * w);
  // op(A) = x^T [n, C] (x is [C, n] row-major), times W^T [C, W].
  nn::gemm(true, true, n, w, c, 1.f, x, n, proj.weight, c, 1.f, out, ldo);
}

void output_channels(const nn::Linear& proj, const float* h, int n, int channels, float* out) {
  const int w = proj.in;
  for (int ch = 0; ch < channels; ++ch) {
    float* o = out + size_t(ch) * n;
    for (int r = 0; r < n; ++r) o[r] = proj.bias[ch];
  }
  // out [C, n] = W[:C] [C, W] * h^T [W, n]
  nn::gemm(false, true, channels, n, w, 1.f, proj.weight, w, h, w, 1.f, out, n);
}

void plain_block(const nn::BlockWeights& w, const nn::BlockConfig& cfg, float* h, int batch, int t,
                 nn::BlockScratch& s, const float* key_log_weight) {
  const int rows = batch * t, width = cfg.width;
  w.ln_1.forward(h, rows, s.x_ln.data());
  w.qkv.forward(s.x_ln.data(), rows, s.qkv.data());
  for (int b = 0; b < batch; ++b)
    nn::attention(cfg.attention(), s.qkv.data() + size_t(b) * t * 3 * width, t,
                  s.attn.data() + size_t(b) * t * width, s.att, 0, t, key_log_weight);
  w.attn_out.forward(s.attn.data(), rows, h, /*accumulate=*/true);
  nn::mlp_residual(w, cfg, h, rows, s);
}

int resolve_heads(const weights::SafeTensorsFile& f, int option_heads, int width) {
  int heads = option_heads;
  if (heads <= 0) {
    const auto& c = f.config();
    if (!c.contains("heads") || !c["heads"].is_number_integer())
      throw InputError(f.path().string(),
                       "the number of heads is unknown: the file has no config \"heads\" in its "
                       "metadata and none was given");
    heads = f.config_int("heads", 0);
  }
  if (heads <= 0 || width % heads != 0)
    throw InputError(f.path().string(), "config \"heads\" = " + std::to_string(heads) +
                                            " does not divide the width " + std::to_string(width));
  return heads;
}

int tensor_dim(const weights::SafeTensorsFile& f, const std::string& name, size_t rank, size_t axis) {
  if (!f.has(name)) throw InputError(f.path().string(), "missing tensor '" + name + "'");
  const auto& shape = f.info(name).shape;
  if (shape.size() != rank)
    throw InputError(f.path().string(), "tensor '" + name + "' has shape " + weights::shape_str(shape) +
                                            ", expected rank " + std::to_string(rank));
  return int(shape[axis]);
}

void check_config_value(const weights::SafeTensorsFile& f, const char* key, int actual) {
  const auto& c = f.config();
  if (!c.contains(key)) return;
  if (!c[key].is_number_integer() || c[key].get<int>() != actual)
    throw InputError(f.path().string(), std::string("config \"") + key + "\" = " + c[key].dump() +
                                            " does not match the tensors (" + std::to_string(actual) + ")");
}

void check_size(const char* what, size_t n, size_t want) {
  if (n != want)
    throw InputError(what, "got " + std::to_string(n) + " values, expected " + std::to_string(want));
}

}  // namespace bpc::model::detail
