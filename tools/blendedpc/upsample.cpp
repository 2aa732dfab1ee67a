// blendedpc upsample --from DIR [--upsample-steps N] [--models DIR]
// Continues an edit made with --no-upsample: the upsampler on its base stage,
// with the draws the edit would have made, so the folder ends as if the edit
// had upsampled (byte-identical output.ply).
#include <cstdio>

#include "blendedpc/core/progress.hpp"
#include "blendedpc/edit/outputs.hpp"
#include "cli.hpp"

namespace bpc::cli {

void register_upsample(CLI::App& app, Context& ctx) {
  struct Options {
    std::string from, models, noise;
    int steps = -1;
  };
  auto o = std::make_shared<Options>();
  auto* sub = app.add_subcommand("upsample", "Upsample an edit made with --no-upsample, as the edit would have");
  sub->add_option("--from", o->from, "The edit's output folder")->required();
  sub->add_option("--upsample-steps", o->steps, "Karras-Heun steps of the upsampler (default: the edit's)");
  sub->add_option("--noise", o->noise, "The noise file the edit replayed with --noise, if any");
  add_models_option(sub, o->models);
  sub->footer("Examples:\n"
              "  blendedpc edit --in chair.ply --prompt \"shorter legs\" --no-upsample --out preview\n"
              "  blendedpc upsample --from preview\n");
  add_common_flags(sub, ctx);
  sub->callback([&ctx, o] {
    ctx.run = [&ctx, o] {
      edit::SessionOptions so;
      so.models_dir = models_dir(o->models);
      so.require_upsampler = true;
      edit::EditSession session(so);
      edit::UpsampleFolderOptions uo;
      uo.steps = o->steps;
      uo.noise_replay = o->noise;
      ProgressBar bar(ctx.progress());
      int n = edit::upsample_edit_folder(session, o->from, uo, bar.callback());
      std::printf("upsampled %s: output.ply has %d points\n", o->from.c_str(), n);
      return 0;
    };
  });
}

}  // namespace bpc::cli
