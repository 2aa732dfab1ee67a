// blendedpc mesh --in CLOUD --out MESH.ply|.obj [--grid 128] [--up y|z] [--models DIR]
// Meshes a point cloud with Point-E's SDF model (point_e/util/pc_to_mesh.py
// marching_cubes_mesh): the cloud is brought to the model's frame the way an
// edit brings its input (edit/prepare.hpp: ShapeTalk NPZ as is, other files
// bbox-centred and scaled to radius 0.4; Y-up axes mapped to Point-E's Z-up),
// reduced by farthest point sampling to the model's context, meshed, and the
// vertices mapped back to the input's own frame and scale.
#include <cmath>
#include <cstdio>
#include <memory>

#include "blendedpc/core/error.hpp"
#include "blendedpc/edit/prepare.hpp"
#include "blendedpc/io/mesh_write.hpp"
#include "blendedpc/io/read.hpp"
#include "blendedpc/model/sdf_mesh.hpp"
#include "cli.hpp"

namespace bpc::cli {

namespace {

struct MeshCliOptions {
  std::string in, out, models, up = "y", sdf;
  int grid = 128;
  int batch = 4096;
};

}  // namespace

// The SDF model file: --sdf FILE, else <models>/sdf.safetensors.
std::filesystem::path sdf_model_path(const std::string& models, const std::string& sdf) {
  if (!sdf.empty()) return sdf;
  return std::filesystem::path(models_dir(models)) / "sdf.safetensors";
}

namespace {

int run_mesh(const MeshCliOptions& o, const Context& ctx) {
  const std::filesystem::path out = o.out;
  if (!io::is_mesh_extension(out)) throw InputError("--out " + out.string(), "expected a .ply or .obj file");
  if (o.grid < 2) throw InputError("--grid " + std::to_string(o.grid), "expected a grid of at least 2 samples a side");
  if (o.batch < 1) throw InputError("--batch " + std::to_string(o.batch), "expected at least 1");
  const auto model_path = sdf_model_path(o.models, o.sdf);
  if (!std::filesystem::exists(model_path))
    throw InputError(model_path.string(), "SDF model not found (scripts/get-models.sh converts Point-E's sdf.pt)");
  io::PointCloud cloud = io::read_point_cloud(o.in);
  io::validate(cloud, o.in);
  model::SdfModel sdf = model::SdfModel::load(model_path);
  const edit::InputFrame frame = edit::detect_frame(o.in, o.up);
  const edit::SdfContext sc = edit::sdf_context(cloud, frame, sdf.config().n_ctx, o.in);
  ProgressBar bar(ctx.progress());
  model::SdfGridOptions g;
  g.grid_size = o.grid;
  g.batch_size = o.batch;
  g.progress = bar.callback();
  geometry::Mesh m = model::mesh_from_cloud(sdf, sc.xyz, sc.rgb, g);
  edit::mesh_to_source(m, sc.prep);
  io::write_mesh(out, m);
  if (!ctx.quiet)
    std::printf("wrote: %s (%zu vertices, %zu faces, grid %d^3, %s)\n", out.string().c_str(), m.vertex_count(),
                m.face_count(), o.grid, edit::frame_description(frame).c_str());
  return 0;
}

}  // namespace

void register_mesh(CLI::App& app, Context& ctx) {
  auto o = std::make_shared<MeshCliOptions>();
  auto* sub = app.add_subcommand("mesh", "Mesh a point cloud with Point-E's SDF model and marching cubes");
  sub->add_option("--in", o->in, "Point cloud (.npz ShapeTalk, .ply .pcd .xyz .txt .pts .npy .obj)")->required();
  sub->add_option("--out", o->out, "Output mesh: .ply (binary, vertex colours) or .obj")->required();
  sub->add_option("--grid", o->grid, "SDF samples per side of the grid (upstream: 128)")->capture_default_str();
  sub->add_option("--up", o->up, "Up axis of a non-ShapeTalk input: y or z")->capture_default_str();
  sub->add_option("--models", o->models, "Models directory (default: $BLENDEDPC_MODELS or the bundled data/models)");
  sub->add_option("--sdf", o->sdf, "SDF model file (default: <models>/sdf.safetensors)");
  sub->add_option("--batch", o->batch, "SDF queries per model call (the result does not depend on it)")
      ->capture_default_str();
  add_common_flags(sub, ctx);
  sub->callback([&ctx, o] { ctx.run = [o, &ctx] { return run_mesh(*o, ctx); }; });
}

}  // namespace bpc::cli
