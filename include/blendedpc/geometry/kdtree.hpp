#pragma once
// A small static 3-D kd-tree for nearest-neighbour label transfer (BlendedPC
// add_labels uses scipy's KDTree; this plays the same role). Built once over a
// cloud; queries are exact nearest neighbours in squared Euclidean distance.
#include <Eigen/Dense>
#include <cstdint>
#include <vector>

namespace bpc::geometry {

class KdTree3 {
 public:
  // points: N rows of (x, y, z), row-major, copied. N >= 1.
  explicit KdTree3(const Eigen::Matrix<float, Eigen::Dynamic, 3, Eigen::RowMajor>& points);

  // Index of the nearest point to q (ties: the lowest index), and optionally
  // its squared distance.
  int nearest(const Eigen::Vector3f& q, float* dist2 = nullptr) const;
  int size() const { return static_cast<int>(pts_.size() / 3); }

 private:
  struct Node {
    int begin, end;     // range in order_ (leaf) or the split point index (inner)
    int left = -1, right = -1;
    int axis = -1;      // -1 for a leaf
    float split = 0;
  };
  int build(int begin, int end, int depth);
  void search(int node, const float* q, int& best, float& best_d) const;

  std::vector<float> pts_;   // 3 per point, original order
  std::vector<int> order_;   // permutation of point indices
  std::vector<Node> nodes_;
};

}  // namespace bpc::geometry
