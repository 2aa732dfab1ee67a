#include "blendedpc/synth/random_weights.hpp"

#include <cmath>

#include "blendedpc/core/random.hpp"
#include "blendedpc/model/pointe_base.hpp"
#include "random_source.hpp"

namespace bpc::synth {

using namespace bpc::model;

namespace {
bool ends_with(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}
}  // namespace

bool RandomSource::has(const std::string& name) const {
  for (auto& p : absent_)
    if (name.rfind(p, 0) == 0) return false;
  return true;
}

const float* RandomSource::get(const std::string& name, const weights::Shape& shape) {
  Entry e{name, shape, std::vector<float>(size_t(weights::shape_numel(shape)))};
  auto& v = e.data;
  if (name == "channel_scales" || name == "channel_biases") {
    // The upstream buffers (point_e/models/configs.py "upsample"): scaled space.
    const bool scales = name == "channel_scales";
    for (size_t i = 0; i < v.size(); ++i)
      v[i] = scales ? (i < 3 ? 2.f : 0.007843137255f) : (i < 3 ? 0.f : -1.f);
  } else {
    float mean = 0.f, sd = 0.02f;
    if (shape.size() >= 2) {
      sd = ends_with(name, "zero_conv.weight") ? 0.1f / std::sqrt(float(shape[1]))
                                               : 1.f / std::sqrt(float(shape[1]));
    } else if (ends_with(name, ".weight")) {  // a LayerNorm scale
      mean = 1.f;
      sd = 0.05f;
    }
    fill_uniform(v.data(), v.size(), name, seed_, mean, sd);
  }
  entries_.push_back(std::move(e));
  return entries_.back().data.data();
}

InpaintEConfig inpaint_e_config(int width, int layers, int heads, int n_points, bool plain_blocks) {
  InpaintEConfig c;
  c.width = width;
  c.layers = layers;
  c.heads = heads;
  c.n_points = n_points;
  c.plain_blocks = plain_blocks;
  return c;
}

UpsamplerConfig upsampler_config(int width, int layers, int heads, int n_points, int cond_points) {
  UpsamplerConfig c;
  c.width = width;
  c.layers = layers;
  c.heads = heads;
  c.n_points = n_points;
  c.cond_points = cond_points;
  return c;
}

namespace {
void to_writer(const RandomSource& src, weights::SafeTensorsWriter& wr) {
  for (auto& e : src.entries()) wr.add_f32(e.name, e.shape, e.data.data());
}
}  // namespace

weights::SafeTensorsWriter tiny_inpaint_e_weights(const InpaintEConfig& cfg, uint64_t seed) {
  RandomSource src(seed);
  model::detail::load_inpaint_e_weights(src, cfg);
  weights::SafeTensorsWriter wr;
  to_writer(src, wr);
  wr.set_model("inpaint-e", {{"width", cfg.width},
                             {"layers", cfg.layers},
                             {"heads", cfg.heads},
                             {"n_points", cfg.n_points},
                             {"clip_dim", cfg.clip_dim}});
  return wr;
}

weights::SafeTensorsWriter tiny_upsampler_weights(const UpsamplerConfig& cfg, uint64_t seed) {
  RandomSource src(seed);
  model::detail::load_upsampler_weights(src, cfg);
  weights::SafeTensorsWriter wr;
  to_writer(src, wr);
  wr.set_model("upsampler", {{"width", cfg.width},
                             {"layers", cfg.layers},
                             {"heads", cfg.heads},
                             {"n_points", cfg.n_points},
                             {"cond_points", cfg.cond_points},
                             {"grid_tokens", cfg.grid_tokens}});
  return wr;
}

InpaintE random_inpaint_e(const InpaintEConfig& cfg, uint64_t seed, int max_batch) {
  auto src = std::make_shared<RandomSource>(seed);
  InpaintEWeights w = model::detail::load_inpaint_e_weights(*src, cfg);
  return InpaintE(cfg, std::move(w), src, max_batch);
}

Upsampler random_upsampler(const UpsamplerConfig& cfg, uint64_t seed, int max_batch) {
  auto src = std::make_shared<RandomSource>(seed);
  UpsamplerWeights w = model::detail::load_upsampler_weights(*src, cfg);
  return Upsampler(cfg, std::move(w), src, max_batch);
}

weights::SafeTensorsWriter tiny_pointe_base_weights(const InpaintEConfig& cfg, uint64_t seed) {
  RandomSource src(seed);
  model::detail::load_pointe_base_weights(src, cfg);
  weights::SafeTensorsWriter wr;
  for (auto& e : src.entries()) wr.add_f32(e.name, e.shape, e.data.data());
  wr.set_model("pointe-base", {{"width", cfg.width},
                               {"layers", cfg.layers},
                               {"heads", cfg.heads},
                               {"n_points", cfg.n_points},
                               {"clip_dim", cfg.clip_dim},
                               {"model", "base40M-textvec"}});
  return wr;
}

SdfConfig sdf_config(int width, int encoder_layers, int encoder_heads, int decoder_layers, int decoder_heads,
                     int n_ctx) {
  SdfConfig c;
  c.width = width;
  c.encoder_layers = encoder_layers;
  c.encoder_heads = encoder_heads;
  c.decoder_layers = decoder_layers;
  c.decoder_heads = decoder_heads;
  c.n_ctx = n_ctx;
  return c;
}

SdfConfig real_sdf_config() { return sdf_config(256, 8, 4, 4, 4, 4096); }

weights::SafeTensorsWriter tiny_sdf_weights(const SdfConfig& cfg, uint64_t seed) {
  RandomSource src(seed);
  model::detail::load_sdf_weights(src, cfg);
  weights::SafeTensorsWriter wr;
  for (auto& e : src.entries()) wr.add_f32(e.name, e.shape, e.data.data());
  wr.set_model("pointe-sdf", {{"width", cfg.width},
                              {"encoder_layers", cfg.encoder_layers},
                              {"encoder_heads", cfg.encoder_heads},
                              {"decoder_layers", cfg.decoder_layers},
                              {"decoder_heads", cfg.decoder_heads},
                              {"n_ctx", cfg.n_ctx}});
  return wr;
}

SdfModel random_sdf(const SdfConfig& cfg, uint64_t seed) {
  auto src = std::make_shared<RandomSource>(seed);
  SdfWeights w = model::detail::load_sdf_weights(*src, cfg);
  return SdfModel(cfg, std::move(w), src);
}

}  // namespace bpc::synth
