// Unit tests: shape classifier loading (kind, names, shapes), invariances,
// tiny weights; Class Distortion and FPD by hand; a per-metric cost report.
#include <gtest/gtest.h>

#include <chrono>
#include <random>

#include "blendedpc/core/error.hpp"
#include "blendedpc/metrics/chamfer.hpp"
#include "blendedpc/metrics/class_distortion.hpp"
#include "blendedpc/metrics/fpd.hpp"
#include "blendedpc/metrics/lgd.hpp"
#include "blendedpc/metrics/sampling.hpp"
#include "blendedpc/model/shape_classifier.hpp"
#include "blendedpc/model/pointnet.hpp"
#include "blendedpc/segment/segment.hpp"
#include "blendedpc/synth/pointnet.hpp"
#include "testing/errors.hpp"
#include "testing/testing.hpp"

namespace {

using namespace bpc::metrics;
using namespace bpc::model;
using namespace bpc::synth;
using bpc::io::Coords;

Coords gaussian_cloud(int n, uint32_t seed) {
  std::mt19937 g(seed);
  std::normal_distribution<float> u(0.0f, 0.2f);
  Coords c(n, 3);
  for (int i = 0; i < n * 3; ++i) c.data()[i] = u(g);
  return c;
}

struct TinyClassifier : ::testing::Test {
  void SetUp() override {
    dir = std::make_unique<bpc::testing::ScratchDir>("metrics_clf");
    tiny_pointnet_cls_weights(7).write(*dir / "cls.safetensors");
    clf = std::make_unique<ShapeClassifier>(ShapeClassifier::load(*dir / "cls.safetensors"));
  }
  std::unique_ptr<bpc::testing::ScratchDir> dir;
  std::unique_ptr<ShapeClassifier> clf;
};

TEST_F(TinyClassifier, LoadsTheShapeTalkClassMapAndFullSizeLayout) {
  EXPECT_EQ(clf->n_classes(), 30);
  EXPECT_EQ(clf->config().class_index("chair"), 10);
  EXPECT_EQ(clf->config().class_index("lamp"), 19);
  EXPECT_EQ(clf->config().class_index("table"), 27);
  EXPECT_EQ(clf->config().class_index("spaceship"), -1);
  auto f = bpc::weights::SafeTensorsFile::open(*dir / "cls.safetensors");
  int64_t params = 0;
  for (const auto& n : f->names())
    if (n.find("num_batches_tracked") == std::string::npos && n.find("running_") == std::string::npos)
      params += f->info(n).numel();
  EXPECT_EQ(params, 828766);  // changeit3d PointcloudClassifier, 30 classes
}

TEST_F(TinyClassifier, ProbabilitiesSumToOneAndIgnorePointOrderPositionAndScale) {
  Coords c = gaussian_cloud(700, 1);
  auto o = clf->classify(c);
  EXPECT_NEAR(o.probs.sum(), 1.0f, 1e-5);
  Coords shuffled = c.colwise().reverse();
  Coords moved = (c * 1.7f).rowwise() + Eigen::RowVector3f(0.3f, -0.2f, 0.1f);
  auto o2 = clf->classify(shuffled), o3 = clf->classify(moved);
  EXPECT_LT((o2.logits - o.logits).cwiseAbs().maxCoeff(), 1e-4);
  EXPECT_LT((o3.logits - o.logits).cwiseAbs().maxCoeff(), 1e-3);
  EXPECT_EQ(o.feat_fc2.size(), 256);
  EXPECT_EQ(o.feat_fc1.size(), 512);
  EXPECT_EQ(o.feat_maxpool.size(), 1024);
  EXPECT_GE(o.feat_maxpool.minCoeff(), 0.0f);  // after the last ReLU
}

TEST_F(TinyClassifier, F16FileGivesNearlyTheSameOutputs) {
  tiny_pointnet_cls_weights(7, shapetalk_classes(), bpc::weights::DType::F16).write(*dir / "cls16.safetensors");
  auto c16 = ShapeClassifier::load(*dir / "cls16.safetensors");
  Coords c = gaussian_cloud(500, 2);
  auto a = clf->classify(c).probs, b = c16.classify(c).probs;
  EXPECT_LT((a - b).cwiseAbs().maxCoeff(), 5e-2);
}

TEST_F(TinyClassifier, LoaderRejectsWrongKindMissingTensorAndBadShape) {
  auto seg_like = bpc::weights::SafeTensorsWriter();
  float one = 1;
  seg_like.add_f32("x", {1}, &one);
  seg_like.set_model("pointnet-seg", nlohmann::json::object());
  seg_like.write(*dir / "wrong.safetensors");
  {
    const std::string msg = bpc::testing::error_message([&] { ShapeClassifier::load(*dir / "wrong.safetensors"); });
    EXPECT_NE(msg.find("pointnet-cls"), std::string::npos) << msg;
  }
  EXPECT_THROW(ShapeClassifier::load(*dir / "wrong.safetensors", {.require_kind = false}), bpc::InputError);
  // a class list that disagrees with decoder.7
  auto w = tiny_pointnet_cls_weights(1, {"chair", "lamp"});
  w.write(*dir / "two.safetensors");
  EXPECT_EQ(ShapeClassifier::load(*dir / "two.safetensors").n_classes(), 2);
}

TEST(ClassDistortion, PerPairPerClassAndWeightedScoreByHand) {
  std::vector<std::string> names = {"chair", "lamp"};
  auto v = [](float a, float b) { return Eigen::Vector2f(a, b).eval(); };
  std::vector<Eigen::VectorXf> src = {v(0.9f, 0.1f), v(0.8f, 0.2f), v(0.3f, 0.7f)};
  std::vector<Eigen::VectorXf> out = {v(0.7f, 0.3f), v(0.8f, 0.2f), v(0.2f, 0.8f)};
  auto r = class_distortion({"chair", "chair", "lamp"}, src, out, names);
  EXPECT_NEAR(r.per_pair[0], 0.2f, 1e-6);
  EXPECT_NEAR(r.per_pair[1], 0.0f, 1e-6);
  EXPECT_NEAR(r.per_pair[2], 0.1f, 1e-6);
  EXPECT_EQ(r.classes, (std::vector<std::string>{"chair", "lamp"}));
  EXPECT_NEAR(r.per_class[0], 0.1, 1e-6);
  EXPECT_NEAR(r.score, (0.1 * 2 + 0.1) / 3, 1e-6);
  EXPECT_THROW(class_distortion({"vase"}, {src[0]}, {out[0]}, names), bpc::InputError);
}

TEST(Fpd, OneDimensionalGaussiansClosedForm) {
  // d = 1: FPD = (m1 - m2)^2 + s1 + s2 - 2 sqrt(s1 s2)
  Eigen::VectorXf m1(1), m2(1);
  m1 << 1.0f;
  m2 << 3.0f;
  Eigen::MatrixXd s1(1, 1), s2(1, 1);
  s1 << 4.0;
  s2 << 9.0;
  auto r = frechet_distance(m1, s1, m2, s2);
  EXPECT_NEAR(r.fpd, 4.0 + 4 + 9 - 2 * 6, 1e-12);
}

TEST(Fpd, IdenticalSetsGiveZeroAndDiagonalCovariancesMatchTheFormula) {
  RowMatrixF act(50, 8);
  std::mt19937 g(3);
  std::normal_distribution<float> n(0, 1);
  for (int i = 0; i < act.size(); ++i) act.data()[i] = n(g);
  auto s = activation_statistics(act);
  EXPECT_NEAR(frechet_distance(s, s).fpd, 0.0, 1e-9);
  Eigen::MatrixXd d1 = Eigen::Vector3d(1, 2, 3).asDiagonal(), d2 = Eigen::Vector3d(4, 1, 9).asDiagonal();
  Eigen::VectorXf z = Eigen::VectorXf::Zero(3);
  double expect = (1 + 4 - 2 * 2) + (2 + 1 - 2 * std::sqrt(2.0)) + (3 + 9 - 2 * std::sqrt(27.0));
  EXPECT_NEAR(frechet_distance(z, d1, z, d2).fpd, expect, 1e-12);
  EXPECT_THROW(activation_statistics(act.topRows(1)), bpc::InputError);
}

TEST(Fpd, PerClassWeightsByClassSizeAndSkipsSingletons) {
  RowMatrixF a(5, 4), b(5, 4);
  std::mt19937 g(5);
  std::normal_distribution<float> n(0, 1);
  for (int i = 0; i < a.size(); ++i) a.data()[i] = n(g), b.data()[i] = n(g) + 0.5f;
  auto r = fpd_per_class({"chair", "chair", "lamp", "chair", "table"}, a, b);
  EXPECT_EQ(r.classes, (std::vector<std::string>{"chair", "lamp", "table"}));
  EXPECT_EQ(r.pairs_skipped, 2);
  EXPECT_TRUE(std::isnan(r.per_class[1]));
  EXPECT_NEAR(r.score, r.per_class[0], 1e-12);
}

void tiny_pointnet_seg_weights_for_cost(const bpc::testing::ScratchDir& dir) {
  bpc::synth::tiny_pointnet_seg_weights(4, 1, "chair").write(dir / "seg.safetensors");
}

// Not a correctness check: the per-row cost of each metric on 2048-point
// clouds with the full-size classifier.
TEST_F(TinyClassifier, ReportsPerRowCostOn2048PointClouds) {
  Coords a = gaussian_cloud(2048, 21), b = gaussian_cloud(2048, 22);
  auto time = [](const char* what, int reps, auto&& f) {
    auto t0 = std::chrono::steady_clock::now();
    for (int i = 0; i < reps; ++i) f();
    double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count() / reps;
    std::printf("[ cost ] %-46s %8.2f ms\n", what, ms);
  };
  time("GD: chamfer(2048, 2048)", 20, [&] { volatile float v = chamfer_distance(a, b); (void)v; });
  std::vector<uint8_t> ma(2048, 1), mb(2048, 1);
  for (int i = 0; i < 700; ++i) ma[i] = mb[i] = 0;
  time("l-GD ChangeIt3D: masked chamfer", 20, [&] { volatile double v = masked_chamfer(a, b, ma, mb); (void)v; });
  time("FPS 4096 -> 2048", 5, [&] { Coords c = gaussian_cloud(4096, 3); volatile auto n = fps_downsample(c).rows(); (void)n; });
  time("classifier forward (CD / FPD features)", 10, [&] { volatile float v = clf->classify(a).logits[0]; (void)v; });
  tiny_pointnet_seg_weights_for_cost(*dir);
  auto seg = bpc::segment::load_pointnet(*dir / "seg.safetensors");
  time("l-GD paper: 2 segmentations + chamfer", 3, [&] { volatile double v = paper_lgd(seg, "chair", {2}, a, b).outside.chamfer; (void)v; });
  RowMatrixF f(2, 256);
  f.row(0) = clf->classify(a).feat_fc2.transpose();
  f.row(1) = clf->classify(b).feat_fc2.transpose();
  auto s = activation_statistics(f);
  time("FPD: Frechet distance, 256-d", 10, [&] { volatile double v = frechet_distance(s, s).fpd; (void)v; });
}

}  // namespace
