// Static 3-D kd-tree: median splits on the widest axis, leaves of <= 8 points.
#include "blendedpc/geometry/kdtree.hpp"

#include <algorithm>
#include <limits>
#include <numeric>

#include "blendedpc/core/error.hpp"

namespace bpc::geometry {

namespace {
constexpr int kLeafSize = 8;
}

KdTree3::KdTree3(const Eigen::Matrix<float, Eigen::Dynamic, 3, Eigen::RowMajor>& points) {
  const int n = static_cast<int>(points.rows());
  if (n < 1) throw InputError("kd-tree", "no points to build from");
  pts_.assign(points.data(), points.data() + size_t(n) * 3);
  order_.resize(n);
  std::iota(order_.begin(), order_.end(), 0);
  nodes_.reserve(size_t(2 * n / kLeafSize + 2));
  build(0, n, 0);
}

int KdTree3::build(int begin, int end, int depth) {
  int id = static_cast<int>(nodes_.size());
  nodes_.push_back(Node{begin, end});
  if (end - begin <= kLeafSize) return id;
  float lo[3], hi[3];
  for (int a = 0; a < 3; ++a) lo[a] = std::numeric_limits<float>::infinity(), hi[a] = -lo[a];
  for (int i = begin; i < end; ++i)
    for (int a = 0; a < 3; ++a) {
      float v = pts_[3 * size_t(order_[i]) + a];
      lo[a] = std::min(lo[a], v);
      hi[a] = std::max(hi[a], v);
    }
  int axis = 0;
  for (int a = 1; a < 3; ++a)
    if (hi[a] - lo[a] > hi[axis] - lo[axis]) axis = a;
  if (!(hi[axis] > lo[axis])) return id;  // all points equal: keep as a leaf
  int mid = begin + (end - begin) / 2;
  std::nth_element(order_.begin() + begin, order_.begin() + mid, order_.begin() + end, [&](int i, int j) {
    return pts_[3 * size_t(i) + axis] < pts_[3 * size_t(j) + axis];
  });
  float split = pts_[3 * size_t(order_[mid]) + axis];
  int left = build(begin, mid, depth + 1);
  int right = build(mid, end, depth + 1);
  nodes_[id].axis = axis;
  nodes_[id].split = split;
  nodes_[id].left = left;
  nodes_[id].right = right;
  return id;
}

void KdTree3::search(int node, const float* q, int& best, float& best_d) const {
  const Node& nd = nodes_[node];
  if (nd.axis < 0) {
    for (int i = nd.begin; i < nd.end; ++i) {
      int p = order_[i];
      const float* v = &pts_[3 * size_t(p)];
      float dx = v[0] - q[0], dy = v[1] - q[1], dz = v[2] - q[2];
      float d = dx * dx + dy * dy + dz * dz;
      if (d < best_d || (d == best_d && p < best)) {
        best_d = d;
        best = p;
      }
    }
    return;
  }
  // Left holds coordinates <= split, right >= split (nth_element).
  float diff = q[nd.axis] - nd.split;
  int first = diff <= 0 ? nd.left : nd.right;
  int second = diff <= 0 ? nd.right : nd.left;
  search(first, q, best, best_d);
  if (diff * diff <= best_d) search(second, q, best, best_d);
}

int KdTree3::nearest(const Eigen::Vector3f& q, float* dist2) const {
  int best = -1;
  float best_d = std::numeric_limits<float>::infinity();
  search(0, q.data(), best, best_d);
  if (dist2) *dist2 = best_d;
  return best;
}

}  // namespace bpc::geometry
