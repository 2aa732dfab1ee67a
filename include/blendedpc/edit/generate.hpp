#pragma once
// Plain Point-E text -> point cloud (`blendedpc generate`), as upstream's
// point_e/examples/text2pointcloud.ipynb sets up PointCloudSampler:
// base40M-textvec (cosine schedule, CFG scale 3 over [text, zero vector],
// churn 3, sigma_max 120) then the upsampler (linear schedule, no text, no
// CFG, churn 0, sigma_max 160) conditioned on the unscaled base output. Each
// stage's result is unscale(the last predictor x0); the output is
// [base | upsampled new points].
#include <filesystem>
#include <functional>
#include <span>
#include <string>
#include <vector>

#include "blendedpc/core/progress.hpp"
#include "blendedpc/diffusion/sampler.hpp"
#include "blendedpc/model/inpaint_e.hpp"
#include "blendedpc/model/upsampler.hpp"

namespace bpc::edit {

// The plain base as the sampler's model: with CFG the pair [x, x] with
// embeddings [text, 0] (point_e/diffusion/sampler.py doubles every kwarg with
// zeros_like), else [x] with [text].
class PlainPointEEps : public diffusion::EpsModel {
 public:
  PlainPointEEps(model::InpaintE& model, std::span<const float> text);
  int num_points() const override { return n_; }
  void predict_eps(const float* x_in, int64_t t, float* eps_cond, float* eps_uncond) override;

 private:
  model::InpaintE& model_;
  int n_;
  std::vector<float> x2_, emb_, out_;
  std::vector<int> t2_;
};

struct TextToCloudOptions {
  double guidance_scale = 3;
  int steps = 64;
  int upsample_steps = 64;
  std::string run = "generate";  // NoiseRole::run of every draw
  // Optional recorded sigma ladders (steps + 1, last 0) for a bit-exact replay.
  std::vector<float> base_sigmas, upsampler_sigmas;
};

struct TextToCloud {
  std::vector<float> base;     // [6, N] unscaled (xyz, RGB 0..255)
  std::vector<float> samples;  // [6, N + M] unscaled: base, then the upsampler's new points
  int64_t base_calls = 0, upsampler_calls = 0;
  double seconds_base = 0, seconds_upsample = 0;
};

// up null: base stage only (samples = base). text: the L2-normalised CLIP vector.
TextToCloud sample_text_to_cloud(model::InpaintE& base, model::Upsampler* up, std::span<const float> text,
                                 diffusion::NoiseSource& noise, const TextToCloudOptions& options,
                                 const ProgressCallback& progress = {},
                                 const diffusion::DenoiseObserver& on_base_denoise = {});

struct GenerateOptions {
  std::string prompt;
  std::filesystem::path out_dir;     // "" = ./blendedpc-out/generate-<prompt-slug>
  std::filesystem::path models_dir;
  std::filesystem::path base_model;  // "" = <models>/pointe-base40m-textvec.safetensors
  uint64_t seed = 0;
  TextToCloudOptions sampling;
  bool upsample = true;
  bool render = false;
  bool mesh = false;   // also mesh.ply (Point-E's SDF model, <models>/sdf.safetensors)
  int mesh_grid = 128;
};

struct GenerateSummary {
  std::filesystem::path out_dir;
  std::vector<std::string> files;
  int points = 0;
  double seconds_total = 0;
};

// Writes output.ply (all points, RGB), output_<N>.ply (the base stage),
// metadata.json and optional renders / mesh into out_dir atomically (a
// staging folder, then renamed). Clouds are written with ShapeTalk's axes
// (Y up, S = (P_y, P_z, -P_x)) at Point-E's scale, so output.ply is a valid
// `edit --in` (read as Y up). InputError for bad options or models.
GenerateSummary run_generate(const GenerateOptions& options, const ProgressCallback& progress = {},
                             const std::function<void(const std::string&)>& info = {});

}  // namespace bpc::edit
