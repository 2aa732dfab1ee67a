// Oracle tests: PointNetDenseCls eval forward and BlendedPC's segment_pointcloud
// path against fixtures/pointnet_seg (outputs of fxia22/pointnet.pytorch and
// BlendedPC's own Python). Every case, size and part comes from the files.
#include <gtest/gtest.h>

#include <fstream>
#include <nlohmann/json.hpp>

#include "blendedpc/model/pointnet.hpp"
#include "blendedpc/segment/segment.hpp"
#include "testing/testing.hpp"

namespace {

using bpc::segment::Points;
using bpc::weights::SafeTensorsFile;
namespace fs = std::filesystem;

fs::path seg_dir() { return bpc::testing::fixtures_dir() / "pointnet_seg"; }

bpc::model::PointNetSeg load_fixture_model() {
  bpc::model::PointNetLoadOptions opt;
  opt.require_kind = false;  // the fixture is a bare state-dict dump
  return bpc::segment::load_pointnet(seg_dir() / "model.safetensors", opt);
}

// [1, 3, N] channel-first -> (N, 3)
Points points_from_channel_first(const bpc::weights::FloatTensor& t) {
  EXPECT_EQ(t.shape.size(), 3u);
  EXPECT_EQ(t.dim(1), 3);
  const int64_t n = t.dim(2);
  Points p(n, 3);
  for (int64_t i = 0; i < n; ++i)
    for (int c = 0; c < 3; ++c) p(i, c) = t.data[c * n + i];
  return p;
}

std::vector<std::string> case_names(const SafeTensorsFile& f) {
  std::vector<std::string> out;
  const std::string suffix = ".points";
  for (auto& n : f.names())
    if (n.size() > suffix.size() && n.compare(n.size() - suffix.size(), suffix.size(), suffix) == 0)
      out.push_back(n.substr(0, n.size() - suffix.size()));
  return out;
}

void expect_labels_equal(const std::string& what, const std::vector<int>& got, const std::vector<int64_t>& ref) {
  ASSERT_EQ(got.size(), ref.size()) << what;
  size_t diff = 0;
  for (size_t i = 0; i < ref.size(); ++i) diff += got[i] != ref[i];
  std::printf("[ labels] %-40s %zu of %zu differ\n", what.c_str(), diff, ref.size());
  EXPECT_EQ(diff, 0u) << what;
}

TEST(PointNetOracle, EveryCaseMatchesLogitsLogProbsTransAndLabels) {
  BPC_REQUIRE_DIR(seg_dir());
  auto net = load_fixture_model();
  auto cases = SafeTensorsFile::open(seg_dir() / "cases.safetensors");
  auto names = case_names(*cases);
  ASSERT_FALSE(names.empty()) << "no <case>.points tensors";
  for (auto& c : names) {
    SCOPED_TRACE(c);
    Points pts = points_from_channel_first(cases->floats(c + ".points"));
    const int64_t n = pts.rows();
    auto out = net.forward(pts);
    auto lp = cases->floats(c + ".log_probs", {1, n, net.k()});
    BPC_EXPECT_CLOSE(c + ".log_probs", out.log_probs.data(), lp.data, size_t(n * net.k()), 1e-4);
    if (cases->has(c + ".logits")) {
      auto lg = cases->floats(c + ".logits", {1, n, net.k()});
      BPC_EXPECT_CLOSE(c + ".logits", out.logits.data(), lg.data, size_t(n * net.k()), 1e-4);
    }
    auto tr = cases->floats(c + ".trans", {1, 3, 3});
    Eigen::Matrix<float, 3, 3, Eigen::RowMajor> trans = out.trans;
    BPC_EXPECT_CLOSE(c + ".trans", trans.data(), tr.data, 9, 1e-4);
    // case labels are argmax labels (case2's after an identity KD-tree transfer).
    expect_labels_equal(c + ".labels", out.labels, cases->ints(c + ".labels", {n}));
  }
}

TEST(PointNetOracle, BlendedPcSegmentPathReproducesCase2InputLabelsAndIndices) {
  BPC_REQUIRE_DIR(seg_dir());
  const fs::path sampler = bpc::testing::fixtures_dir() / "sampler";
  BPC_REQUIRE_DIR(sampler);
  auto cases = SafeTensorsFile::open(seg_dir() / "cases.safetensors");
  if (!cases->has("case2.points")) GTEST_SKIP() << "no case2 (BlendedPC path) in this fixture set";
  std::ifstream jf(sampler / "fixture.json");
  auto cfg = nlohmann::json::parse(jf);
  const std::string category = cfg["config"]["shape"]["category"].get<std::string>();
  const auto& cat = bpc::segment::find_category(category);

  auto net = load_fixture_model();
  auto sfile = SafeTensorsFile::open(sampler / "sampler.safetensors");
  auto coords = sfile->floats("input.coords1024");  // Point-E frame, [N, 3]
  ASSERT_EQ(coords.shape.size(), 2u);
  const int64_t n = coords.dim(0);
  Points pointe = Eigen::Map<const Points>(coords.data, n, 3);

  auto seg = bpc::segment::segment_pointcloud(net, category, pointe);

  // Network input: ShapeTalk frame, mean-centred, unit max norm ([1,3,N] upstream).
  Points ref_in = points_from_channel_first(cases->floats("case2.points", {1, 3, n}));
  BPC_EXPECT_CLOSE("case2.points (prepared input)", seg.network_input.data(), ref_in.data(), size_t(n * 3), 1e-5);
  auto lp = cases->floats("case2.log_probs", {1, n, net.k()});
  BPC_EXPECT_CLOSE("case2.log_probs (BlendedPC path)", seg.output.log_probs.data(), lp.data, size_t(n * net.k()), 1e-4);
  auto tr = cases->floats("case2.trans", {1, 3, 3});
  Eigen::Matrix<float, 3, 3, Eigen::RowMajor> trans = seg.output.trans;
  BPC_EXPECT_CLOSE("case2.trans (BlendedPC path)", trans.data(), tr.data, 9, 1e-4);

  // add_labels(): KD-tree transfer back onto the same cloud is the identity.
  auto transferred = bpc::segment::transfer_labels(pointe, seg.labels, pointe);
  expect_labels_equal("case2.labels (after transfer)", transferred, cases->ints("case2.labels", {n}));

  // indices(part) for every case2.indices_<part> the fixture has.
  int checked = 0;
  const std::string prefix = "case2.indices_";
  for (auto& name : cases->names()) {
    if (name.rfind(prefix, 0) != 0) continue;
    const std::string part = name.substr(prefix.size());
    const int label = cat.label_of(part);
    ASSERT_GE(label, 0) << part << " is not a " << category << " part";
    auto ref = cases->ints(name);
    auto got = bpc::segment::kept_indices(transferred, label);
    std::printf("[ index] %-40s %zu kept points (ref %zu)\n", name.c_str(), got.size(), ref.size());
    EXPECT_EQ(got, ref) << name;
    ++checked;
  }
  EXPECT_GT(checked, 0) << "no case2.indices_<part> tensors";
}

}  // namespace
