// blendedpc render --in FILE [--in FILE ...] --out FILE.png [--size N] [--frame shapetalk|pointe]
//                  [--radius R] [--supersample S] [--no-shading] [--no-rgb] [--fit R [--same-frame]]
//                  [--columns C] [--turntable N [--frame-ms MS]]
// Renders point clouds with BlendedPC's camera (render/render.hpp) to one PNG;
// several inputs are laid side by side (e.g. input | output). --turntable N
// writes an animated PNG of N views around the up axis instead (turntable.hpp).
#include <cstdio>
#include <memory>

#include "blendedpc/core/error.hpp"
#include "blendedpc/geometry/frames.hpp"
#include "blendedpc/io/read.hpp"
#include "blendedpc/render/png.hpp"
#include "blendedpc/render/render.hpp"
#include "blendedpc/render/turntable.hpp"
#include "cli.hpp"

namespace bpc::cli {

namespace {

struct RenderCliOptions {
  std::vector<std::string> in;
  std::string out;
  int size = 740;
  std::string frame = "shapetalk";
  float radius = 0.015f;
  int supersample = 2;
  bool no_shading = false;
  bool no_rgb = false;
  float fit = 0.f;
  bool same_frame = false;  // --fit from the first cloud, applied to every cloud
  int columns = 0;
  int turntable = 0;  // frames; 0 = one still image
  int frame_ms = 100;
};

int run_render(const RenderCliOptions& o) {
  if (o.frame != "shapetalk" && o.frame != "pointe")
    throw InputError("--frame '" + o.frame + "'", "expected shapetalk (Y up: ShapeTalk, ShapeNet, most meshes) or pointe (Z up)");
  std::filesystem::path out = o.out;
  if (out.extension() != ".png") throw InputError("--out " + out.string(), "expected a .png file");
  // The renderer holds about 16 bytes per supersampled pixel; 8192 x 8192 of them is 1 GiB.
  constexpr int kMaxRenderSide = 8192;
  if (o.size < 1 || o.supersample < 1 || int64_t(o.size) * o.supersample > kMaxRenderSide)
    throw InputError("--size " + std::to_string(o.size) + " --supersample " + std::to_string(o.supersample),
                     "expected size >= 1, supersample >= 1 and size x supersample <= " +
                         std::to_string(kMaxRenderSide) + " pixels (the image would not fit in memory)");
  if (int64_t(o.in.size()) * o.size * o.size > (int64_t(1) << 28))
    throw InputError("--in (" + std::to_string(o.in.size()) + " views) --size " + std::to_string(o.size),
                     "the tiled image would exceed 2^28 pixels; render fewer views or a smaller --size");
  render::RenderOptions ro;
  ro.width = ro.height = o.size;
  ro.radius = o.radius;
  ro.supersample = o.supersample;
  ro.shading = !o.no_shading;
  ro.use_rgb = !o.no_rgb;
  if (o.same_frame && !(o.fit > 0.f)) throw InputError("--same-frame", "needs --fit R with R > 0");
  // --fit is applied here rather than through RenderOptions::fit_radius, so that
  // --same-frame can reuse the first cloud's fit.
  std::vector<render::Image> images;
  std::vector<io::PointCloud> clouds;  // --turntable: every cloud, rendered per frame
  render::Fit fit;
  for (size_t i = 0; i < o.in.size(); ++i) {
    io::PointCloud cloud = io::read_point_cloud(o.in[i]);
    if (o.frame == "shapetalk") cloud.coords = geometry::shapetalk_to_pointe(cloud.coords);
    if (o.fit > 0.f) {
      if (i == 0 || !o.same_frame) fit = render::fit_to_radius(cloud.coords, o.fit);
      render::apply_fit(cloud.coords, fit);
    }
    if (o.turntable > 0) clouds.push_back(std::move(cloud));
    else images.push_back(render::render_point_cloud(cloud, ro));
  }
  if (o.turntable > 0) {
    render::TurntableOptions to;
    to.frames = o.turntable;
    to.frame_ms = o.frame_ms;
    to.render = ro;
    to.columns = o.columns;
    auto frames = render::turntable_frames(clouds, to);
    render::write_apng(out, frames, o.frame_ms);
    std::printf("wrote: %s (animated PNG, %d frames of %dx%d, %zu cloud%s)\n", out.string().c_str(), o.turntable,
                frames[0].width, frames[0].height, clouds.size(), clouds.size() == 1 ? "" : "s");
    return 0;
  }
  render::Image image = images.size() == 1 ? images[0] : render::tile_images(images, o.columns);
  render::write_png(out, image);
  std::printf("wrote: %s (%dx%d, %zu cloud%s)\n", out.string().c_str(), image.width, image.height, images.size(),
              images.size() == 1 ? "" : "s");
  return 0;
}

}  // namespace

void register_render(CLI::App& app, Context& ctx) {
  auto o = std::make_shared<RenderCliOptions>();
  auto* sub = app.add_subcommand("render", "Render point clouds to PNG (BlendedPC's camera, white background)");
  sub->add_option("--in", o->in, "Point cloud or mesh (.ply .pcd .xyz .txt .pts .npy .npz .obj); repeat to tile")
      ->required();
  sub->add_option("--out", o->out, "Output PNG")->required();
  sub->add_option("--size", o->size, "Image width and height of each view in pixels")->capture_default_str();
  sub->add_option("--frame", o->frame, "Axes of the input: shapetalk (Y up) or pointe (Z up)")
      ->check(CLI::IsMember({"shapetalk", "pointe"}))
      ->capture_default_str();
  sub->add_option("--radius", o->radius, "Point sphere radius in world units")->capture_default_str();
  sub->add_option("--supersample", o->supersample, "Anti-aliasing factor (1 = off)")->capture_default_str();
  sub->add_flag("--no-shading", o->no_shading, "Flat colours instead of shaded spheres");
  sub->add_flag("--no-rgb", o->no_rgb,
                "Colour by position (BlendedPC's colormap, as the official renders) even where the cloud has RGB");
  sub->add_option("--fit", o->fit, "Centre and scale each cloud to this radius first (0 = as is; ShapeTalk ~0.4)")
      ->capture_default_str();
  sub->add_flag("--same-frame", o->same_frame,
                "With --fit: one centring and scale, the first cloud's, for every cloud (before/after at the same scale)");
  sub->add_option("--columns", o->columns, "Views per row when tiling several inputs (0 = one row)");
  sub->add_option("--turntable", o->turntable,
                  "Write an animated PNG of N views around the up axis (frame 0 = the still view), clouds side by side")
      ->check(CLI::Range(2, 720));
  sub->add_option("--frame-ms", o->frame_ms, "With --turntable: milliseconds per frame")
      ->check(CLI::Range(1, 65535))
      ->capture_default_str();
  sub->footer("Examples:\n"
              "  blendedpc render --in chair.ply --out chair.png\n"
              "  blendedpc render --in before.ply --in after.ply --fit 0.4 --same-frame --out pair.png\n"
              "  blendedpc render --in before.ply --in after.ply --turntable 36 --out turn.png\n");
  add_common_flags(sub, ctx);
  sub->callback([&ctx, o] { ctx.run = [o] { return run_render(*o); }; });
}

}  // namespace bpc::cli
