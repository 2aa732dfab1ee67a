// BlendedPC segment path: frames, normalisation, segmentation, label transfer.
#include "blendedpc/segment/segment.hpp"

#include <cmath>

#include "blendedpc/core/error.hpp"
#include "blendedpc/geometry/kdtree.hpp"

namespace bpc::segment {

Points center_unit_sphere_mean(const Points& p) {
  if (p.rows() < 1) throw InputError("point cloud", "no points to normalise");
  Eigen::RowVector3d mean = p.cast<double>().colwise().mean();
  Points c = p.rowwise() - mean.cast<float>();
  float max_norm = c.rowwise().norm().maxCoeff();
  if (!(max_norm > 0)) throw InputError("point cloud", "all points coincide: cannot scale to the unit sphere");
  return c / max_norm;
}

void check_points(const Points& p, const std::string& subject, int min_points) {
  if (p.rows() < min_points)
    throw InputError(subject, std::to_string(p.rows()) + " points; part segmentation needs at least " +
                                  std::to_string(min_points));
  for (Eigen::Index i = 0; i < p.rows(); ++i)
    if (!p.row(i).allFinite())
      throw InputError(subject, "point " + std::to_string(i) + " has a NaN or infinite coordinate");
}

Segmentation segment_pointcloud(const model::PointNetSeg& model, const std::string& category, const Points& pointe_points) {
  const Category& cat = segmentable_category(category);
  if (!model.config().category.empty() && model.config().category != cat.name)
    throw InputError("segmenter", "model is for category '" + model.config().category + "', not '" + cat.name + "'");
  check_points(pointe_points, "point cloud to segment");
  Segmentation seg;
  seg.network_input = center_unit_sphere_mean(geometry::pointe_to_shapetalk(pointe_points));
  seg.output = model.forward(seg.network_input);
  seg.labels = seg.output.labels;
  // Upstream raises ValueError when a label is not in the category's list.
  for (size_t i = 0; i < seg.labels.size(); ++i)
    if (seg.labels[i] < 0 || seg.labels[i] >= cat.num_parts())
      throw Error("segmenter", "predicted label " + std::to_string(seg.labels[i]) + " at point " + std::to_string(i) +
                                   " is not a " + cat.name + " part (labels 0.." +
                                   std::to_string(cat.num_parts() - 1) + ": " + cat.parts_list() + ")");
  return seg;
}

std::vector<int> transfer_labels(const Points& from, const std::vector<int>& labels, const Points& to) {
  if (static_cast<size_t>(from.rows()) != labels.size())
    throw InputError("label transfer", std::to_string(labels.size()) + " labels for " + std::to_string(from.rows()) +
                                           " labelled points");
  check_points(from, "labelled cloud", 1);
  check_points(to, "cloud to label", 0);
  geometry::KdTree3 tree(from);
  std::vector<int> out(to.rows());
  for (Eigen::Index i = 0; i < to.rows(); ++i) out[i] = labels[tree.nearest(to.row(i).transpose())];
  return out;
}

std::vector<int64_t> kept_indices(const std::vector<int>& labels, int part_label) {
  std::vector<int64_t> out;
  for (size_t i = 0; i < labels.size(); ++i)
    if (labels[i] != part_label) out.push_back(static_cast<int64_t>(i));
  return out;
}

std::vector<int64_t> part_indices(const std::vector<int>& labels, int part_label) {
  std::vector<int64_t> out;
  for (size_t i = 0; i < labels.size(); ++i)
    if (labels[i] == part_label) out.push_back(static_cast<int64_t>(i));
  return out;
}

std::vector<int64_t> count_per_label(const std::vector<int>& labels, int k) {
  std::vector<int64_t> c(k, 0);
  for (int l : labels)
    if (l >= 0 && l < k) ++c[l];
  return c;
}

std::filesystem::path segmenter_path(const std::filesystem::path& models_dir, const std::string& category) {
  return models_dir / ("pointnet-seg-" + find_category(category).name + ".safetensors");
}

model::PointNetSeg load_pointnet(const std::filesystem::path& path, model::PointNetLoadOptions options) {
  options.check_category = [](const std::string& subject, model::PointNetSegConfig& cfg) {
    const Category& cat = find_category(cfg.category);
    if (cat.num_parts() != cfg.k)
      throw InputError(subject, "k = " + std::to_string(cfg.k) + " but a " + cat.name + " has " +
                                    std::to_string(cat.num_parts()) + " parts (" + cat.parts_list() + ")");
    if (cfg.parts.empty()) cfg.parts = cat.parts;
  };
  return model::PointNetSeg::load(path, options);
}

model::PointNetSeg load_segmenter(const std::filesystem::path& models_dir, const std::string& category) {
  const Category& cat = segmentable_category(category);
  auto path = segmenter_path(models_dir, cat.name);
  if (!std::filesystem::exists(path))
    throw InputError(path.string(), "no part-segmentation model for '" + cat.name +
                                   "' (expected this file; tools/make-tiny-weights makes test ones)");
  model::PointNetLoadOptions opt;
  opt.expected_category = cat.name;
  return load_pointnet(path, opt);
}

}  // namespace bpc::segment
