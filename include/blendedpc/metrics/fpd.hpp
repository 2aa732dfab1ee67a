#pragma once
// FPD, Fréchet Point-cloud Distance (ChangeIt3D Test-5, evaluation/fpd.py):
//  * features: the shape classifier's 'fc2' hook, the 256-d output of decoder[3]
//    BEFORE its BatchNorm/ReLU, on center_in_unit_sphere'd clouds;
//  * mu = np.mean(act, axis=0) in float32; sigma = np.cov(act, rowvar=False), float64, unbiased;
//  * FPD = |mu1 - mu2|^2 (summed in float32) + Tr(S1 + S2 - 2 sqrtm(S1 S2)).
// Tr sqrtm(S1 S2) = sum_i sqrt(lambda_i(S1^1/2 S2 S1^1/2)): symmetric eigen-
// decompositions in double (Eigen SelfAdjointEigenSolver) instead of scipy's
// Schur sqrtm; tiny negative eigenvalues (round-off of rank-deficient
// covariances) are clamped to 0, where sqrtm gives an imaginary part upstream drops.
// If the result is not finite, it is retried with S + 1e-6 I (as upstream).
#include <Eigen/Dense>
#include <string>
#include <vector>

#include "blendedpc/io/point_cloud.hpp"
#include "blendedpc/model/shape_classifier.hpp"

namespace bpc::metrics {

struct ActivationStatistics {
  Eigen::VectorXf mu;     // float32 mean, as numpy returns it
  Eigen::MatrixXd sigma;  // unbiased covariance (n - 1), float64
  int n = 0;
};

// act: one row per sample. InputError for fewer than 2 rows (np.cov would be NaN).
ActivationStatistics activation_statistics(const model::RowMatrixF& act);

struct FrechetResult {
  double fpd = 0;
  double mean_term = 0;   // sum((mu1 - mu2)^2) in float32
  double trace_term = 0;  // Tr(S1 + S2 - 2 sqrtm(S1 S2))
  bool eps_retry = false; // the 1e-6 I retry was needed
};

// calculate_frechet_distance(mu1, sigma1, mu2, sigma2, eps=1e-6).
FrechetResult frechet_distance(const Eigen::VectorXf& mu1, const Eigen::MatrixXd& sigma1, const Eigen::VectorXf& mu2,
                               const Eigen::MatrixXd& sigma2, double eps = 1e-6);
FrechetResult frechet_distance(const ActivationStatistics& a, const ActivationStatistics& b, double eps = 1e-6);

// fc2 features of ShapeTalk-frame clouds (classify() each): one row per cloud.
model::RowMatrixF fc2_features(const model::ShapeClassifier& clf, const std::vector<io::Coords>& clouds);

// calculate_fpd(set_a, set_b) end to end: each set at least 2 clouds.
FrechetResult fpd(const model::ShapeClassifier& clf, const std::vector<io::Coords>& set_a, const std::vector<io::Coords>& set_b);

struct FpdPerClassResult {
  std::vector<std::string> classes;   // first-appearance order
  std::vector<double> per_class;      // NaN for a class with fewer than 2 pairs (np.cov undefined)
  std::vector<int> pairs_per_class;
  double score = 0;                   // per-class FPD weighted by class size, over the classes with a value
  int pairs_skipped = 0;              // pairs of classes left out (fewer than 2 pairs)
};

// Test-5's per-class loop from precomputed fc2 features (row i = pair i):
// the ground-truth set vs the edited set of each class, weighted by class size.
// Upstream would turn the whole average into NaN when one class has a single pair;
// here such classes are reported NaN and left out of the average (pairs_skipped).
FpdPerClassResult fpd_per_class(const std::vector<std::string>& gt_classes, const model::RowMatrixF& feat_source,
                                const model::RowMatrixF& feat_edited);

}  // namespace bpc::metrics
