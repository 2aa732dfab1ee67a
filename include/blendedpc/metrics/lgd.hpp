#pragma once
// l-GD, localized GD, in both forms:
//  * ChangeIt3D's (all_metrics.py Test-6 + generic_metrics.py
//    chamfer_dists_on_masked_pointclouds): per class, per row, the parts the
//    sentence refers to (segment::changeit3d_referred_parts), white-list masks
//    of the points outside them, the 1e7 masking trick, the ignore rules
//    (a) no part referred, (b) a white list is empty, (c) the referred parts
//    are predicted in neither cloud, and the active-row-weighted averaging;
//    with upstream's optional "with parts" values (same aliasing of ignore lists).
//  * The paper's own (BlendedPC Table 1): the Chamfer over the points outside
//    the edited part, the parts found by PointNet segmentation of the input and
//    of the output (BlendedPC's segmentation path, segment/segment.hpp).
// All clouds in the ShapeTalk frame, unnormalised.
#include <cstdint>
#include <string>
#include <vector>

#include "blendedpc/io/point_cloud.hpp"
#include "blendedpc/model/pointnet.hpp"

namespace bpc::metrics {

// ---- ChangeIt3D ------------------------------------------------------------

// One row of Test-6: the ground-truth (source) cloud a, the transformed cloud b,
// the part label of every point of each (0..k-1, ChangeIt3D's part indices), and
// the sentence as utterance_spelled (split on whitespace).
struct LgdPair {
  io::Coords a, b;
  std::vector<int> parts_a, parts_b;
  std::string sentence;
};

struct LgdRowResult {
  std::vector<int> referred;              // referred part indices, ascending
  std::vector<uint8_t> mask_a, mask_b;    // white lists (1 = outside every referred part); all 1 without a referred part
  int64_t n_white_a = 0, n_white_b = 0;
  bool no_part_referred = false;          // (a)
  bool all_points_in_parts = false;       // (b)
  bool not_predicted_at_all = false;      // (c): in neither cloud
  bool not_predicted_in_one = false;      // missing in a or in b (the "with parts" rule)
  bool ignored = false;                   // (a) | (b) | (c): left out of l-GD
  bool ignored_with_parts = false;        // ignored | not_predicted_in_one (upstream list aliasing)
  double masked_cd = 0;                   // masked Chamfer with the ignore-adjusted masks (masks all 1 when ignored)
  double masked_cd_parts_only = 0;        // the complement masks: Chamfer over the referred parts only
  float unmasked_cd = 0;                  // holistic Chamfer of the pair
};

struct LgdClassResult {
  std::string shape_class;
  std::vector<LgdRowResult> rows;
  int active = 0;             // rows not ignored (l-GD)
  int active_with_parts = 0;  // rows not ignored_with_parts
  // Means over the active rows (NaN when there are none); *_score = round(x 1000, 3)
  // as all_metrics reports them (with_parts_normalized is a ratio: round(x, 3)).
  double lgd = 0, lgd_score = 0;                                      // without_parts: the paper's number
  double with_parts = 0, with_parts_score = 0;                        // optional
  double gd_on_pairs_with_parts = 0, gd_on_pairs_with_parts_score = 0;  // optional
  double with_parts_normalized = 0, with_parts_normalized_score = 0;  // optional: mean(unmasked / parts-only)
};

// White list: 1 where the label is none of `referred`.
std::vector<uint8_t> white_mask(const std::vector<int>& labels, const std::vector<int>& referred);

// Test-6 for the rows of one class. Each row's a/b need one label per point.
LgdClassResult changeit3d_lgd_class(const std::string& shape_class, const std::vector<LgdPair>& rows);

struct LgdAverages {
  // all_metrics 'lgd_averages': the per-class scores (rounded) weighted by active
  // rows, rounded to 3. Classes without active rows are left out (upstream's
  // NaN would poison the average).
  double without_parts = 0, with_parts = 0, gd_on_pairs_with_parts = 0, with_parts_normalized = 0;
  int active = 0, active_with_parts = 0;
};
LgdAverages changeit3d_lgd_average(const std::vector<LgdClassResult>& classes);

// ChangeIt3D's part-predictor input (all_metrics pc_transform_for_part_predictor):
// axes swapped to (x, z, y), then center_in_unit_sphere.
io::Coords changeit3d_part_predictor_input(const io::Coords& shapetalk_points);
// shape_net_parts_segmentor_inference for one cloud: argmax labels of the
// per-class PointNetDenseCls on that input.
std::vector<int> changeit3d_predict_parts(const model::PointNetSeg& predictor, const io::Coords& shapetalk_points);

// ---- The paper's form ------------------------------------------------------

struct OutsidePartChamfer {
  double chamfer = 0;     // union-mean Chamfer of the kept points (NaN when either side keeps none)
  int kept_a = 0, kept_b = 0;
};
// Chamfer over the points of a and b whose label is not in `part_labels`.
OutsidePartChamfer chamfer_outside_parts(const io::Coords& a, const std::vector<int>& labels_a, const io::Coords& b,
                                         const std::vector<int>& labels_b, const std::vector<int>& part_labels);

struct PaperLgdResult {
  OutsidePartChamfer outside;
  std::vector<int> labels_source, labels_edited;  // BlendedPC segmentation of each cloud
};
// Segments both ShapeTalk-frame clouds with BlendedPC's path
// (segment::segment_pointcloud on the Point-E-frame copy) and takes the Chamfer
// outside `part_labels` (the category's label order, segment::Category).
PaperLgdResult paper_lgd(const model::PointNetSeg& segmenter, const std::string& category,
                         const std::vector<int>& part_labels, const io::Coords& source, const io::Coords& edited);

}  // namespace bpc::metrics
