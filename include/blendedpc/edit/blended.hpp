#pragma once
// BlendedPC's inference algorithm (Algorithm 1 as the official code runs it:
// BlendedPC point_e/diffusion/k_diffusion.py karras_sample_progressive), without
// the work the official flow throws away:
//
//  copy pass  guidance = the full cloud (RGB 0), text "COPY"; records x_T, every
//             churn eps and the state after every step (the copy trajectory).
//  edit pass  guidance = the masked cloud (part points -> (0,0,0), RGB 255),
//             the user's text, the copy pass's noises. Steps i < τ would be
//             overwritten by the copy state, so the pass starts at step τ from
//             x_{τ-1}(copy) (x_T when τ = 0); after every step i >= τ the kept
//             points are pinned to x_i(copy).
//  output     the edit pass's last x0 prediction (unblended), upsampled.
//
// τ = steps − t_r (the paper's t_r = 20 gives τ = 44; the official CLI's older
// default τ = 45 is t_r = 19).
//
// Modes: blend (default); inpaint-only (the edit pass from x_T, no pinning: the
// paper's "Inpaint-E only"); repaint (the RePaint-style baseline of the
// supplementary: the edit region starts from fresh noise, the kept region
// follows the copy trajectory at every step, with RePaint's jumps/resampling).
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "blendedpc/core/progress.hpp"
#include "blendedpc/diffusion/noise.hpp"
#include "blendedpc/diffusion/sampler.hpp"
#include "blendedpc/io/point_cloud.hpp"
#include "blendedpc/model/inpaint_e.hpp"
#include "blendedpc/model/upsampler.hpp"

namespace bpc::edit {

enum class EditMode { blend, inpaint_only, repaint };
const char* mode_name(EditMode m);
EditMode parse_mode(const std::string& s);  // InputError listing the modes

struct EditOptions {
  int steps = 64;
  int t_r = 20;                 // blended steps; τ = steps − t_r
  double guidance_scale = 3.0;  // CFG on the base stage
  EditMode mode = EditMode::blend;
  bool upsample = true;
  bool upsample_copy = false;   // also upsample the copy pass (--save-copy-4096)
  int upsample_steps = 64;
  // repaint: go back `repaint_jump` steps, `repaint_resample` times per block
  // (RePaint's jump_length / jump_n_sample; 1 = no resampling).
  int repaint_jump = 8;
  int repaint_resample = 2;
  // Observers (tests, debugging): every denoiser call of each base pass, and the
  // copy trajectory (the state after every step, scaled) kept in the result.
  diffusion::DenoiseObserver on_copy_denoise, on_edit_denoise;
  bool keep_copy_trajectory = false;
  int transition_step() const { return steps - t_r; }
  void validate() const;
};

// Everything the passes need, in the model frame (Point-E, Z up), N points.
struct EditInputs {
  std::vector<float> full_guidance;    // [6, N]: xyz raw, RGB 0 (encode() layout)
  std::vector<int> part_indices;       // points of the part to edit
  std::vector<float> copy_text;        // [clip_dim] normalised CLIP vector of "COPY"
  std::vector<float> edit_text;        // [clip_dim] of the user's prompt
};

// [6, N] guidance of the edit pass: part points (0,0,0,255,255,255), kept unchanged.
std::vector<float> masked_guidance(std::span<const float> full_guidance, int n,
                                   std::span<const int> part_indices);
// The complement of part_indices in 0..n-1 (upstream's PointCloud.indices(part)).
std::vector<int> kept_indices(int n, std::span<const int> part_indices);

struct EditResult {
  // All unscaled [6, P] (xyz raw, RGB 0..255), channel-first.
  std::vector<float> samples;       // edited: base N followed by the upsampled points
  std::vector<float> base;          // edited base stage output [6, N]
  std::vector<float> copy_base;     // copy pass output [6, N] (empty in inpaint-only)
  std::vector<float> copy_samples;  // copy upsampled (upsample_copy only)
  std::vector<float> masked;        // the edit guidance [6, N]
  std::vector<std::vector<float>> copy_trajectory;  // keep_copy_trajectory: [steps][6, N] scaled
  int transition_step = 0;
  bool copy_reused = false;  // the copy pass came from a cache (its calls and seconds are the original run's)
  int64_t base_calls = 0, upsampler_calls = 0;
  double seconds_copy = 0, seconds_edit = 0, seconds_upsample = 0;
};

struct EditModels {
  model::InpaintE* base = nullptr;
  model::Upsampler* upsampler = nullptr;  // required when upsampling
};

// The copy pass: everything the edit pass is pinned to and replays. It depends
// only on the model, the full guidance, the copy prompt's vector, the guidance
// scale, the step count and the noise, so one copy pass serves any number of
// edit passes (prompts, t_r values, parts) on the same prepared shape.
struct CopyPass {
  int steps = 0, points = 0;
  std::vector<std::vector<float>> trajectory;     // [steps][6, N] scaled: the state after each step
  std::shared_ptr<diffusion::NoiseRecord> noise;  // its draws: run "copy", stage "base" (x_T, eps_i)
  std::vector<float> base;                        // its last x0 prediction [6, N] unscaled
  int64_t calls = 0;
  double seconds = 0;
};

// Runs the copy pass (guidance = the full cloud, text = the copy prompt's vector).
CopyPass run_copy_pass(model::InpaintE& base, std::span<const float> full_guidance, std::span<const float> copy_text,
                       const EditOptions& opt, diffusion::NoiseSource& noise, const ProgressCallback& progress = {});

// Runs the passes. Draws: run "copy" stage "base" (x_T, eps_i), run "edit"
// stage "upsampler", and run "copy" stage "upsampler" when upsample_copy; the
// repaint mode also draws run "repaint" stage "base". The edit pass replays the
// copy's draws. Progress stages: "copy pass", "edit pass", "upsample".
// `copy`: a copy pass of the same model, guidance, copy prompt, guidance scale,
// steps and noise (EditSession's cache); null runs it here (not for inpaint-only).
EditResult run_edit(const EditModels& models, const EditInputs& in, const EditOptions& opt,
                    diffusion::NoiseSource& noise, const ProgressCallback& progress = {},
                    const CopyPass* copy = nullptr);

// point_e output_to_point_clouds: coords = the xyz channels (not clamped),
// RGB = clamp(v, 0, 255) rounded half to even / 255. Input [6, n] unscaled.
io::PointCloud output_to_point_cloud(std::span<const float> chw, int n, bool with_rgb = true);

// The upsampler stage on a base output [6, M] unscaled: returns [6, M + N] unscaled.
std::vector<float> upsample(model::Upsampler& up, std::span<const float> base, const std::string& run,
                            diffusion::NoiseSource& noise, int steps, const ProgressCallback& progress,
                            int64_t* calls = nullptr);

}  // namespace bpc::edit
