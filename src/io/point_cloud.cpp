#include "blendedpc/io/point_cloud.hpp"

#include <cmath>

#include "blendedpc/core/error.hpp"

namespace bpc::io {

void validate(const PointCloud& cloud, const std::string& subject) {
  const int64_t n = cloud.size();
  if (n == 0) throw InputError(subject, "point cloud is empty (expected at least one point)");
  for (int64_t i = 0; i < n; ++i)
    for (int a = 0; a < 3; ++a)
      if (!std::isfinite(cloud.coords(i, a)))
        throw InputError(subject, "point " + std::to_string(i) + " coordinate " + "xyz"[a] +
                                      " is not finite (NaN or Inf)");
  if (cloud.has_rgb() && cloud.rgb.rows() != n)
    throw InputError(subject, "rgb has " + std::to_string(cloud.rgb.rows()) +
                                  " rows, expected one per point (" + std::to_string(n) + ")");
  if (cloud.has_labels() && int64_t(cloud.labels.size()) != n)
    throw InputError(subject, "labels has " + std::to_string(cloud.labels.size()) +
                                  " entries, expected one per point (" + std::to_string(n) + ")");
}

PointCloud subsample(const PointCloud& cloud, const std::vector<int>& indices) {
  PointCloud out;
  const int64_t n = cloud.size();
  const int64_t k = int64_t(indices.size());
  out.coords.resize(k, 3);
  if (cloud.has_rgb()) out.rgb.resize(k, 3);
  if (cloud.has_labels()) out.labels.resize(k);
  for (int64_t j = 0; j < k; ++j) {
    const int i = indices[j];
    if (i < 0 || i >= n)
      throw InputError("subsample", "index " + std::to_string(i) + " out of range [0, " +
                                        std::to_string(n) + ")");
    out.coords.row(j) = cloud.coords.row(i);
    if (cloud.has_rgb()) out.rgb.row(j) = cloud.rgb.row(i);
    if (cloud.has_labels()) out.labels[j] = cloud.labels[i];
  }
  out.label_names = cloud.label_names;
  return out;
}

}  // namespace bpc::io
