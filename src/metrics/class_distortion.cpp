// No FMA contraction: upstream (numpy / torch CPU) rounds every product.
#pragma GCC optimize("fp-contract=off")
#include "blendedpc/metrics/class_distortion.hpp"

#include <cmath>

#include "blendedpc/core/error.hpp"

namespace bpc::metrics {

ClassDistortionResult class_distortion(const std::vector<std::string>& gt_classes,
                                       const std::vector<Eigen::VectorXf>& probs_source,
                                       const std::vector<Eigen::VectorXf>& probs_edited,
                                       const std::vector<std::string>& class_names) {
  const size_t n = gt_classes.size();
  if (probs_source.size() != n || probs_edited.size() != n)
    throw InputError("class distortion", "need one probability vector per pair for source and edited (" +
                                             std::to_string(n) + " pairs)");
  if (n == 0) throw InputError("class distortion", "no pairs");
  ClassDistortionResult r;
  std::vector<int> pair_class(n);
  for (size_t i = 0; i < n; ++i) {
    int y = -1;
    for (size_t c = 0; c < class_names.size(); ++c)
      if (class_names[c] == gt_classes[i]) y = static_cast<int>(c);
    if (y < 0)
      throw InputError("class distortion", "the classifier was not trained on class '" + gt_classes[i] +
                                               "' (it knows " + std::to_string(class_names.size()) + " classes)");
    if (probs_source[i].size() != Eigen::Index(class_names.size()) ||
        probs_edited[i].size() != Eigen::Index(class_names.size()))
      throw InputError("class distortion", "pair " + std::to_string(i) + ": probability vectors must have " +
                                               std::to_string(class_names.size()) + " entries");
    r.per_pair.push_back(std::fabs(probs_edited[i][y] - probs_source[i][y]));
    size_t k = 0;
    while (k < r.classes.size() && r.classes[k] != gt_classes[i]) ++k;
    if (k == r.classes.size()) {
      r.classes.push_back(gt_classes[i]);
      r.pairs_per_class.push_back(0);
    }
    ++r.pairs_per_class[k];
    pair_class[i] = static_cast<int>(k);
  }
  r.per_class.assign(r.classes.size(), 0.0);
  for (size_t i = 0; i < n; ++i) r.per_class[pair_class[i]] += r.per_pair[i];
  double total = 0;
  for (size_t k = 0; k < r.classes.size(); ++k) {
    // .mean().item() of a float32 tensor
    r.per_class[k] = double(static_cast<float>(r.per_class[k] / r.pairs_per_class[k]));
    total += r.per_class[k] * r.pairs_per_class[k];
  }
  r.score = total / double(n);
  return r;
}

}  // namespace bpc::metrics
