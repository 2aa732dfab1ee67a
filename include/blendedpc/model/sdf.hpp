#pragma once
// Point-E's point cloud -> signed distance model (point_e/models/sdf.py
// CrossAttentionPointCloudSDFModel, config "sdf"; its decoder is
// point_e/models/perceiver.py SimplePerceiver).
//
//   cloud   [3, N]  xyz channel-first in the Point-E frame (no normalisation, no colours)
//   latents [N, W]  encoder_input_proj(cloud^T), then plain Point-E blocks, no final LN
//   queries [3, M]  xyz channel-first
//   sdf     [M]     per query q: t = decoder_input_proj(q); per decoder block
//                     t += c_proj(xattn(c_q(ln_1(t)), c_kv(ln_2(latents))))
//                     t += mlp(ln_3(t))
//                   then output_proj(ln_post(t))
//
// ln_2 and c_kv act on the unchanged latents in every block, so encode() keeps
// each decoder block's keys/values [N, 2W]: a query batch then costs only the
// query-side work. Queries never attend to each other: any batching of the
// queries gives the same values.
#include <cstdint>
#include <filesystem>
#include <functional>
#include <span>
#include <string>
#include <vector>

#include "blendedpc/model/common.hpp"

namespace bpc::model {

struct SdfConfig {
  int width = 0;           // encoder_input_proj.weight [W, 3]
  int encoder_layers = 0;  // count of encoder.resblocks.{i}
  int encoder_heads = 0;   // config "encoder_heads"
  int decoder_layers = 0;  // count of decoder.resblocks.{i}
  int decoder_heads = 0;   // config "decoder_heads"
  int n_ctx = 4096;        // config "n_ctx": the cloud size the model was trained on
  int mlp_width() const { return 4 * width; }
};

struct SdfLoadOptions {
  bool check_kind = true;  // require metadata kind "pointe-sdf" (the fixtures carry none)
  int encoder_heads = 0;   // > 0: wins over the file's config
  int decoder_heads = 0;
  int n_ctx = 0;
};

// decoder.resblocks.{i}: ResidualCrossAttentionBlock.
struct SdfDecoderBlockWeights {
  nn::LayerNorm ln_1, ln_2, ln_3;  // queries, latents, before the MLP
  nn::Linear c_q;                  // attn.c_q [W, W]
  nn::Linear c_kv;                 // attn.c_kv [2W, W]
  nn::Linear c_proj;               // attn.c_proj [W, W]
  nn::Linear mlp_fc, mlp_proj;     // [4W, W], [W, 4W]
};

struct SdfWeights {
  nn::Linear encoder_input_proj;            // [W, 3]
  std::vector<nn::BlockWeights> encoder;    // encoder.resblocks
  nn::Linear decoder_input_proj;            // [W, 3]
  std::vector<SdfDecoderBlockWeights> decoder;
  nn::LayerNorm ln_post;                    // [W]
  nn::Linear output_proj;                   // [1, W]
};

// One encoded cloud.
struct SdfEncoded {
  int n = 0;                  // points
  std::vector<float> latents; // [N, W]
  std::vector<float> kv;      // [decoder_layers, N, 2W]: c_kv(ln_2(latents)) per block
};

class SdfModel {
 public:
  // Loads a "pointe-sdf" file: every tensor checked by name and shape, no other tensor allowed.
  static SdfModel load(const std::filesystem::path& path, const SdfLoadOptions& options = {});
  SdfModel(SdfConfig config, SdfWeights weights, WeightStorage storage);

  const SdfConfig& config() const { return cfg_; }
  // Names as in the fixtures' debug tensors: "enc.input_proj", "enc.after_block_<i>",
  // "dec.input_proj", "dec.after_block_<i>", "dec.ln_post" (item is always 0).
  void set_debug_hook(DebugHook hook) { debug_ = std::move(hook); }

  // cloud [3, N] channel-first, N >= 1.
  SdfEncoded encode(std::span<const float> cloud);
  void encode(std::span<const float> cloud, SdfEncoded& out);
  // sdf[M] at queries [3, M] channel-first (any M >= 1; allocates only when M
  // exceeds the largest batch seen so far).
  void predict(const SdfEncoded& enc, std::span<const float> queries, std::span<float> sdf);

  // FLOPs of predict() for m queries against n latents (a multiply-add = 2).
  double predict_flops(int m, int n) const;

 private:
  void reserve(int rows);

  SdfConfig cfg_;
  SdfWeights w_;
  WeightStorage storage_;
  nn::BlockConfig enc_cfg_, dec_cfg_;
  struct Scratch {
    int rows = 0;
    std::vector<float> h;       // [rows, W]
    nn::BlockScratch block;     // x_ln, qkv (queries use its first W columns), attn, mlp
    std::vector<float> out;     // [rows]
  } s_;
  DebugHook debug_;
};

namespace detail {
class TensorSource;
// The upstream state_dict order of CrossAttentionPointCloudSDFModel.
SdfWeights load_sdf_weights(TensorSource& src, const SdfConfig& cfg);
}  // namespace detail

}  // namespace bpc::model
