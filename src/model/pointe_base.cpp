#include "blendedpc/model/pointe_base.hpp"

#include "blendedpc/core/error.hpp"
#include "blendedpc/model/tensor_source.hpp"
#include "trunk.hpp"

namespace bpc::model {

namespace detail {

// The upstream state_dict order of CLIPImagePointDiffusionTransformer.
InpaintEWeights load_pointe_base_weights(TensorSource& src, const InpaintEConfig& cfg) {
  const int w = cfg.width;
  InpaintEWeights iw;
  iw.trunk = load_trunk(src, w);
  for (int i = 0; i < cfg.layers; ++i)
    iw.plain.push_back(load_plain_block(src, "backbone.resblocks." + std::to_string(i), w));
  iw.trunk.ln_post = src.layer_norm("ln_post", w);
  iw.trunk.input_proj = src.linear("input_proj", cfg.in_channels, w);
  iw.trunk.output_proj = src.linear("output_proj", w, cfg.out_channels);
  iw.clip_embed = src.linear("clip_embed", cfg.clip_dim, w);
  return iw;
}

}  // namespace detail

InpaintE load_pointe_base(const std::filesystem::path& path, const LoadOptions& options) {
  auto f = weights::SafeTensorsFile::open(path);
  const std::string where = path.string();
  if (options.check_kind && f->kind() != "pointe-base")
    throw InputError(where, "metadata kind is '" + f->kind() + "', expected 'pointe-base' (Point-E base40M-textvec)");
  if (f->has("backbone.ctrl_resblocks.0.ln_1.weight"))
    throw InputError(where, "has BlendedPC control blocks: an Inpaint-E file, not the plain Point-E base");
  InpaintEConfig cfg;
  cfg.width = detail::tensor_dim(*f, "ln_pre.weight", 1, 0);
  cfg.layers = nn::count_blocks(*f, "backbone.resblocks");
  if (cfg.layers == 0) throw InputError(where, "missing tensor 'backbone.resblocks.0.ln_1.weight'");
  cfg.clip_dim = detail::tensor_dim(*f, "clip_embed.weight", 2, 1);
  cfg.in_channels = detail::tensor_dim(*f, "input_proj.weight", 2, 1);
  cfg.out_channels = detail::tensor_dim(*f, "output_proj.weight", 2, 0);
  cfg.heads = detail::resolve_heads(*f, options.heads, cfg.width);
  cfg.plain_blocks = true;
  cfg.n_points = options.n_points;
  if (cfg.n_points <= 0) {
    const auto& c = f->config();
    if (!c.contains("n_points") || !c["n_points"].is_number_integer() || c["n_points"].get<int>() <= 0)
      throw InputError(where, "the number of points is unknown: no positive config \"n_points\" in its metadata");
    cfg.n_points = c["n_points"].get<int>();
  }
  detail::check_config_value(*f, "width", cfg.width);
  detail::check_config_value(*f, "layers", cfg.layers);
  detail::FileSource src(f);
  InpaintEWeights iw = detail::load_pointe_base_weights(src, cfg);
  f->require_all_used();
  return InpaintE(cfg, std::move(iw), f, options.max_batch);
}

}  // namespace bpc::model
