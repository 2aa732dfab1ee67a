#pragma once
// BlendedPC's segmentation path (BlendedPC point_e/util/point_cloud.py
// segment_pointcloud, add_labels, indices): Point-E frame -> ShapeTalk frame,
// centre by the mean, scale by the max norm, PointNet, argmax, label sanity
// check; nearest-neighbour label transfer to any other cloud; the kept/part
// index sets the edit uses.
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "blendedpc/geometry/frames.hpp"
#include "blendedpc/segment/parts.hpp"
#include "blendedpc/model/pointnet.hpp"

namespace bpc::segment {

// N points, one per row (geometry::Coords, the type of io::Coords).
using Points = geometry::Coords;

// Fewest points segment_pointcloud accepts. The network itself runs on any
// N >= 1 (eval BatchNorm has no batch statistics), but below this the global
// max-pool feature and the unit-sphere normalisation describe no shape.
inline constexpr int kMinSegmentPoints = 16;

// Frames: geometry::pointe_to_shapetalk ((x, y, z) <- (P_y, P_z, -P_x)) and
// geometry::shapetalk_to_pointe (P = (-z, x, y)), blendedpc/geometry/frames.hpp.

// Centre by the mean and divide by the max L2 norm, in upstream's order of
// operations (pc - mean, then pc / max_norm; geometry::unit_sphere_normalization
// multiplies by the reciprocal). InputError when all points coincide.
Points center_unit_sphere_mean(const Points& p);

// InputError naming `subject` when a coordinate is NaN/inf or there are fewer
// than min_points points.
void check_points(const Points& p, const std::string& subject, int min_points = kMinSegmentPoints);

struct Segmentation {
  std::vector<int> labels;   // per point of the input cloud, 0..k-1
  Points network_input;      // (N, 3) what PointNet saw (transpose of upstream's [1,3,N])
  model::PointNetSegOutput output;  // logits, log_probs, trans, raw argmax
};

// segment_pointcloud: the input is in the Point-E frame (as BlendedPC holds it).
// Every point is segmented (upstream FPS's to 4096 first, a no-op for its 1024-
// and 4096-point clouds; for larger clouds, subsample, segment, then
// transfer_labels back). The model's category (if its file names one) must be
// `category`; a predicted label outside the category's table is an Error.
Segmentation segment_pointcloud(const model::PointNetSeg& model, const std::string& category, const Points& pointe_points);

// add_labels: each point of `to` takes the label of its nearest point in `from`
// (kd-tree; identity when `to` equals `from`). Same frame for both clouds.
std::vector<int> transfer_labels(const Points& from, const std::vector<int>& labels, const Points& to);

// PointCloud.indices(part): the points NOT in the part, ascending; these are
// the kept (unedited) points, BlendedPC's blending indices.
std::vector<int64_t> kept_indices(const std::vector<int>& labels, int part_label);
// The complement: the points of the part (the ones blanked in the guidance).
std::vector<int64_t> part_indices(const std::vector<int>& labels, int part_label);
// Points per label, size k.
std::vector<int64_t> count_per_label(const std::vector<int>& labels, int k);

// <models_dir>/pointnet-seg-<category>.safetensors
std::filesystem::path segmenter_path(const std::filesystem::path& models_dir, const std::string& category);
// Loads the category's segmenter from a models directory (kind and category
// checked). InputError for a category without a segmenter; Error naming the
// path when the file is absent.
model::PointNetSeg load_segmenter(const std::filesystem::path& models_dir, const std::string& category);

// A PointNet part-segmentation file (model::PointNetSeg::load) with the part
// tables' check: when its config names a category, k must be that category's
// number of parts, and the part names default to the table's.
model::PointNetSeg load_pointnet(const std::filesystem::path& path, model::PointNetLoadOptions options = {});

}  // namespace bpc::segment
