#include "blendedpc/geometry/frames.hpp"

#include <cmath>
#include <cstdio>
#include <string>

#include "blendedpc/core/error.hpp"

namespace bpc::geometry {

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
  // In double: float squares overflow from |x| ~ 1.8e19, and a float bbox sum from 1.7e38.
  const Eigen::Matrix<double, Eigen::Dynamic, 3> d = coords.cast<double>();
  Eigen::Vector3d center;
  if (centering == Centering::Mean) {
    center = d.colwise().mean().transpose();  // the float sum of 16k points drifts in the 4th digit
  } else {
    center = (d.colwise().minCoeff() + d.colwise().maxCoeff()).transpose() * 0.5;
  }
  Normalization n;
  n.center = center.cast<float>();
  const double max_norm = (d.rowwise() - n.center.cast<double>().transpose()).rowwise().norm().maxCoeff();
  const double max_abs = d.cwiseAbs().maxCoeff();
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3g", max_abs);
  if (!std::isfinite(max_norm) || max_norm > kMaxExtent || max_abs > kMaxExtent)
    throw InputError("input", std::string("coordinates up to ") + buf + " overflow the normalisation (at most " +
                                  "1e30 is supported); rescale the input");
  if (max_norm == 0) return n;  // one repeated point: scale 1
  if (max_norm < kMinExtent) {
    std::snprintf(buf, sizeof buf, "%.3g", max_norm);
    throw InputError("input", std::string("the points span only ") + buf +
                                  " (at least 1e-30 is supported); rescale the input");
  }
  n.scale = 1.0f / float(max_norm);
  return n;
}

}  // namespace bpc::geometry
