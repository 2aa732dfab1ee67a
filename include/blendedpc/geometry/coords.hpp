#pragma once
// Coords: N×3 float points, row-major (x, y, z per row) - the same Eigen type as
// io::Coords (io/point_cloud.hpp), so a PointCloud's coords pass to geometry as they are.
#include <Eigen/Core>

namespace bpc::geometry {

using Coords = Eigen::Matrix<float, Eigen::Dynamic, 3, Eigen::RowMajor>;

}  // namespace bpc::geometry
