// Oracle tests: the ShapeTalk PointNet classifier (center_in_unit_sphere input,
// logits, probabilities, FPD hooks), Class Distortion and FPD against the real
// changeit3d code (fixtures/metrics, docs/fidelity.md). Sizes, pairs, sets and the
// class map come from the fixture files.
#include <gtest/gtest.h>

#include "blendedpc/metrics/class_distortion.hpp"
#include "blendedpc/metrics/fpd.hpp"
#include "blendedpc/model/shape_classifier.hpp"
#include "metrics_test_util.hpp"

namespace {

using namespace bpc::metrics;
using namespace bpc::model;
using namespace bpc::metrics::test;
using bpc::weights::SafeTensorsFile;

// class names by index from fixture.json config.classifier.class_name_to_idx
std::vector<std::string> fixture_class_names(const nlohmann::json& cfg) {
  const auto& m = cfg.at("classifier").at("class_name_to_idx");
  std::vector<std::string> names(m.size());
  for (auto it = m.begin(); it != m.end(); ++it) names.at(it.value().get<size_t>()) = it.key();
  return names;
}

std::vector<float> row_of(const bpc::weights::FloatTensor& t, int64_t r) {
  const int64_t w = t.numel() / t.dim(0);
  return std::vector<float>(t.data + r * w, t.data + (r + 1) * w);
}
template <typename V>
std::vector<float> vec(const V& v) {
  return std::vector<float>(v.data(), v.data() + v.size());
}

struct ClassifierFixture : ::testing::Test {
  void SetUp() override {
    if (!std::filesystem::is_directory(metrics_dir())) GTEST_SKIP() << "not present: " << metrics_dir();
    cases = SafeTensorsFile::open(metrics_dir() / "cases.safetensors");
    cfg = read_json(metrics_dir() / "fixture.json").at("config");
    clf = std::make_unique<ShapeClassifier>(
        ShapeClassifier::load(metrics_dir() / "model.safetensors", ShapeClassifierLoadOptions{.require_kind = false}));
  }
  std::shared_ptr<SafeTensorsFile> cases;
  nlohmann::json cfg;
  std::unique_ptr<ShapeClassifier> clf;
};

TEST_F(ClassifierFixture, InputLogitsProbabilitiesAndHooksMatchPointcloudClassifier) {
  const int64_t n_clouds = cases->info("clf.input").shape.at(0);
  ASSERT_EQ(clf->n_classes(), cases->info("clf.logits").shape.at(1));
  auto logits = cases->floats("clf.logits"), probs = cases->floats("clf.probs");
  auto fm = cases->floats("clf.feat_maxpool"), f1 = cases->floats("clf.feat_fc1"), f2 = cases->floats("clf.feat_fc2");
  std::vector<float> g_in, r_in, g_lo, r_lo, g_pr, r_pr, g_m, r_m, g_1, r_1, g_2, r_2;
  auto app = [](std::vector<float>& d, const std::vector<float>& s) { d.insert(d.end(), s.begin(), s.end()); };
  for (int64_t i = 0; i < n_clouds; ++i) {
    auto input = center_in_unit_sphere(cloud_at(*cases, "clouds", i));
    app(g_in, vec(input));
    app(r_in, vec(cloud_at(*cases, "clf.input", i)));
    auto out = clf->forward(cloud_at(*cases, "clf.input", i));
    app(g_lo, vec(out.logits));
    app(r_lo, row_of(logits, i));
    app(g_pr, vec(out.probs));
    app(r_pr, row_of(probs, i));
    app(g_m, vec(out.feat_maxpool));
    app(r_m, row_of(fm, i));
    app(g_1, vec(out.feat_fc1));
    app(r_1, row_of(f1, i));
    app(g_2, vec(out.feat_fc2));
    app(r_2, row_of(f2, i));
  }
  expect_abs("clf.input (center_in_unit_sphere)", g_in, r_in, 1e-6);
  size_t bits = 0;
  for (size_t i = 0; i < g_in.size(); ++i) bits += g_in[i] != r_in[i];
  std::printf("[ exact ] clf.input values differing in any bit: %zu of %zu\n", bits, g_in.size());
  expect_abs("clf.logits", g_lo, r_lo, 1e-4);
  expect_abs("clf.probs", g_pr, r_pr, 1e-5);
  expect_abs("clf.feat_maxpool", g_m, r_m, 1e-4);
  expect_abs("clf.feat_fc1", g_1, r_1, 1e-4);
  expect_abs("clf.feat_fc2", g_2, r_2, 1e-4);
}

TEST_F(ClassifierFixture, ClassDistortionPerPairPerClassAndWeightedScore) {
  const auto names = fixture_class_names(cfg);
  ASSERT_EQ(static_cast<int>(names.size()), clf->n_classes());
  // gt labels = class_name_to_idx[class of cloud]
  auto gt = cases->ints("clf.gt_labels");
  const auto& clouds = cfg.at("clouds");
  for (size_t i = 0; i < gt.size(); ++i) EXPECT_EQ(names.at(gt[i]), clouds.at(i).at("class").get<std::string>());

  auto pa = cases->ints("cd.pair_a"), pb = cases->ints("cd.pair_b");
  auto stored = cases->floats("clf.probs");
  auto stored_row = [&](int64_t i) {
    auto v = row_of(stored, i);
    return Eigen::VectorXf(Eigen::Map<const Eigen::VectorXf>(v.data(), Eigen::Index(v.size())));
  };
  std::vector<std::string> classes;
  std::vector<Eigen::VectorXf> ps, pe, ss, se;
  for (size_t p = 0; p < pa.size(); ++p) {
    classes.push_back(clouds.at(pa[p]).at("class").get<std::string>());
    ps.push_back(clf->classify(cloud_at(*cases, "clouds", pa[p])).probs);
    pe.push_back(clf->classify(cloud_at(*cases, "clouds", pb[p])).probs);
    ss.push_back(stored_row(pa[p]));
    se.push_back(stored_row(pb[p]));
  }
  auto ref_pp = cases->floats("cd.per_pair");
  const std::vector<float> ref_per_pair(ref_pp.data, ref_pp.data + ref_pp.numel());
  auto vcd = read_json(metrics_dir() / "fixture.json").at("values").at("cd");

  // The metric itself, on the stored (upstream) probabilities: rel 1e-5.
  auto r = class_distortion(classes, ss, se, names);
  expect_rel("cd.per_pair (stored probs)", r.per_pair, ref_per_pair, 1e-5, 1e-9);
  expect_rel("cd.per_class (stored probs)", r.per_class, cases->doubles("cd.per_class"), 1e-5, 1e-9);
  expect_rel("cd.score (stored probs)", std::vector<double>{r.score}, cases->doubles("cd.score"), 1e-5);
  EXPECT_EQ(r.classes, vcd.at("classes").get<std::vector<std::string>>());
  for (size_t k = 0; k < r.classes.size(); ++k)
    EXPECT_NEAR(r.per_class[k], vcd.at("per_class").at(r.classes[k]).get<double>(), 1e-5 * r.per_class[k] + 1e-9);

  // End to end through our float32 classifier: a difference of two
  // probabilities, each within the probabilities' abs 1e-5.
  auto e = class_distortion(classes, ps, pe, names);
  expect_abs("cd.per_pair (end to end)", e.per_pair, ref_per_pair, 2e-5);
  expect_abs("cd.score (end to end)", std::vector<double>{e.score}, cases->doubles("cd.score"), 2e-5);
  std::printf("[ value ] Class Distortion = %.7f end to end, %.7f from stored probs (reference %.7f)\n", e.score,
              r.score, cases->doubles("cd.score").at(0));
}

TEST_F(ClassifierFixture, ClassDistortionRejectsAClassUnknownToTheClassifier) {
  Eigen::VectorXf p = Eigen::VectorXf::Constant(clf->n_classes(), 1.0f / clf->n_classes());
  EXPECT_THROW(class_distortion({"spaceship"}, {p}, {p}, fixture_class_names(cfg)), bpc::InputError);
}

TEST_F(ClassifierFixture, FpdThroughTheClassifierMatchesCalculateFpd) {
  auto set_a = cases->ints("fpd_clf.set_a"), set_b = cases->ints("fpd_clf.set_b");
  std::vector<bpc::io::Coords> ca, cb;
  for (auto i : set_a) ca.push_back(cloud_at(*cases, "clouds", i));
  for (auto i : set_b) cb.push_back(cloud_at(*cases, "clouds", i));
  auto fa = fc2_features(*clf, ca), fb = fc2_features(*clf, cb);
  auto rfa = cases->floats("fpd_clf.feat_a"), rfb = cases->floats("fpd_clf.feat_b");
  expect_abs("fpd_clf.feat_a", vec(fa), std::vector<float>(rfa.data, rfa.data + rfa.numel()), 1e-4);
  expect_abs("fpd_clf.feat_b", vec(fb), std::vector<float>(rfb.data, rfb.data + rfb.numel()), 1e-4);
  auto sa = activation_statistics(fa), sb = activation_statistics(fb);
  auto rmu_a = cases->floats("fpd_clf.mu_a");
  expect_abs("fpd_clf.mu_a", vec(sa.mu), std::vector<float>(rmu_a.data, rmu_a.data + rmu_a.numel()), 1e-4);
  Eigen::VectorXd da = sa.sigma.diagonal(), db = sb.sigma.diagonal();
  expect_rel("fpd_clf.sigma_a_diag", std::vector<double>(da.data(), da.data() + da.size()),
             cases->doubles("fpd_clf.sigma_a_diag"), 1e-3, 1e-6);
  expect_rel("fpd_clf.sigma_b_diag", std::vector<double>(db.data(), db.data() + db.size()),
             cases->doubles("fpd_clf.sigma_b_diag"), 1e-3, 1e-6);
  auto end_to_end = fpd(*clf, ca, cb);
  expect_rel("fpd_clf.fpd (end to end, float32 features)", std::vector<double>{end_to_end.fpd},
             cases->doubles("fpd_clf.fpd"), 1e-4);
  // From the stored (reference) features: only the eigenvalue formula differs.
  RowMatrixF sfa = Eigen::Map<const RowMatrixF>(rfa.data, rfa.dim(0), rfa.dim(1));
  RowMatrixF sfb = Eigen::Map<const RowMatrixF>(rfb.data, rfb.dim(0), rfb.dim(1));
  auto from_feats = frechet_distance(activation_statistics(sfa), activation_statistics(sfb));
  expect_rel("fpd_clf.fpd (from stored features)", std::vector<double>{from_feats.fpd}, cases->doubles("fpd_clf.fpd"),
             1e-5);
  EXPECT_FALSE(from_feats.eps_retry);
}

// fpd_rand / fpd_singular: statistics from the stored features, FPD from the
// stored mu / sigma.
void check_fpd_case(const SafeTensorsFile& f, const std::string& c, double fpd_rel) {
  auto fa = f.floats(c + ".feat_a"), fb = f.floats(c + ".feat_b");
  RowMatrixF ma = Eigen::Map<const RowMatrixF>(fa.data, fa.dim(0), fa.dim(1));
  RowMatrixF mb = Eigen::Map<const RowMatrixF>(fb.data, fb.dim(0), fb.dim(1));
  auto sa = activation_statistics(ma), sb = activation_statistics(mb);
  auto rmu_a = f.floats(c + ".mu_a"), rmu_b = f.floats(c + ".mu_b");
  expect_rel(c + ".mu_a", vec(sa.mu), std::vector<float>(rmu_a.data, rmu_a.data + rmu_a.numel()), 1e-6, 1e-7);
  expect_rel(c + ".mu_b", vec(sb.mu), std::vector<float>(rmu_b.data, rmu_b.data + rmu_b.numel()), 1e-6, 1e-7);
  Eigen::MatrixXd rsa = Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
      f.doubles(c + ".sigma_a").data(), sa.sigma.rows(), sa.sigma.cols());
  Eigen::MatrixXd rsb = Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
      f.doubles(c + ".sigma_b").data(), sb.sigma.rows(), sb.sigma.cols());
  expect_abs(c + ".sigma_a", std::vector<double>(sa.sigma.data(), sa.sigma.data() + sa.sigma.size()),
             std::vector<double>(rsa.data(), rsa.data() + rsa.size()), 1e-9 * std::max(1.0, rsa.cwiseAbs().maxCoeff()));
  expect_abs(c + ".sigma_b", std::vector<double>(sb.sigma.data(), sb.sigma.data() + sb.sigma.size()),
             std::vector<double>(rsb.data(), rsb.data() + rsb.size()), 1e-9 * std::max(1.0, rsb.cwiseAbs().maxCoeff()));
  Eigen::VectorXf mua = Eigen::Map<const Eigen::VectorXf>(rmu_a.data, rmu_a.numel());
  Eigen::VectorXf mub = Eigen::Map<const Eigen::VectorXf>(rmu_b.data, rmu_b.numel());
  auto r = frechet_distance(mua, rsa, mub, rsb);
  expect_rel(c + ".mean_term", std::vector<double>{r.mean_term}, f.doubles(c + ".mean_term"), 1e-7);
  expect_rel(c + ".fpd (stored mu/sigma)", std::vector<double>{r.fpd}, f.doubles(c + ".fpd"), fpd_rel);
  auto r2 = frechet_distance(sa, sb);
  expect_rel(c + ".fpd (from features)", std::vector<double>{r2.fpd}, f.doubles(c + ".fpd"), 1e-5);
}

TEST(FpdOracle, FullRankRandomFeatures) {
  BPC_REQUIRE_DIR(metrics_dir());
  auto f = SafeTensorsFile::open(metrics_dir() / "cases.safetensors");
  check_fpd_case(*f, "fpd_rand", 1e-7);
}

TEST(FpdOracle, RankDeficientCovariancesStayFiniteWithoutTheEpsRetry) {
  BPC_REQUIRE_DIR(metrics_dir());
  auto f = SafeTensorsFile::open(metrics_dir() / "cases.safetensors");
  check_fpd_case(*f, "fpd_singular", 1e-7);
}

}  // namespace
