#include "blendedpc/model/sdf.hpp"

#include <cmath>
#include <cstring>

#include "blendedpc/core/error.hpp"
#include "blendedpc/weights/safetensors.hpp"
#include "blendedpc/model/tensor_source.hpp"
#include "trunk.hpp"

namespace bpc::model {

namespace detail {

SdfWeights load_sdf_weights(TensorSource& src, const SdfConfig& cfg) {
  const int w = cfg.width;
  SdfWeights sw;
  sw.encoder_input_proj = src.linear("encoder_input_proj", 3, w);
  for (int i = 0; i < cfg.encoder_layers; ++i)
    sw.encoder.push_back(load_plain_block(src, "encoder.resblocks." + std::to_string(i), w));
  sw.decoder_input_proj = src.linear("decoder_input_proj", 3, w);
  for (int i = 0; i < cfg.decoder_layers; ++i) {
    const std::string p = "decoder.resblocks." + std::to_string(i);
    SdfDecoderBlockWeights b;
    b.c_q = src.linear(p + ".attn.c_q", w, w);
    b.c_kv = src.linear(p + ".attn.c_kv", w, 2 * w);
    b.c_proj = src.linear(p + ".attn.c_proj", w, w);
    b.ln_1 = src.layer_norm(p + ".ln_1", w);
    b.ln_2 = src.layer_norm(p + ".ln_2", w);
    b.mlp_fc = src.linear(p + ".mlp.c_fc", w, 4 * w);
    b.mlp_proj = src.linear(p + ".mlp.c_proj", 4 * w, w);
    b.ln_3 = src.layer_norm(p + ".ln_3", w);
    sw.decoder.push_back(b);
  }
  sw.ln_post = src.layer_norm("ln_post", w);
  sw.output_proj = src.linear("output_proj", w, 1);
  return sw;
}

}  // namespace detail

SdfModel SdfModel::load(const std::filesystem::path& path, const SdfLoadOptions& options) {
  auto f = weights::SafeTensorsFile::open(path);
  const std::string where = path.string();
  if (options.check_kind && f->kind() != "pointe-sdf")
    throw InputError(where, "metadata kind is '" + f->kind() + "', expected 'pointe-sdf' (a Point-E sdf model)");
  SdfConfig cfg;
  cfg.width = detail::tensor_dim(*f, "encoder_input_proj.weight", 2, 0);
  if (detail::tensor_dim(*f, "encoder_input_proj.weight", 2, 1) != 3)
    throw InputError(where, "tensor 'encoder_input_proj.weight' has shape " +
                                weights::shape_str(f->info("encoder_input_proj.weight").shape) + ", expected [W, 3]");
  cfg.encoder_layers = nn::count_blocks(*f, "encoder.resblocks");
  cfg.decoder_layers = nn::count_blocks(*f, "decoder.resblocks");
  if (cfg.encoder_layers == 0) throw InputError(where, "missing tensor 'encoder.resblocks.0.ln_1.weight'");
  if (cfg.decoder_layers == 0) throw InputError(where, "missing tensor 'decoder.resblocks.0.ln_1.weight'");
  const auto& c = f->config();
  auto heads = [&](const char* key, int option) {
    int h = option;
    if (h <= 0) {
      if (!c.contains(key) || !c[key].is_number_integer())
        throw InputError(where, std::string("the number of heads is unknown: the file has no config \"") + key +
                                    "\" in its metadata and none was given");
      h = c[key].get<int>();
    }
    if (h <= 0 || cfg.width % h != 0)
      throw InputError(where, std::string("config \"") + key + "\" = " + std::to_string(h) +
                                  " does not divide the width " + std::to_string(cfg.width));
    return h;
  };
  cfg.encoder_heads = heads("encoder_heads", options.encoder_heads);
  cfg.decoder_heads = heads("decoder_heads", options.decoder_heads);
  if (options.n_ctx > 0) {
    cfg.n_ctx = options.n_ctx;
  } else if (c.contains("n_ctx")) {
    if (!c["n_ctx"].is_number_integer() || c["n_ctx"].get<int>() <= 0)
      throw InputError(where, "config \"n_ctx\" = " + c["n_ctx"].dump() + ", expected a positive integer");
    cfg.n_ctx = c["n_ctx"].get<int>();
  }
  detail::check_config_value(*f, "width", cfg.width);
  detail::check_config_value(*f, "encoder_layers", cfg.encoder_layers);
  detail::check_config_value(*f, "decoder_layers", cfg.decoder_layers);
  detail::FileSource src(f);
  SdfWeights w = detail::load_sdf_weights(src, cfg);
  f->require_all_used();
  return SdfModel(cfg, std::move(w), f);
}

SdfModel::SdfModel(SdfConfig config, SdfWeights weights, WeightStorage storage)
    : cfg_(config), w_(std::move(weights)), storage_(std::move(storage)) {
  enc_cfg_.width = dec_cfg_.width = cfg_.width;
  enc_cfg_.mlp_width = dec_cfg_.mlp_width = cfg_.mlp_width();
  enc_cfg_.heads = cfg_.encoder_heads;
  dec_cfg_.heads = cfg_.decoder_heads;
  enc_cfg_.layout = nn::QkvLayout::PerHeadFused;
  dec_cfg_.layout = nn::QkvLayout::CrossKvPerHead;
  enc_cfg_.act = dec_cfg_.act = nn::Activation::GeluErf;
}

void SdfModel::reserve(int rows) {
  if (rows <= s_.rows) return;
  s_.rows = rows;
  s_.h.resize(size_t(rows) * cfg_.width);
  s_.out.resize(rows);
  s_.block.reserve(enc_cfg_, rows);
}

SdfEncoded SdfModel::encode(std::span<const float> cloud) {
  SdfEncoded e;
  encode(cloud, e);
  return e;
}

void SdfModel::encode(std::span<const float> cloud, SdfEncoded& e) {
  if (cloud.empty() || cloud.size() % 3 != 0)
    throw InputError("cloud", "got " + std::to_string(cloud.size()) + " values, expected [3, N] with N >= 1");
  const int n = int(cloud.size() / 3), w = cfg_.width;
  reserve(n);
  e.n = n;
  e.latents.resize(size_t(n) * w);
  float* h = e.latents.data();
  detail::point_tokens(w_.encoder_input_proj, cloud.data(), n, h);
  if (debug_) debug_("enc.input_proj", 0, h, n, w);
  for (int l = 0; l < cfg_.encoder_layers; ++l) {
    detail::plain_block(w_.encoder[l], enc_cfg_, h, 1, n, s_.block);
    if (debug_) debug_("enc.after_block_" + std::to_string(l), 0, h, n, w);
  }
  e.kv.resize(size_t(cfg_.decoder_layers) * n * 2 * w);
  for (int l = 0; l < cfg_.decoder_layers; ++l) {
    const auto& b = w_.decoder[l];
    b.ln_2.forward(h, n, s_.block.x_ln.data());
    b.c_kv.forward(s_.block.x_ln.data(), n, e.kv.data() + size_t(l) * n * 2 * w);
  }
}

void SdfModel::predict(const SdfEncoded& e, std::span<const float> queries, std::span<float> sdf) {
  if (queries.empty() || queries.size() % 3 != 0)
    throw InputError("queries", "got " + std::to_string(queries.size()) + " values, expected [3, M] with M >= 1");
  const int m = int(queries.size() / 3), w = cfg_.width, n = e.n;
  detail::check_size("sdf", sdf.size(), size_t(m));
  if (n <= 0 || e.kv.size() != size_t(cfg_.decoder_layers) * n * 2 * w)
    throw InputError("encoded cloud", "not encoded by this model");
  reserve(m);
  float* h = s_.h.data();
  auto& s = s_.block;
  detail::point_tokens(w_.decoder_input_proj, queries.data(), m, h);
  if (debug_) debug_("dec.input_proj", 0, h, m, w);
  const nn::AttentionSpec spec = dec_cfg_.attention();
  for (int l = 0; l < cfg_.decoder_layers; ++l) {
    const auto& b = w_.decoder[l];
    b.ln_1.forward(h, m, s.x_ln.data());
    b.c_q.forward(s.x_ln.data(), m, s.qkv.data());
    nn::cross_attention(spec, s.qkv.data(), m, w, e.kv.data() + size_t(l) * n * 2 * w, n, 2 * w, s.attn.data(),
                        s.att);
    if (debug_ && l == 0) {
      // c_proj output before the residual add (the fixtures' dec.block0.attn)
      std::vector<float> a(size_t(m) * w);
      b.c_proj.forward(s.attn.data(), m, a.data());
      debug_("dec.block0.attn", 0, a.data(), m, w);
    }
    b.c_proj.forward(s.attn.data(), m, h, /*accumulate=*/true);
    nn::mlp_residual(b.ln_3, b.mlp_fc, b.mlp_proj, dec_cfg_, h, m, s);
    if (debug_) debug_("dec.after_block_" + std::to_string(l), 0, h, m, w);
  }
  w_.ln_post.forward(h, m, s.x_ln.data());
  if (debug_) debug_("dec.ln_post", 0, s.x_ln.data(), m, w);
  detail::output_channels(w_.output_proj, s.x_ln.data(), m, 1, sdf.data());
}

double SdfModel::predict_flops(int m, int n) const {
  const double w = cfg_.width, M = m, N = n;
  // per block: c_q, c_proj (2 M W^2 each), scores + values (4 M N W), MLP (16 M W^2)
  return cfg_.decoder_layers * (20 * M * w * w + 4 * M * N * w) + 2 * M * 3 * w + 2 * M * w;
}

}  // namespace bpc::model
