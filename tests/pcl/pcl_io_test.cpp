// PCL as an independent oracle for our readers and writers (label pcl):
// PCD files PCL writes (ascii, binary, binary_compressed) and PLY files it
// writes (ascii, binary, with its camera element) read by our readers equal
// what PCL reads back; PLY files we write read in PCL equal ours; the PCL
// conversions of blendedpc/pcl.hpp keep every value.
#include <gtest/gtest.h>
#include <pcl/io/pcd_io.h>
#include <pcl/io/ply_io.h>

#include <cstring>
#include <filesystem>
#include <random>
#include <string>

#include "blendedpc/pcl.hpp"

namespace {

namespace fs = std::filesystem;

fs::path scratch(const std::string& name) {
  fs::path d = fs::path(BLENDEDPC_PCL_TEST_SCRATCH) / name;
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

// Coordinates of several magnitudes (so the ascii writers' precision matters), colours, labels.
template <typename PointT>
pcl::PointCloud<PointT> make_cloud(int n = 777) {
  std::mt19937 g(11);
  std::uniform_real_distribution<float> u(-1.f, 1.f);
  std::uniform_int_distribution<int> byte(0, 255), label(0, 5);
  pcl::PointCloud<PointT> c;
  for (int i = 0; i < n; ++i) {
    PointT p;
    const float scale = (i % 3 == 0) ? 1e-3f : (i % 3 == 1) ? 1.f : 250.f;
    p.x = u(g) * scale;
    p.y = u(g) * scale;
    p.z = u(g) * scale;
    if constexpr (std::is_same_v<PointT, pcl::PointXYZRGB>) {
      p.r = uint8_t(byte(g));
      p.g = uint8_t(byte(g));
      p.b = uint8_t(byte(g));
      p.a = 255;
    }
    if constexpr (std::is_same_v<PointT, pcl::PointXYZL>) p.label = uint32_t(label(g));
    c.push_back(p);
  }
  return c;
}

uint32_t bits(float f) {
  uint32_t b;
  std::memcpy(&b, &f, 4);
  return b;
}

// Ours (read_cloud) against PCL's read of the same file, value by value.
template <typename PointT>
void expect_same(const blendedpc::Cloud& ours, const pcl::PointCloud<PointT>& theirs, const std::string& what) {
  ASSERT_EQ(ours.size(), int64_t(theirs.size())) << what;
  for (size_t i = 0; i < theirs.size(); ++i) {
    const auto& p = theirs.points[i];
    ASSERT_EQ(bits(ours.points[i * 3]), bits(p.x)) << what << " point " << i;
    ASSERT_EQ(bits(ours.points[i * 3 + 1]), bits(p.y)) << what << " point " << i;
    ASSERT_EQ(bits(ours.points[i * 3 + 2]), bits(p.z)) << what << " point " << i;
    if constexpr (std::is_same_v<PointT, pcl::PointXYZRGB>) {
      ASSERT_EQ(ours.rgb.size(), ours.points.size()) << what;
      ASSERT_EQ(blendedpc::detail::to_byte(ours.rgb[i * 3]), p.r) << what << " point " << i;
      ASSERT_EQ(blendedpc::detail::to_byte(ours.rgb[i * 3 + 1]), p.g) << what << " point " << i;
      ASSERT_EQ(blendedpc::detail::to_byte(ours.rgb[i * 3 + 2]), p.b) << what << " point " << i;
    }
    if constexpr (std::is_same_v<PointT, pcl::PointXYZL>) {
      ASSERT_EQ(ours.labels.size(), theirs.size()) << what;
      ASSERT_EQ(uint32_t(ours.labels[i]), p.label) << what << " point " << i;
    }
  }
}

template <typename PointT>
void pcd_round_trips(const std::string& type) {
  const fs::path dir = scratch("pcd-" + type);
  const auto cloud = make_cloud<PointT>();
  pcl::PCDWriter w;
  const std::pair<std::string, int> kinds[] = {{"ascii", 0}, {"binary", 1}, {"binary_compressed", 2}};
  for (const auto& [name, kind] : kinds) {
    const fs::path f = dir / (name + ".pcd");
    int rc = kind == 0 ? w.writeASCII(f.string(), cloud) : kind == 1 ? w.writeBinary(f.string(), cloud)
                                                                       : w.writeBinaryCompressed(f.string(), cloud);
    ASSERT_EQ(rc, 0) << f;
    pcl::PointCloud<PointT> theirs;
    ASSERT_EQ(pcl::io::loadPCDFile(f.string(), theirs), 0) << f;
    expect_same(blendedpc::read_cloud(f), theirs, f.string());
  }
}

TEST(PclPcd, XyzAsciiBinaryCompressedReadAsPclReadsThem) { pcd_round_trips<pcl::PointXYZ>("xyz"); }
TEST(PclPcd, XyzRgbAsciiBinaryCompressedReadAsPclReadsThem) { pcd_round_trips<pcl::PointXYZRGB>("xyzrgb"); }
TEST(PclPcd, XyzLabelAsciiBinaryCompressedReadAsPclReadsThem) { pcd_round_trips<pcl::PointXYZL>("xyzl"); }

template <typename PointT>
void pcl_ply_read_by_us(const std::string& type) {
  const fs::path dir = scratch("ply-" + type);
  const auto cloud = make_cloud<PointT>();
  pcl::PLYWriter w;
  for (bool binary : {false, true}) {
    const fs::path f = dir / (binary ? "binary.ply" : "ascii.ply");
    ASSERT_EQ(w.write(f.string(), cloud, binary, /*use_camera=*/true), 0) << f;  // with PCL's camera element
    pcl::PointCloud<PointT> theirs;
    ASSERT_EQ(pcl::io::loadPLYFile(f.string(), theirs), 0) << f;
    expect_same(blendedpc::read_cloud(f), theirs, f.string());
  }
}

TEST(PclPly, PclWrittenXyzReadAsPclReadsIt) { pcl_ply_read_by_us<pcl::PointXYZ>("xyz"); }
TEST(PclPly, PclWrittenXyzRgbReadAsPclReadsIt) { pcl_ply_read_by_us<pcl::PointXYZRGB>("xyzrgb"); }

TEST(PclPly, OurPlyFilesReadInPclEqualOurs) {
  const fs::path dir = scratch("ours");
  const blendedpc::Cloud ours = blendedpc::from_pcl(make_cloud<pcl::PointXYZRGB>());
  blendedpc::Cloud plain = ours;
  plain.rgb.clear();
  for (bool ascii : {false, true}) {
    const fs::path f = dir / (ascii ? "ascii.ply" : "binary.ply"), g = dir / (ascii ? "ascii-xyz.ply" : "xyz.ply");
    blendedpc::write_cloud(f, ours, ascii);
    blendedpc::write_cloud(g, plain, ascii);
    pcl::PointCloud<pcl::PointXYZRGB> theirs;
    ASSERT_EQ(pcl::io::loadPLYFile(f.string(), theirs), 0) << f;
    expect_same(blendedpc::read_cloud(f), theirs, f.string());
    expect_same(ours, theirs, f.string());  // and what we wrote is what PCL reads
    pcl::PointCloud<pcl::PointXYZ> xyz;
    ASSERT_EQ(pcl::io::loadPLYFile(g.string(), xyz), 0) << g;
    expect_same(plain, xyz, g.string());
  }
}

TEST(PclConvert, RoundTripsKeepEveryValue) {
  const auto rgb = make_cloud<pcl::PointXYZRGB>();
  const auto back = blendedpc::to_pcl<pcl::PointXYZRGB>(blendedpc::from_pcl(rgb));
  ASSERT_EQ(back.size(), rgb.size());
  for (size_t i = 0; i < rgb.size(); ++i) {
    EXPECT_EQ(bits(back.points[i].x), bits(rgb.points[i].x));
    EXPECT_EQ(back.points[i].r, rgb.points[i].r);
    EXPECT_EQ(back.points[i].g, rgb.points[i].g);
    EXPECT_EQ(back.points[i].b, rgb.points[i].b);
  }
  const auto l = make_cloud<pcl::PointXYZL>();
  const auto lb = blendedpc::to_pcl<pcl::PointXYZL>(blendedpc::from_pcl(l));
  for (size_t i = 0; i < l.size(); ++i) EXPECT_EQ(lb.points[i].label, l.points[i].label);
  EXPECT_EQ(lb.width, l.size());
  EXPECT_EQ(lb.height, 1u);
}

}  // namespace
