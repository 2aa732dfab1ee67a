// blendedpc edit --in FILE --prompt TEXT [--category C] [--part P | --mask FILE | --labels FILE] ...
// The main job: BlendedPC's localized text-guided edit (edit/pipeline.hpp).
#include <cstdio>

#include "blendedpc/core/progress.hpp"
#include "blendedpc/edit/pipeline.hpp"
#include "blendedpc/nn/ops.hpp"
#include "cli.hpp"

namespace bpc::cli {

namespace {
struct EditCliOptions {
  edit::PipelineOptions p;
  std::string mode = "blend";
  std::string models;
  int transition_step = -1;
  bool no_upsample = false;
  std::string profile = "full";
  bool precision_given = false, upsample_steps_given = false;
};

// --profile fast: bf16 products (unless --precision says otherwise) and 32
// upsampler steps (unless --upsample-steps does); the base stage keeps its 64
// steps, so the blending schedule (t_r, tau) is the paper's. Each knob's cost
// and deviation: `blendedpc bench --edit --deviation` (README, Performance).
constexpr int kFastUpsampleSteps = 32;

int run_edit_cli(EditCliOptions& o, const Context& ctx) {
  if (o.profile == "fast") {
    if (!o.precision_given) nn::set_precision(nn::Precision::BF16);
    if (!o.upsample_steps_given) o.p.edit.upsample_steps = kFastUpsampleSteps;
  }
  o.p.models_dir = models_dir(o.models);
  o.p.edit.mode = edit::parse_mode(o.mode);
  if (o.transition_step >= 0) o.p.edit.t_r = o.p.edit.steps - o.transition_step;
  o.p.edit.upsample = !o.no_upsample;
  ProgressBar bar(ctx.progress());
  auto info = [&](const std::string& s) {
    if (!ctx.quiet) std::fprintf(stderr, "%s\n", s.c_str());
  };
  edit::PipelineSummary s = edit::run_pipeline(o.p, bar.callback(), info);
  std::printf("edited %s: %s (%d of %d points, part '%s' from %s)\n", s.category.c_str(), o.p.prompt.c_str(),
              s.points_masked, s.points_total, s.part.c_str(), s.part_source.c_str());
  std::printf("outputs in %s:", s.out_dir.string().c_str());
  for (auto& f : s.files) std::printf(" %s", f.c_str());
  std::printf("\n");
  return 0;
}
}  // namespace

void register_edit(CLI::App& app, Context& ctx) {
  auto o = std::make_shared<EditCliOptions>();
  auto* sub = app.add_subcommand("edit", "Edit the part of a shape that a text prompt names (BlendedPC)");
  auto& p = o->p;
  sub->add_option("--in", p.input, "Input shape: .ply .pcd .xyz/.txt .npy .npz (ShapeTalk or Point-E) .obj")->required();
  sub->add_option("--prompt", p.prompt, "The edit, e.g. \"shorter legs\"")->required();
  sub->add_option("--category", p.category, "Shape category (chair, table, lamp, ...); default: from a ShapeTalk path");
  sub->add_option("--part", p.part, "The part to edit (wins over the prompt's part)");
  auto* mask = sub->add_option("--mask", p.mask, "0/1 per point (of the input, or of the sampled points): 1 = edit");
  sub->add_option("--labels", p.labels, "Part labels per point (category table order) instead of segmentation")->excludes(mask);
  sub->add_option("--out", p.out_dir, "Output folder (default ./blendedpc-out/<input>-<prompt>)");
  sub->add_option("--t-r", p.edit.t_r, "Blended (inpainting) steps t_r; transition step tau = steps - t_r")->capture_default_str();
  sub->add_option("--transition-step", o->transition_step, "Give tau directly (the official CLI's older default is 45)");
  sub->add_option("--steps", p.edit.steps, "Karras-Heun steps of the base stage")->capture_default_str();
  sub->add_option("--upsample-steps", p.edit.upsample_steps, "Karras-Heun steps of the upsampler")->capture_default_str();
  sub->add_option("--guidance", p.edit.guidance_scale, "Classifier-free guidance scale (on x0)")->capture_default_str();
  sub->add_option("--seed", p.seed, "Seed of the FPS starts, mesh sampling and noise")->capture_default_str();
  sub->add_option("--mode", o->mode, "blend | inpaint-only | repaint")
      ->check(CLI::IsMember({"blend", "inpaint-only", "repaint"}))
      ->capture_default_str();
  sub->add_option("--repaint-jump", p.edit.repaint_jump, "repaint: steps per jump back")->capture_default_str();
  sub->add_option("--repaint-resample", p.edit.repaint_resample, "repaint: passes per block (1 = no resampling)")->capture_default_str();
  sub->add_flag("--no-upsample", o->no_upsample, "Stop at the base stage's points");
  sub->add_flag("--save-copy-4096", p.edit.upsample_copy, "Also upsample the copy (reconstruction) pass");
  sub->add_flag("--postprocess", p.postprocess, "Snap kept output points to their nearest input point");
  sub->add_flag("--npz", p.npz, "Also write Point-E-style .npz files");
  sub->add_flag("--render", p.render,
                "Also write PNG renders: input, copy, masked, output and before_after (input | output)");
  sub->add_option("--render-size", p.render_size, "Width and height of each render in pixels")
      ->check(CLI::Range(16, 4096))
      ->capture_default_str();
  sub->add_option("--noise", p.noise_replay, "Replay recorded noise (a noise.safetensors)");
  sub->add_option("--record-noise", p.noise_record, "Save this run's noise draws to a file for --noise");
  sub->add_option("--up", p.up, "Up axis of a non-ShapeTalk input: y or z")
      ->check(CLI::IsMember({"y", "z"}))
      ->capture_default_str();
  sub->add_option("--obj-samples", p.obj_samples, "Points sampled from an OBJ mesh")->capture_default_str();
  sub->add_option("--copy-prompt", p.copy_prompt, "Prompt of the reconstruction pass")->capture_default_str();
  add_models_option(sub, o->models);
  sub->add_option("--profile", o->profile,
                  "full (fp32, 64 + 64 steps: the official numerics) or fast (bf16 products, 32 upsampler steps)")
      ->check(CLI::IsMember({"full", "fast"}))
      ->capture_default_str();
  sub->footer("Examples:\n"
              "  blendedpc edit --in chair.ply --category chair --prompt \"shorter legs\"\n"
              "  blendedpc edit --in lamp.npz --prompt \"a round shade\" --profile fast --render\n"
              "  blendedpc edit --in table.ply --category table --part leg --mask mask.txt --out out/\n");
  add_common_flags(sub, ctx);
  sub->callback([&ctx, o, sub, &app] {
    o->precision_given = sub->count("--precision") + app.count("--precision") > 0;
    o->upsample_steps_given = sub->count("--upsample-steps") > 0;
    ctx.run = [&ctx, o] { return run_edit_cli(*o, ctx); };
  });
}

}  // namespace bpc::cli
