// l-GD: ChangeIt3D's Test-6 bookkeeping (all_metrics.py) and the paper's form.
// No FMA contraction: upstream (numpy / torch CPU) rounds every product.
#pragma GCC optimize("fp-contract=off")
#include "blendedpc/metrics/lgd.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <set>

#include "blendedpc/core/error.hpp"
#include "blendedpc/geometry/frames.hpp"
#include "blendedpc/metrics/chamfer.hpp"
#include "blendedpc/metrics/sampling.hpp"
#include "blendedpc/model/shape_classifier.hpp"
#include "blendedpc/segment/parts.hpp"
#include "blendedpc/segment/segment.hpp"

namespace bpc::metrics {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

bool has_all(const std::vector<int>& labels, const std::vector<int>& referred) {
  std::set<int> present(labels.begin(), labels.end());
  for (int p : referred)
    if (!present.count(p)) return false;
  return true;
}

double mean_of(const std::vector<double>& v) {
  if (v.empty()) return kNaN;
  double s = 0;
  for (double x : v) s += x;
  return s / double(v.size());
}

}  // namespace

std::vector<uint8_t> white_mask(const std::vector<int>& labels, const std::vector<int>& referred) {
  std::vector<uint8_t> m(labels.size(), 1);
  for (size_t i = 0; i < labels.size(); ++i)
    for (int p : referred)
      if (labels[i] == p) m[i] = 0;
  return m;
}

LgdClassResult changeit3d_lgd_class(const std::string& shape_class, const std::vector<LgdPair>& rows) {
  LgdClassResult r;
  r.shape_class = shape_class;
  std::vector<double> lgd, with_parts, gd_with_parts, normalized;
  for (size_t i = 0; i < rows.size(); ++i) {
    const LgdPair& p = rows[i];
    const std::string subject = "l-GD row " + std::to_string(i);
    if (p.parts_a.size() != size_t(p.a.rows()) || p.parts_b.size() != size_t(p.b.rows()))
      throw InputError(subject, "need one part label per point of each cloud");
    LgdRowResult row;
    row.referred = segment::changeit3d_referred_parts(shape_class, p.sentence);
    row.no_part_referred = row.referred.empty();
    row.mask_a = white_mask(p.parts_a, row.referred);
    row.mask_b = white_mask(p.parts_b, row.referred);
    for (auto m : row.mask_a) row.n_white_a += m;
    for (auto m : row.mask_b) row.n_white_b += m;
    row.all_points_in_parts = row.n_white_a == 0 || row.n_white_b == 0;
    const bool a_has = has_all(p.parts_a, row.referred), b_has = has_all(p.parts_b, row.referred);
    row.not_predicted_at_all = !a_has && !b_has;
    row.not_predicted_in_one = !a_has || !b_has;
    row.ignored = row.no_part_referred || row.all_points_in_parts || row.not_predicted_at_all;
    // ignore_including is the same list object as ignore_excluding, extended.
    row.ignored_with_parts = row.ignored || row.not_predicted_in_one;

    const std::vector<uint8_t> all_a(p.a.rows(), 1), all_b(p.b.rows(), 1);
    row.masked_cd = row.ignored ? masked_chamfer(p.a, p.b, all_a, all_b) : masked_chamfer(p.a, p.b, row.mask_a, row.mask_b);
    if (row.ignored_with_parts) {
      row.masked_cd_parts_only = masked_chamfer(p.a, p.b, all_a, all_b);
    } else {
      std::vector<uint8_t> inc_a(row.mask_a.size()), inc_b(row.mask_b.size());
      for (size_t k = 0; k < inc_a.size(); ++k) inc_a[k] = !row.mask_a[k];
      for (size_t k = 0; k < inc_b.size(); ++k) inc_b[k] = !row.mask_b[k];
      row.masked_cd_parts_only = masked_chamfer(p.a, p.b, inc_a, inc_b);
    }
    row.unmasked_cd = chamfer_distance(p.a, p.b);

    if (!row.ignored) {
      ++r.active;
      lgd.push_back(row.masked_cd);
    }
    if (!row.ignored_with_parts) {
      ++r.active_with_parts;
      with_parts.push_back(row.masked_cd_parts_only);
      gd_with_parts.push_back(row.unmasked_cd);
      normalized.push_back(double(row.unmasked_cd) / row.masked_cd_parts_only);
    }
    r.rows.push_back(std::move(row));
  }
  r.lgd = mean_of(lgd);
  r.with_parts = mean_of(with_parts);
  r.gd_on_pairs_with_parts = mean_of(gd_with_parts);
  r.with_parts_normalized = mean_of(normalized);
  r.lgd_score = round_score(r.lgd);
  r.with_parts_score = round_score(r.with_parts);
  r.gd_on_pairs_with_parts_score = round_score(r.gd_on_pairs_with_parts);
  r.with_parts_normalized_score = round_score(r.with_parts_normalized, 1.0);
  return r;
}

