// Oracle tests: ChangeIt3D's l-GD (Test-6: referred parts, white-list masks,
// ignore rules, the 1e7 masked Chamfer, class score and the optional values)
// and its part-predictor input path, against fixtures/metrics (docs/fidelity.md).
// Rows, sentences, class and sizes come from the fixture files.
#include <gtest/gtest.h>

#include "blendedpc/metrics/chamfer.hpp"
#include "blendedpc/metrics/lgd.hpp"
#include "blendedpc/metrics/sampling.hpp"
#include "blendedpc/segment/segment.hpp"
#include "metrics_test_util.hpp"

namespace {

using namespace bpc::metrics;
using namespace bpc::metrics::test;
using bpc::weights::SafeTensorsFile;

std::vector<int> labels_row(const SafeTensorsFile& f, const std::string& name, int64_t r) {
  const int64_t n = f.info(name).shape.at(1);
  auto all = f.ints(name);
  return std::vector<int>(all.begin() + r * n, all.begin() + (r + 1) * n);
}
std::vector<uint8_t> mask_row(const SafeTensorsFile& f, const std::string& name, int64_t r) {
  auto l = labels_row(f, name, r);
  return std::vector<uint8_t>(l.begin(), l.end());
}
std::vector<int> row_list(const std::vector<LgdRowResult>& rows, bool LgdRowResult::*flag) {
  std::vector<int> v;
  for (size_t i = 0; i < rows.size(); ++i)
    if (rows[i].*flag) v.push_back(static_cast<int>(i));
  return v;
}
std::vector<int> sorted_unique(std::vector<int> v) {
  std::sort(v.begin(), v.end());
  v.erase(std::unique(v.begin(), v.end()), v.end());
  return v;
}

TEST(LgdOracle, MasksIgnoreRulesMaskedChamferAndScoresMatchTest6) {
  BPC_REQUIRE_DIR(metrics_dir());
  auto f = SafeTensorsFile::open(metrics_dir() / "cases.safetensors");
  auto j = read_json(metrics_dir() / "fixture.json");
  const auto& cl = j.at("config").at("lgd");
  const std::string cls = cl.at("shape_class").get<std::string>();
  auto pa = f->ints("lgd.pair_a"), pb = f->ints("lgd.pair_b");
  const auto& cfg_rows = cl.at("rows");
  ASSERT_EQ(cfg_rows.size(), pa.size());

  std::vector<LgdPair> rows;
  for (size_t r = 0; r < pa.size(); ++r) {
    EXPECT_EQ(cfg_rows[r].at("a").get<int64_t>(), pa[r]);
    EXPECT_EQ(cfg_rows[r].at("b").get<int64_t>(), pb[r]);
    LgdPair p;
    p.a = cloud_at(*f, "clouds", pa[r]);
    p.b = cloud_at(*f, "clouds", pb[r]);
    p.parts_a = labels_row(*f, "lgd.pred_parts_a", r);
    p.parts_b = labels_row(*f, "lgd.pred_parts_b", r);
    p.sentence = cfg_rows[r].at("sentence").get<std::string>();
    rows.push_back(std::move(p));
  }
  auto res = changeit3d_lgd_class(cls, rows);
  const auto& v = j.at("values").at("lgd");

  int mask_mismatch = 0;
  std::vector<double> plain;
  for (size_t r = 0; r < rows.size(); ++r) {
    const auto& rr = res.rows[r];
    mask_mismatch += rr.mask_a != mask_row(*f, "lgd.mask_a", r);
    mask_mismatch += rr.mask_b != mask_row(*f, "lgd.mask_b", r);
    // the masks the masked Chamfer received
    std::vector<uint8_t> ex_a = rr.ignored ? std::vector<uint8_t>(rr.mask_a.size(), 1) : rr.mask_a;
    std::vector<uint8_t> ex_b = rr.ignored ? std::vector<uint8_t>(rr.mask_b.size(), 1) : rr.mask_b;
    mask_mismatch += ex_a != mask_row(*f, "lgd.mask_a_excluding", r);
    mask_mismatch += ex_b != mask_row(*f, "lgd.mask_b_excluding", r);
    if (f->has("lgd.mask_a_including")) {
      std::vector<uint8_t> in_a(rr.mask_a.size(), 1), in_b(rr.mask_b.size(), 1);
      if (!rr.ignored_with_parts) {
        for (size_t k = 0; k < in_a.size(); ++k) in_a[k] = !rr.mask_a[k];
        for (size_t k = 0; k < in_b.size(); ++k) in_b[k] = !rr.mask_b[k];
      }
      mask_mismatch += in_a != mask_row(*f, "lgd.mask_a_including", r);
      mask_mismatch += in_b != mask_row(*f, "lgd.mask_b_including", r);
    }
    EXPECT_EQ(rr.n_white_a, v.at("n_white_a").at(r).get<int64_t>()) << "row " << r;
    EXPECT_EQ(rr.n_white_b, v.at("n_white_b").at(r).get<int64_t>()) << "row " << r;
    EXPECT_EQ(rr.referred, sorted_unique(v.at("referred_part_idx").at(r).get<std::vector<int>>())) << "row " << r;
    // the subset form equals the trick
    std::vector<int> la(ex_a.size()), lb(ex_b.size());
    for (size_t k = 0; k < la.size(); ++k) la[k] = ex_a[k] ? 0 : 1;
    for (size_t k = 0; k < lb.size(); ++k) lb[k] = ex_b[k] ? 0 : 1;
    plain.push_back(chamfer_outside_parts(rows[r].a, la, rows[r].b, lb, {1}).chamfer);
  }
  EXPECT_EQ(mask_mismatch, 0);
  std::printf("[ exact ] %zu rows: masks (white, excluding, including) identical\n", rows.size());

  EXPECT_EQ(row_list(res.rows, &LgdRowResult::no_part_referred), v.at("no_part_referred").get<std::vector<int>>());
  EXPECT_EQ(row_list(res.rows, &LgdRowResult::all_points_in_parts),
            sorted_unique(v.at("all_points_in_parts").get<std::vector<int>>()));
  EXPECT_EQ(row_list(res.rows, &LgdRowResult::not_predicted_at_all),
            v.at("referred_part_not_predicted_at_all").get<std::vector<int>>());
  EXPECT_EQ(row_list(res.rows, &LgdRowResult::not_predicted_in_one),
            v.at("referred_part_not_predicted_in_one_of_them").get<std::vector<int>>());
  EXPECT_EQ(row_list(res.rows, &LgdRowResult::ignored), sorted_unique(v.at("ignore_excluding").get<std::vector<int>>()));
  EXPECT_EQ(row_list(res.rows, &LgdRowResult::ignored_with_parts),
            sorted_unique(v.at("ignore_including").get<std::vector<int>>()));

  std::vector<double> masked, parts_only, unmasked;
  for (const auto& rr : res.rows) {
    masked.push_back(rr.masked_cd);
    parts_only.push_back(rr.masked_cd_parts_only);
    unmasked.push_back(rr.unmasked_cd);
  }
  expect_rel("lgd.masked_cd", masked, f->doubles("lgd.masked_cd"), 1e-5);
  expect_rel("lgd.plain_cd (subset form)", plain, f->doubles("lgd.plain_cd"), 1e-5);
  if (f->has("lgd.masked_cd_parts_only"))
    expect_rel("lgd.masked_cd_parts_only", parts_only, f->doubles("lgd.masked_cd_parts_only"), 1e-5);
  if (f->has("lgd.unmasked_cd")) expect_rel("lgd.unmasked_cd", unmasked, f->doubles("lgd.unmasked_cd"), 1e-5);

  EXPECT_EQ(res.lgd_score, f->doubles("lgd.score").at(0));
  EXPECT_EQ(res.lgd_score, v.at("lgd_without_parts_score").get<double>());
  std::printf("[ value ] l-GD (%s) = %.3f (unrounded x1000 %.6f; %d active rows), reference %.3f\n", cls.c_str(),
              res.lgd_score, res.lgd * 1000, res.active, f->doubles("lgd.score").at(0));
  EXPECT_EQ(res.with_parts_score, v.at("lgd_with_parts_score").get<double>());
  EXPECT_EQ(res.gd_on_pairs_with_parts_score, v.at("gd_on_pairs_with_parts_score").get<double>());
  EXPECT_EQ(res.with_parts_normalized_score, v.at("with_parts_normalized_score").get<double>());

  // One class: the weighted average is the class score.
  auto avg = changeit3d_lgd_average({res});
  EXPECT_EQ(avg.without_parts, res.lgd_score);
  EXPECT_EQ(avg.active, res.active);
}

TEST(LgdOracle, PartPredictorInputAndLabelsFollowChangeIt3dsPath) {
  BPC_REQUIRE_DIR(metrics_dir());
  const auto seg_model = bpc::testing::fixtures_dir() / "pointnet_seg" / "model.safetensors";
  if (!std::filesystem::exists(seg_model)) GTEST_SKIP() << "not present: " << seg_model;
  auto f = SafeTensorsFile::open(metrics_dir() / "cases.safetensors");
  bpc::model::PointNetLoadOptions opts;
  opts.require_kind = false;
  auto net = bpc::segment::load_pointnet(seg_model, opts);
  auto src = f->ints("lgd.predictor_src");
  auto lp = f->floats("lgd.predictor_log_probs");
  const int64_t n = f->info("lgd.predictor_input").shape.at(1);
  const int64_t k = f->info("lgd.predictor_log_probs").shape.at(2);
  ASSERT_EQ(k, net.k());
  std::vector<float> g_in, r_in, g_lp, r_lp;
  int64_t label_diff = 0;
  for (size_t s = 0; s < src.size(); ++s) {
    auto input = changeit3d_part_predictor_input(cloud_at(*f, "clouds", src[s]));
    auto ref_in = cloud_at(*f, "lgd.predictor_input", static_cast<int64_t>(s));
    g_in.insert(g_in.end(), input.data(), input.data() + input.size());
    r_in.insert(r_in.end(), ref_in.data(), ref_in.data() + ref_in.size());
    auto out = net.forward(ref_in);
    g_lp.insert(g_lp.end(), out.log_probs.data(), out.log_probs.data() + out.log_probs.size());
    r_lp.insert(r_lp.end(), lp.data + s * n * k, lp.data + (s + 1) * n * k);
    auto labels = changeit3d_predict_parts(net, cloud_at(*f, "clouds", src[s]));
    auto ref_labels = labels_row(*f, "lgd.predictor_labels", static_cast<int64_t>(s));
    for (int64_t i = 0; i < n; ++i) label_diff += labels[i] != ref_labels[i];
  }
  expect_abs("lgd.predictor_input", g_in, r_in, 1e-6);
  expect_abs("lgd.predictor_log_probs", g_lp, r_lp, 1e-4);
  std::printf("[ exact ] predictor labels differing: %lld of %zu\n", (long long)label_diff, g_in.size() / 3);
  EXPECT_EQ(label_diff, 0);
}

}  // namespace
