#pragma once
// Class Distortion (ChangeIt3D Test-3, evaluation/generic_metrics.py
// difference_in_probability): for each (source, edited) pair with
// ground-truth (source) class y, |p(y | edited) - p(y | source)| under the
// ShapeTalk shape classifier (shape_classifier.hpp); per class the mean over its
// pairs (classes in first-appearance order, like pandas unique()); overall the
// per-class means weighted by pair counts. Not to be confused with Chamfer (CD).
#include <Eigen/Dense>
#include <string>
#include <vector>

namespace bpc::metrics {

struct ClassDistortionResult {
  std::vector<float> per_pair;        // |p_edited[y] - p_source[y]| (float32, as torch)
  std::vector<std::string> classes;   // first-appearance order
  std::vector<double> per_class;      // torch float32 mean per class, as a Python float
  std::vector<int> pairs_per_class;
  double score = 0;                   // sum_c per_class[c] * pairs[c] / total pairs
};

// gt_classes[i] names pair i's class; probs_* are softmax outputs (one vector
// per pair, all of class_names.size() entries). InputError when a class is not
// in class_names ("the classifier was not trained on ..."), as upstream raises,
// or when the sizes disagree.
ClassDistortionResult class_distortion(const std::vector<std::string>& gt_classes,
                                       const std::vector<Eigen::VectorXf>& probs_source,
                                       const std::vector<Eigen::VectorXf>& probs_edited,
                                       const std::vector<std::string>& class_names);

}  // namespace bpc::metrics
