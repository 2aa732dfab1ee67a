#pragma once
// The networks as the sampler sees them (diffusion::EpsModel):
//  * InpaintEEps: Inpaint-E with one prepared guidance cloud and one text
//    vector; with CFG it runs the pair [x, x] with embeddings [text, 0] and the
//    guidance in both halves (BlendedPC sample_batch_progressive: CFG is over
//    the text only, never over the guidance shape).
//  * UpsamplerEps: the Point-E upsampler conditioned on the base output
//    (unscaled), zero image grid, no text, no CFG.
// Buffers are allocated at construction; predict_eps allocates nothing.
#include <span>
#include <vector>

#include "blendedpc/diffusion/sampler.hpp"
#include "blendedpc/model/inpaint_e.hpp"
#include "blendedpc/model/upsampler.hpp"

namespace bpc::edit {

class InpaintEEps : public diffusion::EpsModel {
 public:
  // guidance [6, N] unscaled encode() layout; text [clip_dim] normalised.
  InpaintEEps(model::InpaintE& model, std::span<const float> guidance, std::span<const float> text,
              bool classifier_free_guidance);
  int num_points() const override { return n_; }
  void predict_eps(const float* x_in, int64_t t, float* eps_cond, float* eps_uncond) override;
  // Swaps in another text vector (same guidance cache).
  void set_text(std::span<const float> text);

 private:
  model::InpaintE& model_;
  model::GuidanceCache cache_;
  int n_;
  bool cfg_;
  std::vector<float> x2_, emb_, out_;
  std::vector<int> t2_, cloud_of_;
};

class UpsamplerEps : public diffusion::EpsModel {
 public:
  // low_res [6, M] unscaled (the base stage output).
  UpsamplerEps(model::Upsampler& model, std::span<const float> low_res);
  int num_points() const override { return n_; }
  void predict_eps(const float* x_in, int64_t t, float* eps_cond, float* eps_uncond) override;

 private:
  model::Upsampler& model_;
  std::vector<float> low_res_;
  int n_;
  std::vector<int> t1_;
};

// Point-E scaled space <-> raw (unscaled) values, channel-first [6, N]:
// xyz * 2, RGB * 2/255 - 1 (point_e/diffusion/gaussian_diffusion.py scale_channels).
void unscale_channels(std::span<float> x, int n);
void scale_channels(std::span<float> x, int n);

}  // namespace bpc::edit
