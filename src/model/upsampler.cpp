#include "blendedpc/model/upsampler.hpp"

#include <cmath>
#include <cstring>

#include "blendedpc/core/error.hpp"
#include "trunk.hpp"

namespace bpc::model {

namespace detail {

// The upstream state_dict order (point_e/models/transformer.py
// CLIPImageGridUpsamplePointDiffusionTransformer): buffers registered first.
UpsamplerWeights load_upsampler_weights(TensorSource& src, const UpsamplerConfig& cfg) {
  const int w = cfg.width;
  UpsamplerWeights uw;
  uw.channel_scales = src.get("channel_scales", {cfg.in_channels});
  uw.channel_biases = src.get("channel_biases", {cfg.in_channels});
  uw.trunk = load_trunk(src, w);
  for (int i = 0; i < cfg.layers; ++i)
    uw.blocks.push_back(load_plain_block(src, "backbone.resblocks." + std::to_string(i), w));
  uw.trunk.ln_post = src.layer_norm("ln_post", w);
  uw.trunk.input_proj = src.linear("input_proj", cfg.in_channels, w);
  uw.trunk.output_proj = src.linear("output_proj", w, cfg.out_channels);
  uw.cond_point_proj = src.linear("cond_point_proj", cfg.in_channels, w);
  uw.clip_embed_ln = src.layer_norm("clip_embed.0", cfg.grid_dim);
  uw.clip_embed_proj = src.linear("clip_embed.1", cfg.grid_dim, w);
  return uw;
}

}  // namespace detail

Upsampler Upsampler::load(const std::filesystem::path& path, const LoadOptions& options) {
  auto f = weights::SafeTensorsFile::open(path);
  const std::string where = path.string();
  if (options.check_kind && f->kind() != "upsampler")
    throw InputError(where, "metadata kind is '" + f->kind() + "', expected 'upsampler'");
  UpsamplerConfig cfg;
  cfg.width = detail::tensor_dim(*f, "ln_pre.weight", 1, 0);
  cfg.layers = nn::count_blocks(*f, "backbone.resblocks");
  if (cfg.layers == 0) throw InputError(where, "missing tensor 'backbone.resblocks.0.ln_1.weight'");
  cfg.heads = detail::resolve_heads(*f, options.heads, cfg.width);
  cfg.grid_dim = detail::tensor_dim(*f, "clip_embed.0.weight", 1, 0);
  cfg.in_channels = detail::tensor_dim(*f, "input_proj.weight", 2, 1);
  cfg.out_channels = detail::tensor_dim(*f, "output_proj.weight", 2, 0);
  const auto& c = f->config();
  auto config_int = [&](const char* key, int dflt) {
    if (!c.contains(key)) return dflt;
    const int v = f->config_int(key, dflt);
    if (v <= 0)
      throw InputError(where, std::string("config \"") + key + "\" = " + c[key].dump() + ", expected a positive integer");
    return v;
  };
  cfg.n_points = options.n_points > 0 ? options.n_points : config_int("n_points", cfg.n_points);
  cfg.cond_points = options.cond_points > 0 ? options.cond_points : config_int("cond_points", cfg.cond_points);
  cfg.grid_tokens = config_int("grid_tokens", cfg.grid_tokens);
  detail::check_config_value(*f, "width", cfg.width);
  detail::check_config_value(*f, "layers", cfg.layers);
  detail::FileSource src(f);
  UpsamplerWeights w = detail::load_upsampler_weights(src, cfg);
  f->require_all_used();
  return Upsampler(cfg, std::move(w), f, options.max_batch);
}

Upsampler::Upsampler(UpsamplerConfig config, UpsamplerWeights weights, WeightStorage storage, int max_batch)
    : cfg_(config), w_(std::move(weights)), storage_(std::move(storage)) {
  block_cfg_.width = cfg_.width;
  block_cfg_.heads = cfg_.heads;
  block_cfg_.mlp_width = cfg_.mlp_width();
  block_cfg_.layout = nn::QkvLayout::PerHeadFused;
  block_cfg_.act = nn::Activation::GeluErf;
  // The zero image grid's token: LayerNorm of a zero vector is its bias.
  grid_token_.resize(cfg_.width);
  std::vector<float> zero(cfg_.grid_dim, 0.f), ln(cfg_.grid_dim);
  w_.clip_embed_ln.forward(zero.data(), 1, ln.data());
  w_.clip_embed_proj.forward(ln.data(), 1, grid_token_.data());
  key_log_weight_.assign(cfg_.collapsed_tokens(), 0.f);
  key_log_weight_[1] = std::log(float(cfg_.grid_tokens));
  reserve(std::max(1, max_batch));
}

void Upsampler::reserve(int batch) {
  if (batch <= s_.batch) return;
  const size_t t = cfg_.collapsed_tokens(), w = cfg_.width;
  s_.batch = batch;
  s_.h.resize(batch * t * w);
  s_.block.reserve(block_cfg_, int(batch * t));
  s_.small.resize(std::max<size_t>(5 * w, cfg_.in_channels * size_t(cfg_.cond_points)));
}

void Upsampler::forward(std::span<const float> x, std::span<const int> t, std::span<const float> low_res,
                        std::span<float> out, int out_channels) {
  const int batch = int(t.size());
  const int n = cfg_.n_points, m = cfg_.cond_points, tk = cfg_.collapsed_tokens(), w = cfg_.width;
  const int ch = cfg_.in_channels;
  if (batch <= 0) throw InputError("t", "empty batch");
  if (out_channels < 1 || out_channels > cfg_.out_channels)
    throw InputError("out_channels", std::to_string(out_channels) + ", expected 1.." +
                                         std::to_string(cfg_.out_channels));
  detail::check_size("x", x.size(), size_t(batch) * ch * n);
  detail::check_size("low_res", low_res.size(), size_t(batch) * ch * m);
  detail::check_size("out", out.size(), size_t(batch) * out_channels * n);
  reserve(batch);
  float* h = s_.h.data();
  for (int b = 0; b < batch; ++b) {
    float* hb = h + size_t(b) * tk * w;
    detail::time_token(w_.trunk, t[b], w, hb, s_.small.data());
    std::memcpy(hb + w, grid_token_.data(), sizeof(float) * w);
    // low_res * channel_scales + channel_biases, then cond_point_proj.
    float* scaled = s_.small.data();
    const float* lr = low_res.data() + size_t(b) * ch * m;
    for (int c = 0; c < ch; ++c)
      for (int i = 0; i < m; ++i)
        scaled[size_t(c) * m + i] = lr[size_t(c) * m + i] * w_.channel_scales[c] + w_.channel_biases[c];
    detail::point_tokens(w_.cond_point_proj, scaled, m, hb + 2 * w);
    detail::point_tokens(w_.trunk.input_proj, x.data() + size_t(b) * ch * n, n, hb + size_t(2 + m) * w);
    w_.trunk.ln_pre.forward(hb, tk, hb);
  }
  for (int l = 0; l < cfg_.layers; ++l) {
    detail::plain_block(w_.blocks[l], block_cfg_, h, batch, tk, s_.block, key_log_weight_.data());
    if (debug_)
      for (int b = 0; b < batch; ++b)
        debug_("after_block_" + std::to_string(l), b, h + size_t(b) * tk * w, tk, w);
  }
  const int keep0 = 2 + m;  // drop time, grid, low-res tokens
  for (int b = 0; b < batch; ++b) {
    float* hb = h + size_t(b) * tk * w;
    float* post = s_.block.x_ln.data() + size_t(b) * tk * w;
    w_.trunk.ln_post.forward(hb + size_t(keep0) * w, n, post);
    detail::output_channels(w_.trunk.output_proj, post, n, out_channels,
                            out.data() + size_t(b) * out_channels * n);
  }
}

static double plain_flops(double t, double w, double layers) {
  return layers * (2 * t * w * 3 * w + 4 * t * t * w + 2 * t * w * w + 16 * t * w * w);
}

double Upsampler::forward_flops(int batch) const {
  const double w = cfg_.width;
  return batch * (plain_flops(cfg_.collapsed_tokens(), w, cfg_.layers) +
                  2 * (cfg_.n_points + cfg_.cond_points) * w * 6 + 2 * cfg_.n_points * w * 12);
}

double Upsampler::upstream_forward_flops(int batch) const {
  const double w = cfg_.width;
  return batch * (plain_flops(cfg_.tokens(), w, cfg_.layers) +
                  2 * (cfg_.n_points + cfg_.cond_points) * w * 6 + 2 * cfg_.n_points * w * 12 +
                  2 * cfg_.grid_tokens * cfg_.grid_dim * w);
}

}  // namespace bpc::model