LgdAverages changeit3d_lgd_average(const std::vector<LgdClassResult>& classes) {
  LgdAverages a;
  double s[4] = {0, 0, 0, 0};
  for (const auto& c : classes) {
    if (c.active > 0) {
      s[0] += c.active * c.lgd_score;
      a.active += c.active;
    }
    if (c.active_with_parts > 0) {
      s[1] += c.active_with_parts * c.with_parts_score;
      s[2] += c.active_with_parts * c.gd_on_pairs_with_parts_score;
      s[3] += c.active_with_parts * c.with_parts_normalized_score;
      a.active_with_parts += c.active_with_parts;
    }
  }
  a.without_parts = a.active > 0 ? round_score(s[0] / a.active, 1.0) : kNaN;
  for (int k = 1; k < 4; ++k) {
    double v = a.active_with_parts > 0 ? round_score(s[k] / a.active_with_parts, 1.0) : kNaN;
    (k == 1 ? a.with_parts : k == 2 ? a.gd_on_pairs_with_parts : a.with_parts_normalized) = v;
  }
  return a;
}

io::Coords changeit3d_part_predictor_input(const io::Coords& shapetalk_points) {
  io::Coords swapped(shapetalk_points.rows(), 3);
  swapped.col(0) = shapetalk_points.col(0);
  swapped.col(1) = shapetalk_points.col(2);
  swapped.col(2) = shapetalk_points.col(1);
  return model::center_in_unit_sphere(swapped);
}

std::vector<int> changeit3d_predict_parts(const model::PointNetSeg& predictor, const io::Coords& shapetalk_points) {
  return predictor.forward(changeit3d_part_predictor_input(shapetalk_points)).labels;
}

OutsidePartChamfer chamfer_outside_parts(const io::Coords& a, const std::vector<int>& labels_a, const io::Coords& b,
                                         const std::vector<int>& labels_b, const std::vector<int>& part_labels) {
  if (labels_a.size() != size_t(a.rows()) || labels_b.size() != size_t(b.rows()))
    throw InputError("l-GD", "need one part label per point of each cloud");
  auto keep = [&](const std::vector<int>& labels) {
    std::vector<int> idx;
    for (size_t i = 0; i < labels.size(); ++i)
      if (std::find(part_labels.begin(), part_labels.end(), labels[i]) == part_labels.end())
        idx.push_back(static_cast<int>(i));
    return idx;
  };
  auto ia = keep(labels_a), ib = keep(labels_b);
  OutsidePartChamfer r;
  r.kept_a = static_cast<int>(ia.size());
  r.kept_b = static_cast<int>(ib.size());
  r.chamfer = (ia.empty() || ib.empty()) ? kNaN : double(chamfer_distance(gather_rows(a, ia), gather_rows(b, ib)));
  return r;
}

PaperLgdResult paper_lgd(const model::PointNetSeg& segmenter, const std::string& category,
                         const std::vector<int>& part_labels, const io::Coords& source, const io::Coords& edited) {
  PaperLgdResult r;
  r.labels_source = segment::segment_pointcloud(segmenter, category, geometry::shapetalk_to_pointe(source)).labels;
  r.labels_edited = segment::segment_pointcloud(segmenter, category, geometry::shapetalk_to_pointe(edited)).labels;
  r.outside = chamfer_outside_parts(source, r.labels_source, edited, r.labels_edited, part_labels);
  return r;
}

}  // namespace bpc::metrics
