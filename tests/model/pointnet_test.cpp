// PointNet part segmentation: loader checks, tiny weights, forward properties.
#include "blendedpc/model/pointnet.hpp"
#include "blendedpc/segment/segment.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <set>

#include "blendedpc/core/error.hpp"
#include "blendedpc/core/fileutil.hpp"
#include "blendedpc/synth/pointnet.hpp"
#include "testing/errors.hpp"
#include "testing/testing.hpp"

using namespace bpc::segment;
using namespace bpc::model;
using namespace bpc::synth;
using bpc::testing::error_message;
using bpc::weights::DType;
using bpc::weights::SafeTensorsFile;
using bpc::weights::SafeTensorsWriter;
namespace fs = std::filesystem;

namespace {

Points random_points(int n, uint64_t seed) {
  std::mt19937_64 g(seed);
  std::normal_distribution<float> d(0.0f, 0.3f);
  Points p(n, 3);
  for (int i = 0; i < n; ++i)
    for (int c = 0; c < 3; ++c) p(i, c) = d(g);
  return p;
}

// A copy of `src` without the tensor `skip`, optionally with one extra tensor
// or one tensor replaced by another shape, and the given metadata kind.
void write_variant(const fs::path& src, const fs::path& dst, const std::string& skip, const std::string& extra,
                   const std::string& reshape = "") {
  auto f = SafeTensorsFile::open(src);
  SafeTensorsWriter w;
  for (auto& n : f->names()) {
    if (n == skip) continue;
    auto& ti = f->info(n);
    size_t size = 0;
    const uint8_t* b = f->bytes(n, &size);
    if (n == reshape) {
      std::vector<float> v(size_t(ti.numel()) + ti.shape[0], 0.0f);
      bpc::weights::Shape s = ti.shape;
      s[1] += 1;
      w.add_f32(n, s, v.data());
      continue;
    }
    w.add(n, ti.dtype, ti.shape, b);
  }
  if (!extra.empty()) {
    float one = 1;
    w.add_f32(extra, {1}, &one);
  }
  for (auto& [k, v] : f->metadata()) w.set_metadata(k, v);
  w.write(dst);
}

class PointNetTiny : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new bpc::testing::ScratchDir("segment_pointnet");
    tiny_pointnet_seg_weights(4, 7, "chair").write(path());
  }
  static void TearDownTestSuite() { delete dir_; }
  static fs::path path() { return *dir_ / "pointnet-seg-chair.safetensors"; }
  static bpc::testing::ScratchDir* dir_;
};
bpc::testing::ScratchDir* PointNetTiny::dir_ = nullptr;

TEST_F(PointNetTiny, TinyWeightsHaveTheFullArchitectureParameterCount) {
  auto f = SafeTensorsFile::open(path());
  EXPECT_EQ(f->kind(), "pointnet-seg");
  EXPECT_EQ(f->config()["k"], 4);
  EXPECT_EQ(f->config()["category"], "chair");
  // fxia22 PointNetDenseCls: 1,670,285 learnable (k = 4) + 8,192 BN running stats + 11 num_batches_tracked.
  EXPECT_EQ(f->parameter_count(), 1670285 + 8192 + 11);
  EXPECT_EQ(f->names().size(), 81u);  // as the fxia22 state_dict (pointnet/model.py)
}

TEST_F(PointNetTiny, TinyWeightsAreDeterministicPerSeed) {
  auto a = tiny_pointnet_seg_weights(4, 7, "chair").serialize();
  auto b = tiny_pointnet_seg_weights(4, 7, "chair").serialize();
  auto c = tiny_pointnet_seg_weights(4, 8, "chair").serialize();
  EXPECT_EQ(bpc::sha256_bytes(a.data(), a.size()), bpc::sha256_bytes(b.data(), b.size()));
  EXPECT_NE(bpc::sha256_bytes(a.data(), a.size()), bpc::sha256_bytes(c.data(), c.size()));
  EXPECT_EQ(bpc::sha256_bytes(a.data(), a.size()), bpc::sha256_file(path()));
}

TEST_F(PointNetTiny, LoadsWithCategoryPartsAndKFromTheFile) {
  PointNetLoadOptions opt;
  opt.expected_category = "chair";
  auto net = load_pointnet(path(), opt);
  EXPECT_EQ(net.k(), 4);
  EXPECT_EQ(net.config().category, "chair");
  EXPECT_EQ(net.config().parts, (std::vector<std::string>{"back", "seat", "leg", "arm"}));
}

TEST_F(PointNetTiny, F16FileIsHalfTheSizeAndGivesNearlyTheSameOutput) {
  auto p16 = *dir_ / "f16.safetensors";
  tiny_pointnet_seg_weights(4, 7, "chair", DType::F16).write(p16);
  EXPECT_LT(fs::file_size(p16), fs::file_size(path()) * 0.55);
  auto a = load_pointnet(path()).forward(random_points(300, 1));
  auto b = load_pointnet(p16).forward(random_points(300, 1));
  BPC_EXPECT_CLOSE("f16 vs f32 log_probs", b.log_probs.data(), a.log_probs.data(), size_t(a.log_probs.size()), 5e-3);  // F16 keeps ~11 bits
}

