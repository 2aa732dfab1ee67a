#pragma once
// The official post-process of BlendedPC's newest run_inference.py
// (point_e/util/point_cloud.py postprocess_blending): every output point
// outside the edited part is replaced by its nearest neighbour (KDTree) in the
// 4096-point FPS input cloud; its other channels are kept. Which points are
// outside the part comes from re-segmenting the output with the category's
// PointNet (EditSession::postprocess), or, for a --mask edit that names no
// part, from the mask (kept_by_base_mask).
#include <vector>

#include "blendedpc/io/point_cloud.hpp"

namespace bpc::edit {

// points: rows 0..n_base-1 are the base stage's (index space of the mask), the
// rest upsampled; an upsampled point takes the mask value of its nearest base
// point. Returns 1 for kept (not edited) points.
std::vector<char> kept_by_base_mask(const io::Coords& points, int n_base, const std::vector<int>& part_indices);

// Each point with kept[i] becomes its nearest point of `input` (ties: the lowest index).
void snap_to_nearest(io::Coords& points, const std::vector<char>& kept, const io::Coords& input);

}  // namespace bpc::edit
