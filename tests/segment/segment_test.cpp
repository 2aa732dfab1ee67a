// BlendedPC segment path: frames, normalisation, input checks, kd-tree label
// transfer, kept/part indices; and the frame + transfer path end to end on the
// real ShapeTalk chair with ShapeNet-Part ground truth.
#include "blendedpc/segment/segment.hpp"

#include <gtest/gtest.h>

#include <fstream>
#include <random>

#include "blendedpc/core/error.hpp"
#include "blendedpc/geometry/fps.hpp"
#include "blendedpc/io/npy.hpp"
#include "blendedpc/synth/pointnet.hpp"
#include "geometry/geometry_test_util.hpp"
#include "testing/errors.hpp"
#include "testing/testing.hpp"

using namespace bpc::segment;
using namespace bpc::model;
using namespace bpc::synth;
using bpc::testing::error_message;
namespace fs = std::filesystem;

using bpc::geometry::test::random_points;

namespace {

TEST(SegmentFrames, PointEToShapeTalkNegatesXThenTakesColumns120) {
  Points p(1, 3);
  p << 1, 2, 3;  // Point-E (x, y, z)
  Points s = bpc::geometry::pointe_to_shapetalk(p);
  EXPECT_EQ(s(0, 0), 2);
  EXPECT_EQ(s(0, 1), 3);
  EXPECT_EQ(s(0, 2), -1);
  Points back = bpc::geometry::shapetalk_to_pointe(s);
  EXPECT_EQ(back, p);
}

TEST(SegmentFrames, UnitSphereNormalisationCentresByMeanAndScalesByMaxNorm) {
  Points p = random_points(500, 1);
  p.rowwise() += Eigen::RowVector3f(3, -2, 1);
  Points q = center_unit_sphere_mean(p);
  EXPECT_LT(q.colwise().mean().norm(), 1e-6);
  EXPECT_NEAR(q.rowwise().norm().maxCoeff(), 1.0f, 1e-6);
  Points same(20, 3);
  same.setConstant(0.5f);
  EXPECT_NE(error_message<bpc::Error>([&] { center_unit_sphere_mean(same); }).find("all points coincide"),
            std::string::npos);
}

TEST(SegmentInput, TooFewPointsAndNaNAreInputErrorsStatingTheMinimum) {
  auto m1 = error_message<bpc::Error>([] { check_points(random_points(kMinSegmentPoints - 1, 2), "cloud.ply"); });
  EXPECT_NE(m1.find("cloud.ply: 15 points; part segmentation needs at least 16"), std::string::npos) << m1;
  Points p = random_points(100, 3);
  p(42, 1) = std::nanf("");
  auto m2 = error_message<bpc::Error>([&] { check_points(p, "cloud.ply"); });
  EXPECT_NE(m2.find("point 42 has a NaN"), std::string::npos) << m2;
  EXPECT_NO_THROW(check_points(random_points(kMinSegmentPoints, 2), "x"));
}

TEST(SegmentInput, ModelOfAnotherCategoryAndSofaAreRejected) {
  bpc::testing::ScratchDir dir("segment_cat");
  tiny_pointnet_seg_weights(4, 3, "chair").write(dir / "pointnet-seg-chair.safetensors");
  auto net = load_segmenter(dir.path(), "chair");
  auto seg = segment_pointcloud(net, "chair", random_points(64, 4));
  EXPECT_EQ(seg.labels.size(), 64u);
  auto m1 = error_message<bpc::Error>([&] { segment_pointcloud(net, "lamp", random_points(64, 4)); });
  EXPECT_NE(m1.find("model is for category 'chair', not 'lamp'"), std::string::npos) << m1;
  auto m2 = error_message<bpc::Error>([&] { load_segmenter(dir.path(), "table"); });
  EXPECT_NE(m2.find("pointnet-seg-table.safetensors"), std::string::npos) << m2;
  auto m3 = error_message<bpc::Error>([&] { load_segmenter(dir.path(), "sofa"); });
  EXPECT_NE(m3.find("no part segmenter"), std::string::npos) << m3;
  // A misnamed file: the category inside wins over the file name.
  fs::copy_file(dir / "pointnet-seg-chair.safetensors", dir / "pointnet-seg-lamp.safetensors");
  auto m4 = error_message<bpc::Error>([&] { load_segmenter(dir.path(), "lamp"); });
  EXPECT_NE(m4.find("model is for category 'chair', expected 'lamp'"), std::string::npos) << m4;
}

TEST(SegmentLabels, SanityCheckRejectsALabelOutsideTheCategoryTable) {
  // A bare k = 4 model (no category in its file) whose conv4 bias makes label 3
  // win everywhere, run as a 3-part table: label 3 is not a table part.
  bpc::testing::ScratchDir dir("segment_sanity");
  tiny_pointnet_seg_weights(4, 5, "").write(dir / "bare.safetensors");
  auto f = bpc::weights::SafeTensorsFile::open(dir / "bare.safetensors");
  bpc::weights::SafeTensorsWriter w;
  for (auto& n : f->names()) {
    size_t size = 0;
    const uint8_t* b = f->bytes(n, &size);
    if (n == "conv4.bias") {
      const float bias[4] = {0, 0, 0, 1e4f};
      w.add_f32(n, {4}, bias);
    } else {
      w.add(n, f->info(n).dtype, f->info(n).shape, b);
    }
  }
  for (auto& [k, v] : f->metadata()) w.set_metadata(k, v);
  w.write(dir / "label3.safetensors");
  auto net = load_pointnet(dir / "label3.safetensors");
  EXPECT_TRUE(net.config().category.empty());
  auto m = error_message<bpc::Error>([&] { segment_pointcloud(net, "table", random_points(100, 6)); });
  EXPECT_NE(m.find("predicted label 3 at point 0 is not a table part"), std::string::npos) << m;
  EXPECT_NO_THROW(segment_pointcloud(net, "chair", random_points(100, 6)));  // 3 = arm
}

TEST(SegmentLabels, TransferIsIdentityOnTheSameCloudAndIndicesPartitionIt) {
  Points p = random_points(1024, 9);
  std::vector<int> labels(1024);
  for (int i = 0; i < 1024; ++i) labels[i] = (i * 7) % 4;
  EXPECT_EQ(transfer_labels(p, labels, p), labels);
  auto kept = kept_indices(labels, 2), part = part_indices(labels, 2);
  EXPECT_EQ(kept.size() + part.size(), 1024u);
  EXPECT_EQ(part.size(), size_t(count_per_label(labels, 4)[2]));
  for (auto i : part) EXPECT_EQ(labels[i], 2);
  for (auto i : kept) EXPECT_NE(labels[i], 2);
  EXPECT_TRUE(std::is_sorted(kept.begin(), kept.end()));
  EXPECT_NE(error_message<bpc::Error>([&] { transfer_labels(p, std::vector<int>(3), p); }).find("3 labels for 1024"),
            std::string::npos);
}

// --- real data: ShapeTalk chair with ShapeNet-Part ground truth ------------------

struct RealChair {
  Points shapetalk;          // 16384 x 3, ShapeTalk frame
  std::vector<int> labels;   // 0..3 = back, seat, leg, arm (ShapeNet-Part 12..15)
};

RealChair load_real_chair(const fs::path& dir) {
  RealChair c;
  const std::string uid = "4c97f421c4ea4396d8ac5d7ad0953104";
  auto cloud = bpc::io::read_npz(dir / (uid + ".npz"));
  c.shapetalk = cloud.coords;
  std::ifstream f(dir / (uid + ".gt_part_labels_from_shapenetpart.txt"));
  int v;
  while (f >> v) c.labels.push_back(v - 12);
  return c;
}

double agreement(const std::vector<int>& a, const std::vector<int>& b) {
  size_t same = 0;
  for (size_t i = 0; i < a.size(); ++i) same += a[i] == b[i];
  return double(same) / a.size();
}

TEST(SegmentRealData, FrameConversionAndTransferReproduceGroundTruthOnTheFpsSubset) {
  const fs::path dir = bpc::testing::realdata_dir() / "shapetalk_restricted" / "pointclouds" / "chair" / "ShapeNet";
  BPC_REQUIRE_DIR(dir);
  RealChair chair = load_real_chair(dir);
  ASSERT_EQ(size_t(chair.shapetalk.rows()), chair.labels.size());
  const auto& cat = find_category("chair");
  for (int l : chair.labels) ASSERT_TRUE(l >= 0 && l < cat.num_parts()) << l;

  // BlendedPC's input path: ShapeTalk -> Point-E frame, FPS 4096 then 1024.
  Points pointe = bpc::geometry::shapetalk_to_pointe(chair.shapetalk);
  auto i4096 = bpc::geometry::farthest_point_sample(pointe, 4096, 0);
  Points p4096(4096, 3);
  for (int i = 0; i < 4096; ++i) p4096.row(i) = pointe.row(i4096[i]);
  auto i1024 = bpc::geometry::farthest_point_sample(p4096, 1024, 0);
  Points p1024(1024, 3);
  std::vector<int> gt1024(1024), gt4096(4096);
  for (int i = 0; i < 4096; ++i) gt4096[i] = chair.labels[i4096[i]];
  for (int i = 0; i < 1024; ++i) {
    p1024.row(i) = p4096.row(i1024[i]);
    gt1024[i] = gt4096[i1024[i]];
  }

  // "Segment" a labelled copy of the full cloud (labels given: the ground truth),
  // then map the subset back to the ShapeTalk frame and transfer by nearest neighbour.
  auto labels1024 = transfer_labels(chair.shapetalk, chair.labels, bpc::geometry::pointe_to_shapetalk(p1024));
  const double acc = agreement(labels1024, gt1024);
  std::printf("[ real ] GT labels through frame map + kd-tree transfer onto the 1024 FPS points: %.2f %%\n",
              100 * acc);
  EXPECT_GE(acc, 0.99);
  // A wrong frame map (ShapeTalk coords taken as they are) would not reproduce it.
  auto wrong = transfer_labels(chair.shapetalk, chair.labels, p1024);
  std::printf("[ real ] same without the frame map (negative control): %.2f %%\n", 100 * agreement(wrong, gt1024));
  EXPECT_LT(agreement(wrong, gt1024), 0.9);

  // add_labels in the other direction: labels of the 1024 points transferred to
  // the 4096-point cloud (what BlendedPC's post-processing needs).
  auto labels4096 = transfer_labels(p1024, labels1024, p4096);
  const double acc4096 = agreement(labels4096, gt4096);
  std::printf("[ real ] 1024 -> 4096 nearest-neighbour transfer vs GT: %.2f %%\n", 100 * acc4096);
  EXPECT_GE(acc4096, 0.97);  // measured 97.14 % (boundary points)

  auto counts = count_per_label(labels1024, cat.num_parts());
  std::printf("[ real ] 1024-point parts: back %lld, seat %lld, leg %lld, arm %lld; kept for 'leg': %zu\n",
              (long long)counts[0], (long long)counts[1], (long long)counts[2], (long long)counts[3],
              kept_indices(labels1024, cat.label_of("leg")).size());
  EXPECT_EQ(counts[3], 0);  // the chair has no arms
}

}  // namespace
