// blendedpc segment --in FILE --category C [--out FILE] [--models DIR] [--up y|z] [--seed N]
// Part-segments a point cloud (or a mesh, sampled) with the category's PointNet
// and writes a PLY with a `label` property and one colour per part, plus a
// summary of points per part.
#include <cstdio>
#include <memory>

#include "blendedpc/core/error.hpp"
#include "blendedpc/geometry/fps.hpp"
#include "blendedpc/geometry/frames.hpp"
#include "blendedpc/io/read.hpp"
#include "blendedpc/segment/segment.hpp"
#include "cli.hpp"

namespace bpc::cli {

namespace {

// BlendedPC segments at most this many points (segment_pointcloud's
// num_points: it FPS's to 4096, then add_labels transfers back).
constexpr int kSegmentPoints = 4096;

struct SegmentOptions {
  std::string in;
  std::string category;
  std::string out;
  std::string models;
  std::string up = "y";
  uint64_t seed = 0;
};

// One colour per label (0..1): red, green, blue, yellow, then more.
Eigen::RowVector3f part_color(int label) {
  static const float palette[][3] = {{0.90f, 0.10f, 0.10f}, {0.10f, 0.70f, 0.10f}, {0.10f, 0.30f, 0.90f},
                                     {0.95f, 0.80f, 0.10f}, {0.80f, 0.20f, 0.80f}, {0.10f, 0.80f, 0.80f}};
  const auto& c = palette[label % 6];
  return {c[0], c[1], c[2]};
}

int run_segment(const SegmentOptions& o) {
  const segment::Category& cat = segment::segmentable_category(o.category);
  if (o.up != "y" && o.up != "z") throw InputError("--up '" + o.up + "'", "expected y (ShapeTalk/ShapeNet, most meshes) or z (Point-E)");
  io::PointCloud cloud = io::read_point_cloud(o.in);
  segment::check_points(cloud.coords, o.in);

  // segment_pointcloud takes the Point-E frame (as BlendedPC holds clouds).
  segment::Points pointe = o.up == "y" ? geometry::shapetalk_to_pointe(cloud.coords) : cloud.coords;
  segment::Points to_segment = pointe;
  const bool subsampled = pointe.rows() > kSegmentPoints;
  if (subsampled) {
    auto idx = geometry::farthest_point_sample(pointe, kSegmentPoints, geometry::fps_start_index(pointe.rows(), o.seed));
    to_segment.resize(kSegmentPoints, 3);
    for (int i = 0; i < kSegmentPoints; ++i) to_segment.row(i) = pointe.row(idx[i]);
  }

  auto model = segment::load_segmenter(models_dir(o.models), cat.name);
  auto seg = segment::segment_pointcloud(model, cat.name, to_segment);
  std::vector<int> labels = subsampled ? segment::transfer_labels(to_segment, seg.labels, pointe) : seg.labels;

  cloud.labels.assign(labels.begin(), labels.end());
  cloud.label_names = cat.parts;
  cloud.rgb.resize(cloud.coords.rows(), 3);
  for (Eigen::Index i = 0; i < cloud.coords.rows(); ++i) cloud.rgb.row(i) = part_color(labels[i]);

  std::filesystem::path out = o.out;
  if (out.empty()) out = std::filesystem::path(o.in).stem().string() + ".seg.ply";
  if (out.extension() != ".ply") throw InputError("--out " + out.string(), "expected a .ply file");
  io::write_point_cloud(out, cloud);

  auto counts = segment::count_per_label(labels, cat.num_parts());
  std::printf("category: %s (%s)\n", cat.name.c_str(), segment::segmenter_path(models_dir(o.models), cat.name).c_str());
  if (subsampled)
    std::printf("points:   %lld (segmented %d farthest points, labels transferred to all)\n",
                (long long)cloud.coords.rows(), kSegmentPoints);
  else
    std::printf("points:   %lld\n", (long long)cloud.coords.rows());
  for (int l = 0; l < cat.num_parts(); ++l)
    std::printf("  %d %-8s %7lld  %5.1f %%\n", l, cat.parts[l].c_str(), (long long)counts[l],
                100.0 * double(counts[l]) / double(cloud.coords.rows()));
  std::printf("wrote:    %s\n", out.string().c_str());
  return 0;
}

}  // namespace

void register_segment(CLI::App& app, Context& ctx) {
  auto o = std::make_shared<SegmentOptions>();
  auto* sub = app.add_subcommand("segment", "Part-segment a point cloud with PointNet");
  sub->add_option("--in", o->in, "Point cloud or mesh (.ply .pcd .xyz .txt .pts .npy .npz .obj)")->required();
  sub->add_option("--category", o->category, "Shape category (" + segment::segmentable_categories_list() + ")")
      ->required();
  sub->add_option("--out", o->out, "Output PLY with a label property and part colours (default <in>.seg.ply)");
  add_models_option(sub, o->models);
  sub->add_option("--up", o->up, "Up axis of the input: y (ShapeTalk, ShapeNet, most meshes) or z (Point-E)")
      ->check(CLI::IsMember({"y", "z"}))
      ->capture_default_str();
  sub->add_option("--seed", o->seed, "Seed of the FPS start point for clouds over 4096 points")->capture_default_str();
  sub->footer("Examples:\n"
              "  blendedpc segment --in chair.ply --category chair\n"
              "  blendedpc segment --in lamp.npz --category lamp --up z --out lamp.seg.ply\n");
  add_common_flags(sub, ctx);
  sub->callback([&ctx, o] { ctx.run = [o] { return run_segment(*o); }; });
}

}  // namespace bpc::cli
