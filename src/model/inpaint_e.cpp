#include "blendedpc/model/inpaint_e.hpp"

#include <cmath>
#include <cstring>

#include "blendedpc/core/error.hpp"
#include "trunk.hpp"

namespace bpc::model {

namespace detail {

// Requests every tensor in the upstream state_dict order (BlendedPC point_e
// transformer.py, create_control_layers for the control blocks).
InpaintEWeights load_inpaint_e_weights(TensorSource& src, const InpaintEConfig& cfg) {
  const int w = cfg.width, t = cfg.tokens();
  InpaintEWeights iw;
  iw.trunk = load_trunk(src, w);
  if (cfg.plain_blocks)
    for (int i = 0; i < cfg.layers; ++i)
      iw.plain.push_back(load_plain_block(src, "backbone.resblocks." + std::to_string(i), w));
  for (int i = 0; i < cfg.layers; ++i) {
    const std::string p = "backbone.ctrl_resblocks." + std::to_string(i);
    CrossEntityBlockWeights b;
    b.c_proj = src.linear(p + ".attn.c_proj", w, w);
    b.c_kv = src.linear(p + ".attn.c_kv", w, 2 * w);
    b.c_q1 = src.linear(p + ".attn.c_q1", w, w);
    b.c_q2 = src.linear(p + ".attn.c_q2", w, w);
    b.zero_conv_weight = src.get(p + ".attn.zero_conv.weight", {t, t, 1});
    b.zero_conv_bias = src.get(p + ".attn.zero_conv.bias", {t});
    b.ln_1 = src.layer_norm(p + ".ln_1", w);
    b.mlp_c_fc = src.linear(p + ".mlp.c_fc", w, 4 * w);
    b.mlp_c_proj = src.linear(p + ".mlp.c_proj", 4 * w, w);
    b.ln_2 = src.layer_norm(p + ".ln_2", w);
    b.ln1_guidance = src.layer_norm(p + ".ln1_guidance", w);
    iw.ctrl.push_back(b);
  }
  iw.trunk.ln_post = src.layer_norm("ln_post", w);
  iw.trunk.input_proj = src.linear("input_proj", cfg.in_channels, w);
  iw.trunk.output_proj = src.linear("output_proj", w, cfg.out_channels);
  iw.clip_embed = src.linear("clip_embed", cfg.clip_dim, w);
  return iw;
}

}  // namespace detail

InpaintE InpaintE::load(const std::filesystem::path& path, const LoadOptions& options) {
  auto f = weights::SafeTensorsFile::open(path);
  const std::string where = path.string();
  if (options.check_kind && f->kind() != "inpaint-e")
    throw InputError(where, "metadata kind is '" + f->kind() + "', expected 'inpaint-e'");
  InpaintEConfig cfg;
  cfg.width = detail::tensor_dim(*f, "ln_pre.weight", 1, 0);
  cfg.layers = nn::count_blocks(*f, "backbone.ctrl_resblocks");
  if (cfg.layers == 0)
    throw InputError(where, "no control blocks: missing tensor 'backbone.ctrl_resblocks.0.ln_1.weight'");
  const int t = detail::tensor_dim(*f, "backbone.ctrl_resblocks.0.attn.zero_conv.weight", 3, 0);
  if (t < 3) throw InputError(where, "tensor 'backbone.ctrl_resblocks.0.attn.zero_conv.weight' is too small");
  cfg.n_points = t - 2;  // text token + time token + points
  cfg.clip_dim = detail::tensor_dim(*f, "clip_embed.weight", 2, 1);
  cfg.in_channels = detail::tensor_dim(*f, "input_proj.weight", 2, 1);
  cfg.out_channels = detail::tensor_dim(*f, "output_proj.weight", 2, 0);
  cfg.heads = detail::resolve_heads(*f, options.heads, cfg.width);
  const int plain = nn::count_blocks(*f, "backbone.resblocks");
  if (plain != 0 && plain != cfg.layers)
    throw InputError(where, std::to_string(plain) + " backbone.resblocks but " + std::to_string(cfg.layers) +
                                " backbone.ctrl_resblocks; expected the same number");
  cfg.plain_blocks = plain > 0;
  detail::check_config_value(*f, "width", cfg.width);
  detail::check_config_value(*f, "layers", cfg.layers);
  detail::check_config_value(*f, "n_points", cfg.n_points);
  detail::FileSource src(f);
  InpaintEWeights w = detail::load_inpaint_e_weights(src, cfg);
  f->require_all_used();
  return InpaintE(cfg, std::move(w), f, options.max_batch);
}

InpaintE::InpaintE(InpaintEConfig config, InpaintEWeights weights, WeightStorage storage, int max_batch)
    : cfg_(config), w_(std::move(weights)), storage_(std::move(storage)) {
  block_cfg_.width = cfg_.width;
  block_cfg_.heads = cfg_.heads;
  block_cfg_.mlp_width = cfg_.mlp_width();
  block_cfg_.layout = nn::QkvLayout::PerHeadFused;  // point_e/models/transformer.py QKVMultiheadAttention
  block_cfg_.act = nn::Activation::GeluErf;
  reserve(std::max(1, max_batch));
}

void InpaintE::reserve(int batch) {
  if (batch <= s_.batch) return;
  const size_t t = cfg_.tokens(), w = cfg_.width;
  s_.batch = batch;
  s_.h.resize(batch * t * w);
  s_.block.reserve(block_cfg_, int(batch * t));
  s_.cond.resize(batch * 2 * w);
  s_.q01.resize(2 * w);
  s_.g_ln.resize(t * w);
  s_.gq.resize(t * w);
  s_.small.resize(cfg_.clip_dim + 5 * w);
  s_.cloud_of.resize(batch);
  s_.distinct.reserve(batch);
}

GuidanceCache InpaintE::prepare_guidance(std::span<const float> guidance) {
  GuidanceCache c;
  prepare_guidance(guidance, c);
  return c;
}

void InpaintE::prepare_guidance(std::span<const float> guidance, GuidanceCache& cache) {
  const size_t per = size_t(cfg_.in_channels) * cfg_.n_points;
  if (guidance.empty() || guidance.size() % per != 0)
    throw InputError("guidance", "got " + std::to_string(guidance.size()) + " values, expected a multiple of " +
                                     std::to_string(per) + " ([G, 6, N])");
  const int g = int(guidance.size() / per);
  const size_t n = cfg_.n_points, t = cfg_.tokens(), w = cfg_.width, l = cfg_.layers;
  cache.clouds_ = g;
  cache.layers_ = cfg_.layers;
  cache.n_points_ = cfg_.n_points;
  cache.width_ = cfg_.width;
  cache.point_tokens_.resize(g * n * w);
  cache.base_.resize(g * l * t * w);
  for (int c = 0; c < g; ++c) prepare_cloud(guidance.data() + c * per, cache, c);
}

void InpaintE::prepare_cloud(const float* guidance, GuidanceCache& cache, int cloud) {
  const int n = cfg_.n_points, t = cfg_.tokens(), w = cfg_.width;
  float* pt = cache.point_tokens_.data() + size_t(cloud) * n * w;
  // Rows 2.. of g = tok(guidance): input_proj then ln_pre, per token (BlendedPC transformer.py PointDiffusionTransformer._forward_with_cond).
  detail::point_tokens(w_.trunk.input_proj, guidance, n, pt);
  w_.trunk.ln_pre.forward(pt, n, pt);
  for (int l = 0; l < cfg_.layers; ++l) {
    const auto& b = w_.ctrl[l];
    float* base = cache.base_.data() + (size_t(cloud) * cfg_.layers + l) * t * w;
    b.ln1_guidance.forward(pt, n, s_.g_ln.data());
    b.c_q2.forward(s_.g_ln.data(), n, s_.gq.data());
    // C_l = zero_conv bias (per output token) + W[:, 2:] * c_q2(ln1_guidance(g[2:]))
    for (int o = 0; o < t; ++o) {
      float* r = base + size_t(o) * w;
      const float bo = b.zero_conv_bias[o];
      for (int c = 0; c < w; ++c) r[c] = bo;
    }
    nn::gemm(false, false, t, w, n, 1.f, b.zero_conv_weight + 2, t, s_.gq.data(), w, 1.f, base, w);
  }
}

void InpaintE::forward(std::span<const float> x, std::span<const int> t, std::span<const float> embeddings,
                       const GuidanceCache& cache, std::span<const int> cloud_of, std::span<float> out,
                       int out_channels) {
  if (cache.clouds_ == 0 || cache.n_points_ != cfg_.n_points || cache.width_ != cfg_.width ||
      cache.layers_ != cfg_.layers)
    throw InputError("guidance cache", "not prepared by this model");
  run(Mode::Cached, x, t, embeddings, {}, &cache, cloud_of, out, out_channels);
}

void InpaintE::forward(std::span<const float> x, std::span<const int> t, std::span<const float> embeddings,
                       std::span<const float> guidance, std::span<float> out, int out_channels) {
  const int batch = int(t.size());
  const size_t per = size_t(cfg_.in_channels) * cfg_.n_points;
  detail::check_size("guidance", guidance.size(), batch * per);
  reserve(batch);
  // Distinct clouds only: a CFG pair duplicates its guidance (GuidanceCache, model/inpaint_e.hpp).
  std::vector<const float*>& distinct = s_.distinct;
  distinct.clear();  // capacity kept from reserve()
  for (int b = 0; b < batch; ++b) {
    const float* gb = guidance.data() + b * per;
    int found = -1;
    for (size_t d = 0; d < distinct.size(); ++d)
      if (std::memcmp(distinct[d], gb, per * sizeof(float)) == 0) found = int(d);
    if (found < 0) {
      found = int(distinct.size());
      distinct.push_back(gb);
    }
    s_.cloud_of[b] = found;
  }
  GuidanceCache& c = s_.own_cache;
  const size_t n = cfg_.n_points, tk = cfg_.tokens(), w = cfg_.width, l = cfg_.layers;
  c.clouds_ = int(distinct.size());
  c.layers_ = cfg_.layers;
  c.n_points_ = cfg_.n_points;
  c.width_ = cfg_.width;
  c.point_tokens_.resize(distinct.size() * n * w);
  c.base_.resize(distinct.size() * l * tk * w);
  for (size_t d = 0; d < distinct.size(); ++d) prepare_cloud(distinct[d], c, int(d));
  run(Mode::Cached, x, t, embeddings, {}, &c, std::span<const int>(s_.cloud_of.data(), batch), out,
      out_channels);
}

void InpaintE::forward_uncached(std::span<const float> x, std::span<const int> t,
                                std::span<const float> embeddings, std::span<const float> guidance,
                                std::span<float> out, int out_channels) {
  detail::check_size("guidance", guidance.size(), t.size() * cfg_.in_channels * cfg_.n_points);
  run(Mode::Uncached, x, t, embeddings, guidance, nullptr, {}, out, out_channels);
}

void InpaintE::forward_plain(std::span<const float> x, std::span<const int> t,
                             std::span<const float> embeddings, std::span<float> out, int out_channels) {
  if (!cfg_.plain_blocks)
    throw InputError("inpaint-e weights", "no backbone.resblocks: the plain Point-E forward is unavailable");
  run(Mode::Plain, x, t, embeddings, {}, nullptr, {}, out, out_channels);
}

void InpaintE::run(Mode mode, std::span<const float> x, std::span<const int> t,
                   std::span<const float> embeddings, std::span<const float> guidance,
                   const GuidanceCache* cache, std::span<const int> cloud_of, std::span<float> out,
                   int out_channels) {
  const int batch = int(t.size());
  const int n = cfg_.n_points, tk = cfg_.tokens(), w = cfg_.width, d = cfg_.clip_dim;
  const size_t per_in = size_t(cfg_.in_channels) * n;
  if (batch <= 0) throw InputError("t", "empty batch");
  if (out_channels < 1 || out_channels > cfg_.out_channels)
    throw InputError("out_channels", std::to_string(out_channels) + ", expected 1.." +
                                         std::to_string(cfg_.out_channels));
  detail::check_size("x", x.size(), batch * per_in);
  detail::check_size("embeddings", embeddings.size(), size_t(batch) * d);
  detail::check_size("out", out.size(), size_t(batch) * out_channels * n);
  std::vector<int>& cloud = s_.cloud_of;
  reserve(batch);
  if (mode == Mode::Cached) {
    for (int b = 0; b < batch; ++b) {
      int c = !cloud_of.empty() ? cloud_of[b] : (cache->clouds_ == batch ? b : 0);
      if (cloud_of.empty() && cache->clouds_ != batch && cache->clouds_ != 1)
        throw InputError("guidance cache", std::to_string(cache->clouds_) + " clouds for a batch of " +
                                               std::to_string(batch) + ": give cloud_of");
      if (!cloud_of.empty() && cloud_of.size() != size_t(batch))
        throw InputError("cloud_of", "one index per batch item expected");
      if (c < 0 || c >= cache->clouds_) throw InputError("cloud_of", "index out of range");
      cloud[b] = c;
    }
  }

  // Tokens: [clip_embed(emb * sqrt(D)), time_embed(temb(t)), input_proj(x^T)] then ln_pre.
  const float emb_scale = std::sqrt(float(d));  // "unit variance", CLIPImagePointDiffusionTransformer
  float* h = s_.h.data();
  for (int b = 0; b < batch; ++b) {
    float* hb = h + size_t(b) * tk * w;
    float* e = s_.small.data();
    for (int i = 0; i < d; ++i) e[i] = embeddings[size_t(b) * d + i] * emb_scale;
    w_.clip_embed.forward(e, 1, hb);
    detail::time_token(w_.trunk, t[b], w, hb + w, s_.small.data());
    if (debug_) {
      debug_("clip_embed", b, hb, 1, w);
      debug_("t_embed", b, hb + w, 1, w);
    }
    detail::point_tokens(w_.trunk.input_proj, x.data() + b * per_in, n, hb + 2 * w);
    w_.trunk.ln_pre.forward(hb, tk, hb);
    std::memcpy(s_.cond.data() + size_t(b) * 2 * w, hb, sizeof(float) * 2 * w);
    if (debug_) debug_("x_tokens", b, hb, tk, w);
  }
  if (mode == Mode::Uncached) {
    s_.g.resize(size_t(s_.batch) * tk * w);  // reference path: grows once
    for (int b = 0; b < batch; ++b) {
      float* gb = s_.g.data() + size_t(b) * tk * w;
      std::memcpy(gb, s_.cond.data() + size_t(b) * 2 * w, sizeof(float) * 2 * w);
      detail::point_tokens(w_.trunk.input_proj, guidance.data() + b * per_in, n, gb + 2 * w);
      w_.trunk.ln_pre.forward(gb + 2 * w, n, gb + 2 * w);
    }
  }
  if (debug_ && mode != Mode::Plain)
    for (int b = 0; b < batch; ++b) {
      if (mode == Mode::Uncached) {
        debug_("guidance_tokens", b, s_.g.data() + size_t(b) * tk * w, tk, w);
      } else {
        std::memcpy(s_.g_ln.data(), s_.cond.data() + size_t(b) * 2 * w, sizeof(float) * 2 * w);
        std::memcpy(s_.g_ln.data() + 2 * w, cache->point_tokens_.data() + size_t(cloud[b]) * n * w,
                    sizeof(float) * n * w);
        debug_("guidance_tokens", b, s_.g_ln.data(), tk, w);
      }
    }

  const int rows = batch * tk;
  nn::BlockScratch& s = s_.block;
  for (int l = 0; l < cfg_.layers; ++l) {
    if (mode == Mode::Plain) {
      detail::plain_block(w_.plain[l], block_cfg_, h, batch, tk, s);
      if (debug_)
        for (int b = 0; b < batch; ++b)
          debug_("after_block_" + std::to_string(l), b, h + size_t(b) * tk * w, tk, w);
      continue;
    }
    const CrossEntityBlockWeights& cb = w_.ctrl[l];
    cb.ln_1.forward(h, rows, s.x_ln.data());
    // qkv = [c_q1(a) + ZC(c_q2(ln1_guidance(g))) | c_kv(a)], BlendedPC MultiheadCrossEntityAttention
    cb.c_q1.forward(s.x_ln.data(), rows, s.qkv.data(), false, 0, 3 * w);
    cb.c_kv.forward(s.x_ln.data(), rows, s.qkv.data() + w, false, 0, 3 * w);
    for (int b = 0; b < batch; ++b) {
      float* qb = s.qkv.data() + size_t(b) * tk * 3 * w;
      if (mode == Mode::Uncached) {
        const float* gb = s_.g.data() + size_t(b) * tk * w;
        cb.ln1_guidance.forward(gb, tk, s_.g_ln.data());
        cb.c_q2.forward(s_.g_ln.data(), tk, s_.gq.data());
        for (int o = 0; o < tk; ++o) {
          float* r = qb + size_t(o) * 3 * w;
          const float bo = cb.zero_conv_bias[o];
          for (int c = 0; c < w; ++c) r[c] += bo;
        }
        nn::gemm(false, false, tk, w, tk, 1.f, cb.zero_conv_weight, tk, s_.gq.data(), w, 1.f, qb, 3 * w);
      } else {
        const float* base = cache->base_.data() + (size_t(cloud[b]) * cfg_.layers + l) * tk * w;
        for (int o = 0; o < tk; ++o) {
          float* r = qb + size_t(o) * 3 * w;
          const float* br = base + size_t(o) * w;
          for (int c = 0; c < w; ++c) r[c] += br[c];
        }
        // Rank-2 update for the text and time rows of g (they are h's rows 0, 1 after ln_pre).
        cb.ln1_guidance.forward(s_.cond.data() + size_t(b) * 2 * w, 2, s_.g_ln.data());
        cb.c_q2.forward(s_.g_ln.data(), 2, s_.q01.data());
        nn::gemm(false, false, tk, w, 2, 1.f, cb.zero_conv_weight, tk, s_.q01.data(), w, 1.f, qb, 3 * w);
      }
      nn::attention(block_cfg_.attention(), qb, tk, s.attn.data() + size_t(b) * tk * w, s.att);
    }
    cb.c_proj.forward(s.attn.data(), rows, h, /*accumulate=*/true);
    nn::mlp_residual(cb.ln_2, cb.mlp_c_fc, cb.mlp_c_proj, block_cfg_, h, rows, s);
    if (debug_)
      for (int b = 0; b < batch; ++b)
        debug_("after_ctrl_block_" + std::to_string(l), b, h + size_t(b) * tk * w, tk, w);
  }

  // ln_post, drop the text and time tokens, output_proj, channel-first.
  w_.trunk.ln_post.forward(h, rows, s.x_ln.data());
  for (int b = 0; b < batch; ++b) {
    const float* hb = s.x_ln.data() + size_t(b) * tk * w;
    if (debug_) debug_("ln_post", b, hb, tk, w);
    detail::output_channels(w_.trunk.output_proj, hb + 2 * w, n, out_channels,
                            out.data() + size_t(b) * out_channels * n);
  }
}

double InpaintE::forward_flops(int batch, bool cached) const {
  const double t = cfg_.tokens(), w = cfg_.width, n = cfg_.n_points;
  double layer = 2 * t * w * 3 * w   // c_q1 + c_kv
                 + 4 * t * t * w     // scores and weighted values, all heads
                 + 2 * t * w * w     // c_proj
                 + 16 * t * w * w;   // mlp
  if (cached)
    layer += 2 * 2 * w * w + 2 * 2 * t * w;  // c_q2 of rows 0, 1 and the rank-2 zero_conv term
  else
    layer += 2 * t * w * w + 2 * t * t * w;  // c_q2 and zero_conv over all tokens
  double trunk = 2 * (w * 4 * w * 2) + 2 * w * cfg_.clip_dim + 2 * n * w * 6 + 2 * n * w * 12;
  return batch * (cfg_.layers * layer + trunk);
}

}  // namespace bpc::model