TEST_F(PointNetTiny, RejectsAnotherKindAnotherCategoryAndMissingKind) {
  auto other = *dir_ / "cls.safetensors";
  auto w = tiny_pointnet_seg_weights(4, 7, "chair");
  w.set_model("pointnet-cls", {{"k", 4}});
  w.write(other);
  auto m1 = error_message([&] { load_pointnet(other); });
  EXPECT_NE(m1.find("kind is 'pointnet-cls', expected 'pointnet-seg'"), std::string::npos) << m1;

  PointNetLoadOptions table;
  table.expected_category = "table";
  auto m2 = error_message([&] { load_pointnet(path(), table); });
  EXPECT_NE(m2.find("model is for category 'chair', expected 'table'"), std::string::npos) << m2;

  const fs::path fixture = bpc::testing::fixtures_dir() / "pointnet_seg" / "model.safetensors";
  if (fs::exists(fixture)) {  // a bare state dict: only with require_kind = false
    auto m3 = error_message([&] { load_pointnet(fixture); });
    EXPECT_NE(m3.find("kind is '(none)'"), std::string::npos) << m3;
    PointNetLoadOptions bare;
    bare.require_kind = false;
    EXPECT_EQ(load_pointnet(fixture, bare).k(), 4);
  }
}

TEST_F(PointNetTiny, MissingExtraOrMisshapenTensorsAreNamed) {
  auto p = *dir_ / "variant.safetensors";
  write_variant(path(), p, "feat.bn2.running_var", "");
  auto m1 = error_message([&] { load_pointnet(p); });
  EXPECT_NE(m1.find("feat.bn2.running_var"), std::string::npos) << m1;
  write_variant(path(), p, "", "feat.fstn.conv1.weight");
  auto m2 = error_message([&] { load_pointnet(p); });
  EXPECT_NE(m2.find("feat.fstn.conv1.weight"), std::string::npos) << m2;
  write_variant(path(), p, "", "", "feat.stn.fc2.weight");
  auto m3 = error_message([&] { load_pointnet(p); });
  EXPECT_NE(m3.find("feat.stn.fc2.weight"), std::string::npos) << m3;
}

TEST(PointNet, TinyWeightsCheckKAgainstTheCategory) {
  auto m = error_message([] { tiny_pointnet_seg_weights(3, 1, "chair"); });
  EXPECT_NE(m.find("a chair has 4 parts"), std::string::npos) << m;
  EXPECT_NE(error_message([] { tiny_pointnet_seg_weights(2, 1, "sofa"); }).find("no part segmenter"),
            std::string::npos);
}

TEST_F(PointNetTiny, ForwardIsPermutationEquivariantAndNormalised) {
  auto net = load_pointnet(path());
  Points p = random_points(257, 3);
  std::vector<int> perm(p.rows());
  for (int i = 0; i < p.rows(); ++i) perm[i] = (i * 101) % p.rows();  // 101 coprime with 257
  Points q(p.rows(), 3);
  for (int i = 0; i < p.rows(); ++i) q.row(i) = p.row(perm[i]);
  auto a = net.forward(p), b = net.forward(q);
  BPC_EXPECT_CLOSE("trans under permutation", b.trans.data(), a.trans.data(), 9, 1e-6);
  RowMatrix ap(p.rows(), net.k());
  for (int i = 0; i < p.rows(); ++i) ap.row(i) = a.log_probs.row(perm[i]);
  BPC_EXPECT_CLOSE("log_probs under permutation", b.log_probs.data(), ap.data(), size_t(ap.size()), 1e-5);
  for (int i = 0; i < p.rows(); ++i) {
    EXPECT_NEAR(a.log_probs.row(i).array().exp().sum(), 1.0, 1e-5);
    int arg;
    a.log_probs.row(i).maxCoeff(&arg);
    EXPECT_EQ(a.labels[i], arg);
  }
}

TEST_F(PointNetTiny, ForwardRunsOnASinglePoint) {
  auto out = load_pointnet(path()).forward(random_points(1, 4));
  EXPECT_EQ(out.log_probs.rows(), 1);
  EXPECT_EQ(out.labels.size(), 1u);
  EXPECT_TRUE(out.log_probs.allFinite());
}

}  // namespace

namespace {
TEST(PointNet, TinyWeightsLabelAShapeWithMoreThanOnePart) {
  // Tiny end-to-end tests mask a part: the tiny network must not give one label everywhere.
  bpc::testing::ScratchDir dir("segment_variety");
  tiny_pointnet_seg_weights(4, 1, "chair").write(dir / "w.safetensors");
  auto out = load_pointnet(dir / "w.safetensors").forward(random_points(2048, 11));
  std::set<int> distinct(out.labels.begin(), out.labels.end());
  std::printf("[ tiny ] distinct labels over 2048 random points: %zu\n", distinct.size());
  EXPECT_GE(distinct.size(), 2u);
}
}  // namespace
