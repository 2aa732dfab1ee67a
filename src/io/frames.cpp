#include "blendedpc/io/frames.hpp"

#include <cmath>

#include "blendedpc/core/error.hpp"

namespace bpc::io {

// P = (-z, x, y): permute to (z, x, y), then negate x; point_e/util/point_cloud.py load_shapetalk
Coords shapetalk_to_pointe(const Coords& s) {
  Coords p(s.rows(), 3);
  p.col(0) = -s.col(2);
  p.col(1) = s.col(0);
  p.col(2) = s.col(1);
  return p;
}

// S = (P_y, P_z, -P_x): negate x, then columns (1, 2, 0); point_cloud.py segment_pointcloud
Coords pointe_to_shapetalk(const Coords& p) {
  Coords s(p.rows(), 3);
  s.col(0) = p.col(1);
  s.col(1) = p.col(2);
  s.col(2) = -p.col(0);
  return s;
}

Coords Normalization::apply(const Coords& p) const {
  Coords q = p.rowwise() - center.transpose();
  q *= scale;
  return q;
}

Coords Normalization::invert(const Coords& q) const {
  Coords p = q / scale;
  p.rowwise() += center.transpose();
  return p;
}

void bounding_box(const Coords& coords, Eigen::Vector3f* min, Eigen::Vector3f* max) {
  if (coords.rows() == 0) throw InputError("bounding_box", "point cloud is empty");
  *min = coords.colwise().minCoeff().transpose();
  *max = coords.colwise().maxCoeff().transpose();
}

Normalization unit_sphere_normalization(const Coords& coords, Centering centering) {
  if (coords.rows() == 0) throw InputError("normalization", "point cloud is empty");
  Normalization n;
  if (centering == Centering::Mean) {
    // mean in double: the float sum of 16k points drifts in the 4th digit
    n.center = coords.cast<double>().colwise().mean().transpose().cast<float>();
  } else {
    Eigen::Vector3f lo, hi;
    bounding_box(coords, &lo, &hi);
    n.center = (lo + hi) * 0.5f;
  }
  const float max_norm = (coords.rowwise() - n.center.transpose()).rowwise().norm().maxCoeff();
  n.scale = (max_norm > 0 && std::isfinite(max_norm)) ? 1.0f / max_norm : 1.0f;
  return n;
}

}  // namespace bpc::io
