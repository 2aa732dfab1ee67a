// FPD (changeit3d evaluation/fpd.py) with an eigenvalue trace instead of sqrtm.
// No FMA contraction: upstream (numpy / torch CPU) rounds every product.
#pragma GCC optimize("fp-contract=off")
#include "blendedpc/metrics/fpd.hpp"

#include <cmath>
#include <limits>

#include "blendedpc/core/error.hpp"

namespace bpc::metrics {

namespace {

// numpy's pairwise summation of a contiguous float32 array (loops_utils.h.src
// pairwise_sum: 8 accumulators up to 128 elements, halves above).
float pairwise_sum(const float* a, int64_t n) {
  if (n < 8) {
    float res = 0.0f;
    for (int64_t i = 0; i < n; ++i) res += a[i];
    return res;
  }
  if (n <= 128) {
    float r[8];
    for (int j = 0; j < 8; ++j) r[j] = a[j];
    int64_t i = 8;
    for (; i < n - (n % 8); i += 8)
      for (int j = 0; j < 8; ++j) r[j] += a[i + j];
    float res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
    for (; i < n; ++i) res += a[i];
    return res;
  }
  int64_t n2 = n / 2;
  n2 -= n2 % 8;
  return pairwise_sum(a, n2) + pairwise_sum(a + n2, n - n2);
}

// Tr sqrtm(s1 s2) via the eigenvalues of s1^1/2 s2 s1^1/2 (both symmetric PSD).
double trace_sqrt_product(const Eigen::MatrixXd& s1, const Eigen::MatrixXd& s2) {
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> e1(0.5 * (s1 + s1.transpose()));
  if (e1.info() != Eigen::Success) return std::numeric_limits<double>::quiet_NaN();
  Eigen::VectorXd root = e1.eigenvalues().cwiseMax(0.0).cwiseSqrt();
  Eigen::MatrixXd half = e1.eigenvectors() * root.asDiagonal() * e1.eigenvectors().transpose();
  Eigen::MatrixXd m = half * s2 * half;
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> e2(0.5 * (m + m.transpose()), Eigen::EigenvaluesOnly);
  if (e2.info() != Eigen::Success) return std::numeric_limits<double>::quiet_NaN();
  double t = 0;
  for (Eigen::Index i = 0; i < e2.eigenvalues().size(); ++i) t += std::sqrt(std::max(e2.eigenvalues()[i], 0.0));
  return t;
}

}  // namespace

ActivationStatistics activation_statistics(const model::RowMatrixF& act) {
  const Eigen::Index n = act.rows(), d = act.cols();
  if (n < 2)
    throw InputError("FPD", "needs at least 2 samples per set for a covariance (got " + std::to_string(n) + ")");
  ActivationStatistics s;
  s.n = static_cast<int>(n);
  // np.mean(axis=0) of float32: a float32 running sum over rows, then / n.
  s.mu = Eigen::VectorXf::Zero(d);
  for (Eigen::Index i = 0; i < n; ++i)
    for (Eigen::Index j = 0; j < d; ++j) s.mu[j] += act(i, j);
  s.mu /= static_cast<float>(n);
  // np.cov(rowvar=False): float64, centred by the float64 mean, / (n - 1).
  Eigen::MatrixXd x = act.cast<double>();
  Eigen::RowVectorXd avg = x.colwise().mean();
  x.rowwise() -= avg;
  s.sigma = (x.transpose() * x) * (1.0 / double(n - 1));
  return s;
}

FrechetResult frechet_distance(const Eigen::VectorXf& mu1, const Eigen::MatrixXd& sigma1, const Eigen::VectorXf& mu2,
                               const Eigen::MatrixXd& sigma2, double eps) {
  const Eigen::Index d = mu1.size();
  if (mu2.size() != d) throw InputError("FPD", "mean vectors have different lengths");
  if (sigma1.rows() != d || sigma1.cols() != d || sigma2.rows() != d || sigma2.cols() != d)
    throw InputError("FPD", "covariances must be " + std::to_string(d) + " x " + std::to_string(d));
  FrechetResult r;
  std::vector<float> sq(static_cast<size_t>(d));
  for (Eigen::Index i = 0; i < d; ++i) {
    float diff = mu1[i] - mu2[i];
    sq[i] = diff * diff;
  }
  r.mean_term = pairwise_sum(sq.data(), d);  // np.sum(diff**2.0) of float32
  double tr = trace_sqrt_product(sigma1, sigma2);
  if (!std::isfinite(tr)) {
    r.eps_retry = true;
    Eigen::MatrixXd offset = Eigen::MatrixXd::Identity(d, d) * eps;
    tr = trace_sqrt_product(sigma1 + offset, sigma2 + offset);
  }
  r.trace_term = sigma1.trace() + sigma2.trace() - 2.0 * tr;
  r.fpd = r.mean_term + r.trace_term;
  return r;
}

FrechetResult frechet_distance(const ActivationStatistics& a, const ActivationStatistics& b, double eps) {
  return frechet_distance(a.mu, a.sigma, b.mu, b.sigma, eps);
}

model::RowMatrixF fc2_features(const model::ShapeClassifier& clf, const std::vector<io::Coords>& clouds) {
  model::RowMatrixF f(static_cast<Eigen::Index>(clouds.size()), 256);
  for (size_t i = 0; i < clouds.size(); ++i) f.row(static_cast<Eigen::Index>(i)) = clf.classify(clouds[i]).feat_fc2.transpose();
  return f;
}

FrechetResult fpd(const model::ShapeClassifier& clf, const std::vector<io::Coords>& set_a, const std::vector<io::Coords>& set_b) {
  auto sa = activation_statistics(fc2_features(clf, set_a));
  auto sb = activation_statistics(fc2_features(clf, set_b));
  return frechet_distance(sa, sb);
}

FpdPerClassResult fpd_per_class(const std::vector<std::string>& gt_classes, const model::RowMatrixF& feat_source,
                                const model::RowMatrixF& feat_edited) {
  const size_t n = gt_classes.size();
  if (size_t(feat_source.rows()) != n || size_t(feat_edited.rows()) != n || feat_source.cols() != feat_edited.cols())
    throw InputError("FPD", "need one feature row per pair for source and edited");
  FpdPerClassResult r;
  std::vector<std::vector<Eigen::Index>> rows;
  for (size_t i = 0; i < n; ++i) {
    size_t k = 0;
    while (k < r.classes.size() && r.classes[k] != gt_classes[i]) ++k;
    if (k == r.classes.size()) {
      r.classes.push_back(gt_classes[i]);
      rows.emplace_back();
    }
    rows[k].push_back(static_cast<Eigen::Index>(i));
  }
  double total = 0;
  int counted = 0;
  for (size_t k = 0; k < r.classes.size(); ++k) {
    const int m = static_cast<int>(rows[k].size());
    r.pairs_per_class.push_back(m);
    if (m < 2) {
      r.per_class.push_back(std::numeric_limits<double>::quiet_NaN());
      r.pairs_skipped += m;
      continue;
    }
    model::RowMatrixF fa(m, feat_source.cols()), fb(m, feat_edited.cols());
    for (int i = 0; i < m; ++i) {
      fa.row(i) = feat_source.row(rows[k][i]);
      fb.row(i) = feat_edited.row(rows[k][i]);
    }
    double v = frechet_distance(activation_statistics(fa), activation_statistics(fb)).fpd;
    r.per_class.push_back(v);
    total += v * m;
    counted += m;
  }
  r.score = counted > 0 ? total / counted : std::numeric_limits<double>::quiet_NaN();
  return r;
}

}  // namespace bpc::metrics
