// Oracle tests: ChangeIt3D's loader subsample and GD (Chamfer) against the
// values the real changeit3d code produced (fixtures/metrics, docs/fidelity.md).
// Every size, pair and index comes from the fixture files.
#include <gtest/gtest.h>

#include "blendedpc/io/read.hpp"
#include "blendedpc/metrics/chamfer.hpp"
#include "blendedpc/metrics/sampling.hpp"
#include "metrics_test_util.hpp"

namespace {

using namespace bpc::metrics;
using namespace bpc::metrics::test;

TEST(GdOracle, NumpyChoiceWithoutReplacementReproducesEveryStoredIndexSet) {
  BPC_REQUIRE_DIR(metrics_dir());
  auto f = bpc::weights::SafeTensorsFile::open(metrics_dir() / "cases.safetensors");
  const uint32_t seed = read_json(metrics_dir() / "fixture.json").at("config").value("subsample_seed", 2022u);
  int checked = 0;
  for (const auto& name : f->names()) {
    const std::string prefix = "subsample_idx_";
    if (name.rfind(prefix, 0) != 0) continue;
    const int64_t pop = std::stoll(name.substr(prefix.size()));
    auto ref = f->ints(name);
    auto got = uniform_subsample_indices(pop, static_cast<int64_t>(ref.size()), seed);
    EXPECT_EQ(got, ref) << name;
    std::printf("[ exact ] %s: %zu indices of %lld equal numpy's\n", name.c_str(), ref.size(), (long long)pop);
    ++checked;
  }
  EXPECT_GT(checked, 0);
}

TEST(GdOracle, GroundTruthCloudsAreTheLoaderSubsampleOfTheShapeTalkFiles) {
  BPC_REQUIRE_DIR(metrics_dir());
  const auto shapetalk = bpc::testing::fixtures_dir() / "shapetalk";
  BPC_REQUIRE_DIR(shapetalk);
  auto j = read_json(metrics_dir() / "fixture.json").at("config");
  auto f = bpc::weights::SafeTensorsFile::open(metrics_dir() / "cases.safetensors");
  const int64_t n = f->info("clouds").shape.at(1);
  const auto shapes = j.at("shapes").get<std::vector<std::string>>();
  for (size_t s = 0; s < shapes.size(); ++s) {
    auto cloud = bpc::io::read_point_cloud(shapetalk / (shapes[s] + ".npz"));
    auto got = uniform_subsample(cloud.coords, n, j.value("subsample_seed", 2022u));
    auto ref = cloud_at(*f, "clouds", static_cast<int64_t>(s));
    std::vector<float> g(got.data(), got.data() + got.size()), r(ref.data(), ref.data() + ref.size());
    expect_rel("clouds[" + std::to_string(s) + "] " + shapes[s].substr(0, 5), g, r, 0.0);
  }
}

TEST(GdOracle, SquaredDistancesIndicesAndUnionMeanMatchChangeIt3d) {
  BPC_REQUIRE_DIR(metrics_dir());
  auto f = bpc::weights::SafeTensorsFile::open(metrics_dir() / "cases.safetensors");
  auto pa = f->ints("gd.pair_a"), pb = f->ints("gd.pair_b");
  ASSERT_EQ(pa.size(), pb.size());
  const int64_t n = f->info("gd.dist_a").shape.at(1);
  auto dist_a = f->floats("gd.dist_a"), dist_b = f->floats("gd.dist_b");
  auto idx_a = f->ints("gd.idx_a"), idx_b = f->ints("gd.idx_b");
  auto per_pair_ref = f->floats("gd.per_pair");
  std::vector<float> per_pair;
  std::vector<float> da, db, ra, rb;
  int64_t idx_mismatch = 0;
  for (size_t p = 0; p < pa.size(); ++p) {
    auto a = cloud_at(*f, "clouds", pa[p]), b = cloud_at(*f, "clouds", pb[p]);
    auto r = chamfer(a, b);
    per_pair.push_back(r.chamfer);
    for (int64_t i = 0; i < n; ++i) {
      da.push_back(r.a_to_b.dist[i]);
      db.push_back(r.b_to_a.dist[i]);
      ra.push_back(dist_a.data[p * n + i]);
      rb.push_back(dist_b.data[p * n + i]);
      idx_mismatch += r.a_to_b.idx[i] != idx_a[p * n + i];
      idx_mismatch += r.b_to_a.idx[i] != idx_b[p * n + i];
    }
  }
  expect_rel("gd.dist_a (all pairs)", da, ra, 1e-6);
  expect_rel("gd.dist_b (all pairs)", db, rb, 1e-6);
  size_t bit_diff = 0;
  for (size_t i = 0; i < da.size(); ++i) bit_diff += (da[i] != ra[i]) + (db[i] != rb[i]);
  std::printf("[ exact ] squared distances differing in any bit: %zu of %zu\n", bit_diff, 2 * da.size());
  EXPECT_EQ(idx_mismatch, 0) << "nearest indices differ";
  std::printf("[ exact ] nearest indices differing: %lld of %zu\n", (long long)idx_mismatch, 2 * da.size());
  std::vector<float> ref_pp(per_pair_ref.data, per_pair_ref.data + per_pair_ref.numel());
  expect_rel("gd.per_pair", per_pair, ref_pp, 1e-5);

  const double mean = gd_mean(per_pair);
  expect_rel("gd.mean", std::vector<double>{mean}, f->doubles("gd.mean"), 1e-6);
  EXPECT_EQ(round_score(mean), f->doubles("gd.score").at(0));
  std::printf("[ value ] GD = %.3f (unrounded x1000 %.6f), reference %.3f\n", round_score(mean), mean * 1000,
              f->doubles("gd.score").at(0));
  // fixture.json repeats the per-pair values x1000
  auto vj = read_json(metrics_dir() / "fixture.json").at("values").at("gd");
  auto x1000 = vj.at("per_pair_x1000").get<std::vector<double>>();
  std::vector<double> got1000;
  for (float v : per_pair) got1000.push_back(double(v) * 1000);
  expect_rel("values.gd.per_pair_x1000", got1000, x1000, 1e-5);
}

TEST(GdOracle, UnequalSizesUseTheUnionMeanNotTheSumOfMeans) {
  BPC_REQUIRE_DIR(metrics_dir());
  auto f = bpc::weights::SafeTensorsFile::open(metrics_dir() / "cases.safetensors");
  auto cfg = read_json(metrics_dir() / "fixture.json").at("config");
  auto a = cloud_at(*f, "gd_unequal.a", 0), b = cloud_at(*f, "gd_unequal.b", 0);
  // b = uniform_subsample(clouds[unequal.b], n_b, seed)
  if (cfg.contains("unequal")) {
    auto src = cloud_at(*f, "clouds", cfg["unequal"].at("b").get<int64_t>());
    auto sub = uniform_subsample(src, b.rows(), cfg.value("subsample_seed", 2022u));
    std::vector<float> g(sub.data(), sub.data() + sub.size()), r(b.data(), b.data() + b.size());
    expect_rel("gd_unequal.b (uniform_subsample)", g, r, 0.0);
  }
  auto r = chamfer(a, b);
  auto ra = f->floats("gd_unequal.dist_a"), rb = f->floats("gd_unequal.dist_b");
  expect_rel("gd_unequal.dist_a", r.a_to_b.dist, std::vector<float>(ra.data, ra.data + ra.numel()), 1e-6);
  expect_rel("gd_unequal.dist_b", r.b_to_a.dist, std::vector<float>(rb.data, rb.data + rb.numel()), 1e-6);
  expect_rel("gd_unequal.chamfer", std::vector<double>{r.chamfer}, f->doubles("gd_unequal.chamfer"), 1e-5);
  expect_rel("gd_unequal.fallback_sum_of_means", std::vector<double>{r.sum_of_means()},
             f->doubles("gd_unequal.fallback_sum_of_means"), 1e-5);
  EXPECT_GT(std::fabs(r.sum_of_means() - r.chamfer), 0.1 * r.chamfer);
}

}  // namespace
