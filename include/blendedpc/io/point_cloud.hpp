#pragma once
// PointCloud: the in-memory point set every module passes around.
//   coords  N×3 float, row-major (x, y, z per row), in the frame of the file it came from
//   rgb     optional N×3 float colours in 0..1 (uchar files are divided by 255 on read,
//           writers store round(rgb * 255))
//   labels  optional N per-point integer labels (a PLY/PCD `label` property, the XYZ label
//           column, or the OBJ group index of the face a sample came from)
//   label_names  optional names for label values (OBJ `g`/`o` group names: label i is
//           label_names[i]); empty when the file gives no names
// See also: read.hpp (readers), frames.hpp (axis maps, normalisation), fps.hpp.
#include <Eigen/Core>

#include <cstdint>
#include <string>
#include <vector>

namespace bpc::io {

using Coords = Eigen::Matrix<float, Eigen::Dynamic, 3, Eigen::RowMajor>;
using Colors = Eigen::Matrix<float, Eigen::Dynamic, 3, Eigen::RowMajor>;

struct PointCloud {
  Coords coords;
  Colors rgb;                            // 0 rows when absent
  std::vector<int32_t> labels;           // empty when absent
  std::vector<std::string> label_names;  // empty when the file names no labels

  int64_t size() const { return coords.rows(); }
  bool has_rgb() const { return rgb.rows() > 0; }
  bool has_labels() const { return !labels.empty(); }
};

// Throws bpc::InputError(subject, ...) when the cloud is empty, a coordinate is NaN/Inf,
// or rgb/labels do not have one entry per point. `subject` is usually the file name.
void validate(const PointCloud& cloud, const std::string& subject);

// The points at `indices` (in that order), with their colours and labels; names are kept.
// Throws bpc::InputError when an index is out of range.
PointCloud subsample(const PointCloud& cloud, const std::vector<int>& indices);

}  // namespace bpc::io
