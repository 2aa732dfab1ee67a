#include "blendedpc/core/stopwatch.hpp"
#include "blendedpc/edit/blended.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <memory>

#include "blendedpc/core/error.hpp"
#include "blendedpc/edit/eps_models.hpp"

namespace bpc::edit {

using diffusion::NoiseRecord;
using diffusion::NoiseRole;

namespace {
bool uses_cfg(double s) { return s != 0.0 && s != 1.0; }

// Sets the kept points of x [6, n] from ref [6, n], all six channels.
void pin(float* x, const float* ref, int n, const std::vector<int>& kept) {
  for (int c = 0; c < 6; ++c) {
    const size_t o = size_t(c) * n;
    for (int k : kept) x[o + k] = ref[o + k];
  }
}
}  // namespace

const char* mode_name(EditMode m) {
  switch (m) {
    case EditMode::blend: return "blend";
    case EditMode::inpaint_only: return "inpaint-only";
    case EditMode::repaint: return "repaint";
  }
  return "?";
}

EditMode parse_mode(const std::string& s) {
  if (s == "blend") return EditMode::blend;
  if (s == "inpaint-only") return EditMode::inpaint_only;
  if (s == "repaint") return EditMode::repaint;
  throw InputError("--mode", "unknown mode '" + s + "' (expected blend, inpaint-only or repaint)");
}

void EditOptions::validate() const {
  if (steps < 2) throw InputError("--steps", "must be at least 2, got " + std::to_string(steps));
  if (t_r < 0 || t_r > steps)
    throw InputError("--t-r", "must be in 0.." + std::to_string(steps) + " (the number of blended steps), got " +
                                  std::to_string(t_r));
  if (upsample_steps < 2) throw InputError("--upsample-steps", "must be at least 2");
  if (repaint_jump < 1) throw InputError("--repaint-jump", "must be at least 1");
  if (repaint_resample < 1) throw InputError("--repaint-resample", "must be at least 1");
}

std::vector<int> kept_indices(int n, std::span<const int> part_indices) {
  std::vector<char> in_part(size_t(n), 0);
  for (int i : part_indices) {
    if (i < 0 || i >= n) throw InputError("mask", "part index " + std::to_string(i) + " outside 0.." + std::to_string(n - 1));
    in_part[size_t(i)] = 1;
  }
  std::vector<int> kept;
  for (int i = 0; i < n; ++i)
    if (!in_part[size_t(i)]) kept.push_back(i);
  return kept;
}

std::vector<float> masked_guidance(std::span<const float> full, int n, std::span<const int> part_indices) {
  std::vector<float> g(full.begin(), full.end());
  // point_e/util/point_cloud.py mask(): part coords -> 0, RGB -> 1.0, which encode() makes 255
  for (int i : part_indices) {
    for (int c = 0; c < 3; ++c) g[size_t(c) * n + i] = 0.f;
    for (int c = 3; c < 6; ++c) g[size_t(c) * n + i] = 255.f;
  }
  return g;
}

io::PointCloud output_to_point_cloud(std::span<const float> chw, int n, bool with_rgb) {
  io::PointCloud pc;
  pc.coords.resize(n, 3);
  for (int i = 0; i < n; ++i)
    for (int c = 0; c < 3; ++c) pc.coords(i, c) = chw[size_t(c) * n + i];
  if (with_rgb) {
    pc.rgb.resize(n, 3);
    for (int i = 0; i < n; ++i)
      for (int c = 0; c < 3; ++c)
        pc.rgb(i, c) = std::nearbyint(std::clamp(chw[size_t(3 + c) * n + i], 0.f, 255.f)) / 255.f;
  }
  return pc;
}

std::vector<float> upsample(model::Upsampler& up, std::span<const float> base, const std::string& run,
                            diffusion::NoiseSource& noise, int steps, const ProgressCallback& progress,
                            int64_t* calls) {
  const int m = up.config().cond_points, n = up.config().n_points;
  if (base.size() != size_t(6) * m)
    throw InputError("upsampler", "expects a " + std::to_string(m) + "-point base cloud, got " +
                                      std::to_string(base.size() / 6));
  UpsamplerEps eps(up, base);
  diffusion::StageConfig cfg = diffusion::StageConfig::upsampler();
  cfg.steps = steps;
  diffusion::SampleOptions so;
  so.run = run;
  so.progress = progress;
  so.progress_stage = "upsample";
  auto r = diffusion::sample_stage(eps, noise, cfg, so);
  if (calls) *calls += r.denoiser_calls;
  unscale_channels(r.den, n);
  std::vector<float> out(size_t(6) * (m + n));
  for (int c = 0; c < 6; ++c) {
    std::memcpy(out.data() + size_t(c) * (m + n), base.data() + size_t(c) * m, sizeof(float) * m);
    std::memcpy(out.data() + size_t(c) * (m + n) + m, r.den.data() + size_t(c) * n, sizeof(float) * n);
  }
  return out;
}

CopyPass run_copy_pass(model::InpaintE& base, std::span<const float> full_guidance, std::span<const float> copy_text,
                       const EditOptions& opt, diffusion::NoiseSource& noise, const ProgressCallback& progress) {
  opt.validate();
  const int n = base.config().n_points;
  const size_t sz = size_t(6) * n;
  if (full_guidance.size() != sz)
    throw InputError("edit", "the input has " + std::to_string(full_guidance.size() / 6) + " points, the model takes " +
                                 std::to_string(n));
  diffusion::StageConfig cfg = diffusion::StageConfig::base();
  cfg.steps = opt.steps;
  cfg.guidance_scale = opt.guidance_scale;
  CopyPass cp;
  cp.steps = opt.steps;
  cp.points = n;
  cp.noise = std::make_shared<NoiseRecord>();
  cp.trajectory.resize(size_t(opt.steps));
  auto t0 = std::chrono::steady_clock::now();
  diffusion::RecordingNoise rec(noise, *cp.noise);
  InpaintEEps copy_model(base, full_guidance, copy_text, uses_cfg(opt.guidance_scale));
  diffusion::SampleOptions so;
  so.run = "copy";
  so.progress = progress;
  so.progress_stage = "copy pass";
  so.on_denoise = opt.on_copy_denoise;
  so.after_step = [&](int i, float* x) { cp.trajectory[size_t(i)].assign(x, x + sz); };
  auto r = diffusion::sample_stage(copy_model, rec, cfg, so);
  cp.calls = r.denoiser_calls;
  cp.base = r.den;
  unscale_channels(cp.base, n);
  cp.seconds = seconds_since(t0);
  return cp;
}

EditResult run_edit(const EditModels& models, const EditInputs& in, const EditOptions& opt,
                    diffusion::NoiseSource& noise, const ProgressCallback& progress, const CopyPass* copy) {
  opt.validate();
  if (!models.base) throw Error("edit", "no Inpaint-E model");
  if (opt.upsample && !models.upsampler) throw Error("edit", "no upsampler model (or pass --no-upsample)");
  model::InpaintE& base = *models.base;
  const int n = base.config().n_points;
  const size_t sz = size_t(6) * n;
  if (in.full_guidance.size() != sz)
    throw InputError("edit", "the input has " + std::to_string(in.full_guidance.size() / 6) +
                                 " points, the model takes " + std::to_string(n));
  if (in.part_indices.empty())
    throw InputError("mask", "the mask selects no point: nothing to edit");
  std::vector<int> kept = kept_indices(n, in.part_indices);
  if (kept.empty())
    throw InputError("mask", "the mask covers every point: nothing would be kept (BlendedPC edits a part, not the whole shape)");

  EditResult res;
  res.masked = masked_guidance(in.full_guidance, n, in.part_indices);
  const int steps = opt.steps;
  const int tau = opt.transition_step();
  res.transition_step = tau;
  diffusion::StageConfig cfg = diffusion::StageConfig::base();
  cfg.steps = steps;
  cfg.guidance_scale = opt.guidance_scale;
  const bool cfg_on = uses_cfg(opt.guidance_scale);

  // ---- copy pass (every mode but inpaint-only needs its trajectory)
  CopyPass local;
  if (opt.mode != EditMode::inpaint_only && !copy) {
    local = run_copy_pass(base, in.full_guidance, in.copy_text, opt, noise, progress);
    copy = &local;
  }
  if (copy) {
    if (copy->steps != steps || copy->points != n || copy->trajectory.size() != size_t(steps) || !copy->noise)
      throw Error("copy pass", "was run with " + std::to_string(copy->steps) + " steps on " +
                                   std::to_string(copy->points) + " points; this edit has " + std::to_string(steps) +
                                   " steps on " + std::to_string(n));
    // The copy's calls and time count as this edit's, whether it ran here or was reused.
    res.base_calls += copy->calls;
    res.copy_base = copy->base;
    res.seconds_copy = copy->seconds;
    res.copy_reused = copy != &local;
  }
  const std::shared_ptr<NoiseRecord> record = copy ? copy->noise : std::make_shared<NoiseRecord>();
  static const std::vector<std::vector<float>> no_trajectory;
  const std::vector<std::vector<float>>& trajectory = copy ? copy->trajectory : no_trajectory;

  // ---- edit pass
  auto t1 = std::chrono::steady_clock::now();
  InpaintEEps edit_model(base, res.masked, in.edit_text, cfg_on);
  if (opt.mode == EditMode::blend) {
    diffusion::ReplayNoise replay(record, diffusion::ReplayOrder::by_role, "copy");
    diffusion::SampleOptions so;
    so.run = "edit";
    so.progress = progress;
    so.progress_stage = "edit pass";
    so.on_denoise = opt.on_edit_denoise;
    if (tau >= steps) {
      // The whole state follows the copy; only the last prediction sees the edit.
      so.start_step = steps - 1;
      so.start_x = trajectory[size_t(steps - 2)].data();
    } else if (tau > 0) {
      so.start_step = tau;
      so.start_x = trajectory[size_t(tau - 1)].data();
    }
    so.after_step = [&](int i, float* x) { pin(x, trajectory[size_t(i)].data(), n, kept); };
    auto r = diffusion::sample_stage(edit_model, replay, cfg, so);
    res.base_calls += r.denoiser_calls;
    res.base = r.den;
  } else if (opt.mode == EditMode::inpaint_only) {
    // Same draws as a blend run's copy pass would make (run "copy"), no blending.
    diffusion::SampleOptions so;
    so.run = "copy";
    so.progress = progress;
    so.progress_stage = "edit pass";
    so.on_denoise = opt.on_edit_denoise;
    auto r = diffusion::sample_stage(edit_model, noise, cfg, so);
    res.base_calls += r.denoiser_calls;
    res.base = r.den;
  } else {  // repaint
    diffusion::Schedule schedule = diffusion::Schedule::make(cfg.schedule);
    diffusion::GaussianToKarrasDenoiser den(edit_model, schedule, cfg.guidance_scale, cfg.clip_denoised);
    diffusion::HeunSampler hs(cfg, n);
    const auto& sig = hs.sigmas();
    const auto* xt = record->find(NoiseRole::x_T("copy", "base"));
    if (!xt || !xt->has_values()) throw Error("repaint", "the copy pass recorded no x_T");
    std::vector<float> x(sz), fresh(sz), z(sz);
    noise.randn(fresh.data(), sz, NoiseRole::x_T("repaint", "base"));
    for (size_t k = 0; k < sz; ++k) x[k] = fresh[k] * sig[0];  // the edit region: fresh noise
    std::vector<float> x_t_copy(sz);
    for (size_t k = 0; k < sz; ++k) x_t_copy[k] = xt->values[k] * float(cfg.sigma_max);
    pin(x.data(), x_t_copy.data(), n, kept);
    auto eps_of = [&](int i) -> const float* {
      const auto* d = record->find(NoiseRole::eps("copy", "base", i));
      return d && d->has_values() ? d->values.data() : nullptr;
    };
    const int total = steps;  // progress counts forward steps of the final sweep
    for (int i = 0; i < steps;) {
      const int end = std::min(i + opt.repaint_jump, steps);
      for (int r = 0; r < opt.repaint_resample; ++r) {
        for (int k = i; k < end; ++k) {
          hs.step(den, k, x.data(), eps_of(k));
          pin(x.data(), trajectory[size_t(k)].data(), n, kept);
        }
        if (r + 1 < opt.repaint_resample && end < steps) {
          // RePaint's jump back: re-noise from σ_end to σ_i, the kept region back on the copy trajectory
          noise.randn(z.data(), sz, NoiseRole{"repaint", "base", "renoise_" + std::to_string(i) + "_" + std::to_string(r)});
          const float s = std::sqrt(std::max(0.f, sig[size_t(i)] * sig[size_t(i)] - sig[size_t(end)] * sig[size_t(end)]));
          for (size_t k = 0; k < sz; ++k) x[k] += s * z[k];
          pin(x.data(), i == 0 ? x_t_copy.data() : trajectory[size_t(i - 1)].data(), n, kept);
        }
      }
      i = end;
      if (progress) progress({"edit pass", i, total});
    }
    res.base_calls += den.calls();
    res.base = hs.den();
  }
  unscale_channels(res.base, n);
  if (opt.keep_copy_trajectory) res.copy_trajectory = trajectory;
  res.seconds_edit = seconds_since(t1);

  // ---- upsampling
  auto t2 = std::chrono::steady_clock::now();
  if (opt.upsample) {
    res.samples = upsample(*models.upsampler, res.base, "edit", noise, opt.upsample_steps, progress, &res.upsampler_calls);
    if (opt.upsample_copy && !res.copy_base.empty())
      res.copy_samples = upsample(*models.upsampler, res.copy_base, "copy", noise, opt.upsample_steps, progress,
                                  &res.upsampler_calls);
  } else {
    res.samples = res.base;
  }
  res.seconds_upsample = seconds_since(t2);
  return res;
}

}  // namespace bpc::edit
