#include "blendedpc/edit/postprocess.hpp"

#include "blendedpc/core/error.hpp"
#include "blendedpc/geometry/kdtree.hpp"

namespace bpc::edit {

std::vector<char> kept_by_base_mask(const io::Coords& points, int n_base, const std::vector<int>& part_indices) {
  const int total = int(points.rows());
  if (n_base < 1 || n_base > total) throw Error("postprocess", "base point count outside the cloud");
  std::vector<char> kept_base(size_t(n_base), 1);
  for (int i : part_indices)
    if (i >= 0 && i < n_base) kept_base[size_t(i)] = 0;
  std::vector<char> kept(static_cast<size_t>(total), 0);
  for (int i = 0; i < n_base; ++i) kept[size_t(i)] = kept_base[size_t(i)];
  if (total > n_base) {
    geometry::KdTree3 base_tree(points.topRows(n_base));
    for (int i = n_base; i < total; ++i)
      kept[size_t(i)] = kept_base[size_t(base_tree.nearest(points.row(i).transpose()))];
  }
  return kept;
}

void snap_to_nearest(io::Coords& points, const std::vector<char>& kept, const io::Coords& input) {
  if (input.rows() < 1) throw Error("postprocess", "no input points to snap to");
  geometry::KdTree3 tree(input);
  for (int i = 0; i < points.rows(); ++i)
    if (kept[size_t(i)]) points.row(i) = input.row(tree.nearest(points.row(i).transpose()));
}

}  // namespace bpc::edit
