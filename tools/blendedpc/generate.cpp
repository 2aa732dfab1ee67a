// blendedpc generate --prompt TEXT [--out DIR] [--seed S] [--guidance 3] [--steps 64]
//                    [--upsample-steps 64] [--no-upsample] [--mesh] [--mesh-grid 128] [--render]
//                    [--models DIR] [--base FILE]
// Text -> point cloud with plain Point-E (base40M-textvec + the upsampler), as
// upstream's text2pointcloud notebook (edit/generate.hpp).
#include <cstdio>
#include <memory>

#include "blendedpc/core/error.hpp"
#include "blendedpc/edit/generate.hpp"
#include "cli.hpp"

namespace bpc::cli {

namespace {

struct GenerateCliOptions {
  edit::GenerateOptions g;
  std::string out, models, base;
  bool no_upsample = false;
};

int run_generate_cli(GenerateCliOptions& o, const Context& ctx) {
  o.g.out_dir = o.out;
  o.g.models_dir = models_dir(o.models);
  o.g.base_model = o.base;
  o.g.upsample = !o.no_upsample;
  ProgressBar bar(ctx.progress());
  auto info = [&](const std::string& s) {
    if (!ctx.quiet) std::fprintf(stderr, "%s\n", s.c_str());
  };
  edit::GenerateSummary s = edit::run_generate(o.g, bar.callback(), info);
  if (!ctx.quiet) {
    std::printf("wrote %s (%d points):", s.out_dir.string().c_str(), s.points);
    for (auto& f : s.files) std::printf(" %s", f.c_str());
    std::printf("\n");
  }
  return 0;
}

}  // namespace

void register_generate(CLI::App& app, Context& ctx) {
  auto o = std::make_shared<GenerateCliOptions>();
  auto* sub = app.add_subcommand("generate", "Text to point cloud with plain Point-E (base40M-textvec + upsampler)");
  sub->add_option("--prompt", o->g.prompt, "What to generate, e.g. \"a red motorcycle\"")->required();
  sub->add_option("--out", o->out, "Output folder (default: ./blendedpc-out/generate-<prompt>)");
  sub->add_option("--seed", o->g.seed, "Seed of the sampler's noise")->capture_default_str();
  sub->add_option("--guidance", o->g.sampling.guidance_scale, "Classifier-free guidance scale of the base stage")
      ->capture_default_str();
  sub->add_option("--steps", o->g.sampling.steps, "Karras-Heun steps of the base stage")->capture_default_str();
  sub->add_option("--upsample-steps", o->g.sampling.upsample_steps, "Steps of the upsampler")->capture_default_str();
  sub->add_flag("--no-upsample", o->no_upsample, "Base stage only (1024 points)");
  sub->add_flag("--mesh", o->g.mesh, "Also mesh.ply: Point-E's SDF model + marching cubes (sdf.safetensors)");
  sub->add_option("--mesh-grid", o->g.mesh_grid, "With --mesh: SDF samples per grid side")->capture_default_str();
  sub->add_flag("--render", o->g.render, "Also output.png");
  sub->add_option("--models", o->models, "Models directory (default: $BLENDEDPC_MODELS or the bundled data/models)");
  sub->add_option("--base", o->base, "Base model file (default: <models>/pointe-base40m-textvec.safetensors)");
  add_common_flags(sub, ctx);
  sub->callback([&ctx, o] { ctx.run = [o, &ctx] { return run_generate_cli(*o, ctx); }; });
}

}  // namespace bpc::cli
