// Readers and writers on small files built by hand, with values known in advance.
#include <zlib.h>

#include <cmath>
#include <cstring>

#include "blendedpc/io/npy.hpp"
#include "blendedpc/io/obj.hpp"
#include "blendedpc/io/pcd.hpp"
#include "blendedpc/io/ply.hpp"
#include "blendedpc/io/read.hpp"
#include "blendedpc/io/xyz.hpp"
#include "blendedpc/io/zip.hpp"
#include "io_test_util.hpp"
#include "testing/testing.hpp"

namespace io = bpc::io;
using namespace bpc::io::test;

TEST(Ply, ReadsAsciiColoursAndLabelAndSkipsFaceLists) {
  bpc::testing::ScratchDir dir("ply");
  write_bytes(dir / "a.ply",
              "ply\nformat ascii 1.0\ncomment made by hand\n"
              "element vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
              "property float nx\nproperty uchar red\nproperty uchar green\nproperty uchar blue\n"
              "property int label\n"
              "element face 1\nproperty list uchar int vertex_indices\nend_header\n"
              "1 2 3 0.5 255 0 51 7\n-1.5 0 2e1 0 0 255 102 -2\n4 5 6 1 10 20 30 0\n3 0 1 2\n");
  const io::PointCloud pc = io::read_point_cloud(dir / "a.ply");
  ASSERT_EQ(pc.size(), 3);
  EXPECT_EQ(pc.coords(1, 0), -1.5f);
  EXPECT_EQ(pc.coords(1, 2), 20.0f);
  ASSERT_TRUE(pc.has_rgb());
  EXPECT_FLOAT_EQ(pc.rgb(0, 0), 1.0f);
  EXPECT_FLOAT_EQ(pc.rgb(0, 2), 0.2f);
  EXPECT_FLOAT_EQ(pc.rgb(1, 2), 0.4f);
  ASSERT_EQ(pc.labels, (std::vector<int32_t>{7, -2, 0}));
}

TEST(Ply, ReadsBinaryBigEndianDoublesAndFloatRgbShortNames) {
  std::string s =
      "ply\nformat binary_big_endian 1.0\nelement vertex 2\nproperty double x\nproperty double y\n"
      "property double z\nproperty float r\nproperty float g\nproperty float b\n"
      "element face 1\nproperty list uchar int vertex_indices\nend_header\n";
  const double xyz[2][3] = {{0.25, -1e-3, 3.0}, {1e6, 2.5, -7.0}};
  const float rgb[2][3] = {{0.1f, 0.2f, 0.3f}, {1.0f, 0.0f, 0.5f}};
  for (int i = 0; i < 2; ++i) {
    for (double v : xyz[i]) append_be(s, v);
    for (float v : rgb[i]) append_be(s, v);
  }
  s.push_back(3);
  for (int32_t v : {0, 1, 1}) append_be(s, v);
  const io::PointCloud pc = io::parse_ply({reinterpret_cast<const uint8_t*>(s.data()), s.size()}, "be.ply");
  ASSERT_EQ(pc.size(), 2);
  for (int i = 0; i < 2; ++i)
    for (int k = 0; k < 3; ++k) {
      EXPECT_EQ(pc.coords(i, k), float(xyz[i][k]));
      EXPECT_EQ(pc.rgb(i, k), rgb[i][k]);
    }
  EXPECT_FALSE(pc.has_labels());
}

TEST(Ply, BinaryWriteRoundTripsCoordsRgbToUcharAndLabels) {
  bpc::testing::ScratchDir dir("ply");
  io::PointCloud pc;
  pc.coords.resize(3, 3);
  pc.coords << 0.1f, 0.2f, 0.3f, -1e-7f, 123456.75f, 3.0f, 0, 0, -0.0f;
  pc.rgb.resize(3, 3);
  pc.rgb << 0.0f, 0.5f, 1.0f, 0.2f, 0.002f, 0.998f, 0.3f, 0.7f, 0.1f;
  pc.labels = {3, -1, 1000000};
  for (bool ascii : {false, true}) {
    const auto path = dir / (ascii ? "a.ply" : "b.ply");
    io::WriteOptions wo;
    wo.ply_ascii = ascii;
    io::write_point_cloud(path, pc, wo);
    const io::PointCloud back = io::read_point_cloud(path);
    ASSERT_EQ(back.size(), 3);
    EXPECT_TRUE((back.coords.array() == pc.coords.array()).all()) << "ascii=" << ascii;
    // colours are stored as round(rgb*255)
    for (int i = 0; i < 3; ++i)
      for (int k = 0; k < 3; ++k) EXPECT_EQ(back.rgb(i, k), std::round(pc.rgb(i, k) * 255.0f) / 255.0f);
    EXPECT_EQ(back.labels, pc.labels);
    const std::string head(reinterpret_cast<const char*>(file_bytes(path).data()), 40);
    EXPECT_NE(head.find(ascii ? "format ascii" : "format binary_little_endian"), std::string::npos);
  }
}

TEST(Pcd, ReadsAsciiPackedUintRgbLabelAndSkipsMultiCountFields) {
  const std::string s =
      "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z normal rgb label\nSIZE 4 4 4 4 4 4\nTYPE F F F F U U\n"
      "COUNT 1 1 1 3 1 1\nWIDTH 2\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 2\nDATA ascii\n"
      "1 2 3 0 0 1 16711680 4\n-0.5 0.25 1e-2 1 0 0 255 9\n";
  const io::PointCloud pc = io::parse_pcd({reinterpret_cast<const uint8_t*>(s.data()), s.size()}, "a.pcd");
  ASSERT_EQ(pc.size(), 2);
  EXPECT_EQ(pc.coords(1, 0), -0.5f);
  EXPECT_EQ(pc.coords(1, 2), 0.01f);
  EXPECT_EQ(pc.rgb(0, 0), 1.0f);  // 0xFF0000
  EXPECT_EQ(pc.rgb(0, 1), 0.0f);
  EXPECT_EQ(pc.rgb(1, 2), 1.0f);  // 0x0000FF
  EXPECT_EQ(pc.labels, (std::vector<int32_t>{4, 9}));
}

namespace {
// A two-point PCD body with fields x y z rgb(F, packed) label(U4): point-major.
std::string pcd_header(const std::string& data) {
  return "VERSION 0.7\nFIELDS x y z rgb label\nSIZE 4 4 4 4 4\nTYPE F F F F U\nCOUNT 1 1 1 1 1\n"
         "WIDTH 2\nHEIGHT 1\nPOINTS 2\nDATA " + data + "\n";
}
const float kPcdXyz[2][3] = {{1.5f, -2.0f, 0.125f}, {3.0f, 4.0f, 5.0f}};
const uint32_t kPcdRgb[2] = {0x00336699u, 0x00FFFFFFu};
const uint32_t kPcdLabel[2] = {2, 5};
float bits_float(uint32_t u) {
  float f;
  std::memcpy(&f, &u, 4);
  return f;
}
void expect_pcd_points(const io::PointCloud& pc) {
  ASSERT_EQ(pc.size(), 2);
  for (int i = 0; i < 2; ++i)
    for (int k = 0; k < 3; ++k) EXPECT_EQ(pc.coords(i, k), kPcdXyz[i][k]);
  EXPECT_FLOAT_EQ(pc.rgb(0, 0), 0x33 / 255.0f);
  EXPECT_FLOAT_EQ(pc.rgb(0, 1), 0x66 / 255.0f);
  EXPECT_FLOAT_EQ(pc.rgb(0, 2), 0x99 / 255.0f);
  EXPECT_EQ(pc.rgb(1, 1), 1.0f);
  EXPECT_EQ(pc.labels, (std::vector<int32_t>{2, 5}));
}
}  // namespace

TEST(Pcd, ReadsBinaryWithRgbPackedInAFloat) {
  std::string s = pcd_header("binary");
  for (int i = 0; i < 2; ++i) {
    for (float v : kPcdXyz[i]) append_le(s, v);
    append_le(s, bits_float(kPcdRgb[i]));
    append_le(s, kPcdLabel[i]);
  }
  expect_pcd_points(io::parse_pcd({reinterpret_cast<const uint8_t*>(s.data()), s.size()}, "b.pcd"));
}

TEST(Pcd, ReadsBinaryCompressedFieldMajorLzf) {
  // field-major payload: x0 x1 y0 y1 z0 z1 rgb0 rgb1 label0 label1 (40 bytes)
  std::string raw;
  for (int k = 0; k < 3; ++k)
    for (int i = 0; i < 2; ++i) append_le(raw, kPcdXyz[i][k]);
  for (int i = 0; i < 2; ++i) append_le(raw, kPcdRgb[i]);
  for (int i = 0; i < 2; ++i) append_le(raw, kPcdLabel[i]);
  // an LZF stream of literal runs only (control byte = run length - 1, runs <= 32 bytes)
  std::string lzf;
  for (size_t p = 0; p < raw.size(); p += 32) {
    const size_t n = std::min<size_t>(32, raw.size() - p);
    lzf.push_back(char(n - 1));
    lzf.append(raw, p, n);
  }
  std::string s = pcd_header("binary_compressed");
  append_le(s, uint32_t(lzf.size()));
  append_le(s, uint32_t(raw.size()));
  s += lzf;
  expect_pcd_points(io::parse_pcd({reinterpret_cast<const uint8_t*>(s.data()), s.size()}, "c.pcd"));
}

TEST(Pcd, LzfBackReferencesMayOverlapTheirOwnOutput) {
  // "abc" literal, then a 6-byte copy from distance 3: ctrl (6-2)<<5, offset byte 3-1
  const uint8_t in[] = {2, 'a', 'b', 'c', 4 << 5, 2};
  const auto out = io::lzf_decompress(in, 9, "lzf");
  EXPECT_EQ(std::string(out.begin(), out.end()), "abcabcabc");
  // a long match: length byte follows when (ctrl >> 5) == 7: 7 + 3 + 2 = 12 bytes
  const uint8_t in2[] = {0, 'z', 7 << 5, 3, 0};
  const auto out2 = io::lzf_decompress(in2, 13, "lzf");
  EXPECT_EQ(std::string(out2.begin(), out2.end()), std::string(13, 'z'));
}

TEST(Xyz, ReadsColumnsSkippingCommentsAndScales255Colours) {
  const std::string s =
      "# x y z r g b label\n\n1 2 3 255 0 128 1  # trailing comment\n\t-1\t-2\t-3 0 255 0 4\r\n0,0,0,10,20,30,2\n";
  const io::PointCloud pc = io::parse_xyz(s, "a.xyz");
  ASSERT_EQ(pc.size(), 3);
  EXPECT_EQ(pc.coords(1, 2), -3.0f);
  EXPECT_FLOAT_EQ(pc.rgb(0, 2), 128.0f / 255.0f);
  EXPECT_EQ(pc.rgb(1, 1), 1.0f);
  EXPECT_EQ(pc.labels, (std::vector<int32_t>{1, 4, 2}));
}

TEST(Xyz, LayoutStringSkipsNormalColumns) {
  const std::string s = "0.1 0.2 0.3 0 1 0 12.000000\n0.4 0.5 0.6 1 0 0 14.000000\n";
  const io::PointCloud pc = io::parse_xyz(s, "part.txt", "xyz___l");
  ASSERT_EQ(pc.size(), 2);
  EXPECT_FALSE(pc.has_rgb());
  EXPECT_EQ(pc.coords(1, 1), 0.5f);
  EXPECT_EQ(pc.labels, (std::vector<int32_t>{12, 14}));
  // by column count, 0..1 colours stay as they are
  const io::PointCloud c = io::parse_xyz("1 2 3 0.5 0.25 1\n", "c.xyz");
  EXPECT_EQ(c.rgb(0, 1), 0.25f);
}

TEST(Npy, WriterRoundTripsFloat32AndFloat64WithColours) {
  bpc::testing::ScratchDir dir("npy");
  io::PointCloud pc;
  pc.coords.resize(2, 3);
  pc.coords << 1, 2, 3, 4.5f, -5, 1e-8f;
  pc.rgb.resize(2, 3);
  pc.rgb << 0.1f, 0.2f, 0.3f, 0.4f, 0.5f, 0.6f;
  for (bool f64 : {false, true}) {
    io::WriteOptions wo;
    wo.npz_float64 = f64;
    io::write_point_cloud(dir / "a.npy", pc, wo);
    const io::NpyArray a = io::parse_npy(file_bytes(dir / "a.npy"), "a.npy");
    EXPECT_EQ(a.descr, f64 ? "<f8" : "<f4");
    EXPECT_EQ(a.shape, (std::vector<int64_t>{2, 6}));
    const io::PointCloud back = io::read_point_cloud(dir / "a.npy");
    EXPECT_TRUE((back.coords.array() == pc.coords.array()).all());
    EXPECT_TRUE((back.rgb.array() == pc.rgb.array()).all());
    EXPECT_EQ(file_bytes(dir / "a.npy").size() % 16, (f64 ? 96u : 48u) % 16);  // 64-byte header + data
  }
}

TEST(Npy, ParsesFortranOrderBigEndianAndIntegerDtypes) {
  std::string h = "{'descr': '>i2', 'fortran_order': True, 'shape': (2,3), }";
  h.append((64 - (10 + h.size() + 1) % 64) % 64, ' ');
  h.push_back('\n');
  std::string s = std::string("\x93NUMPY\x01\x00", 8);
  append_le(s, uint16_t(h.size()));
  s += h;
  // Fortran order: columns first: a[0,0] a[1,0] a[0,1] a[1,1] a[0,2] a[1,2]
  for (int16_t v : {1, 4, 2, 5, 3, -6}) append_be(s, v);
  const io::NpyArray a = io::parse_npy({reinterpret_cast<const uint8_t*>(s.data()), s.size()}, "f.npy");
  EXPECT_EQ(a.values, (std::vector<double>{1, 2, 3, 4, 5, -6}));
}

TEST(Npz, ShapeTalkWriterRoundTripsAndHoldsOneStoredMember) {
  bpc::testing::ScratchDir dir("npz");
  io::PointCloud pc;
  pc.coords.resize(4, 3);
  pc.coords << 0, 0, 0, 1, 2, 3, -0.25f, 0.5f, 1e-3f, 7, 8, 9;
  for (bool f64 : {false, true}) {
    io::WriteOptions wo;
    wo.npz_float64 = f64;
    io::write_point_cloud(dir / "s.npz", pc, wo);
    const auto members = io::read_zip(file_bytes(dir / "s.npz"), "s.npz");
    ASSERT_EQ(members.size(), 1u);
    EXPECT_EQ(members[0].name, "pointcloud.npy");
    const auto arrays = io::read_npz_arrays(dir / "s.npz");
    EXPECT_EQ(arrays.at("pointcloud").descr, f64 ? "<f8" : "<f4");
    EXPECT_EQ(arrays.at("pointcloud").shape, (std::vector<int64_t>{4, 3}));
    const io::PointCloud back = io::read_point_cloud(dir / "s.npz");
    EXPECT_TRUE((back.coords.array() == pc.coords.array()).all());
  }
}

namespace {
// A zip with one deflated member, built with zlib directly (raw deflate, method 8).
std::string deflated_zip(const std::string& name, const std::vector<uint8_t>& data) {
  std::vector<uint8_t> comp(compressBound(uLong(data.size())) + 64);
  z_stream zs{};
  deflateInit2(&zs, 9, Z_DEFLATED, -MAX_WBITS, 8, Z_DEFAULT_STRATEGY);
  zs.next_in = const_cast<Bytef*>(data.data());
  zs.avail_in = uInt(data.size());
  zs.next_out = comp.data();
  zs.avail_out = uInt(comp.size());
  deflate(&zs, Z_FINISH);
  comp.resize(zs.total_out);
  deflateEnd(&zs);
  const uint32_t crc = uint32_t(crc32(0, data.data(), uInt(data.size())));
  std::string s;
  append_le(s, uint32_t(0x04034b50)); append_le(s, uint16_t(20)); append_le(s, uint16_t(0));
  append_le(s, uint16_t(8)); append_le(s, uint32_t(0)); append_le(s, crc);
  append_le(s, uint32_t(comp.size())); append_le(s, uint32_t(data.size()));
  append_le(s, uint16_t(name.size())); append_le(s, uint16_t(0));
  s += name;
  s.append(comp.begin(), comp.end());
  const uint32_t cd = uint32_t(s.size());
  append_le(s, uint32_t(0x02014b50)); append_le(s, uint16_t(20)); append_le(s, uint16_t(20));
  append_le(s, uint16_t(0)); append_le(s, uint16_t(8)); append_le(s, uint32_t(0)); append_le(s, crc);
  append_le(s, uint32_t(comp.size())); append_le(s, uint32_t(data.size()));
  append_le(s, uint16_t(name.size())); append_le(s, uint16_t(0)); append_le(s, uint16_t(0));
  append_le(s, uint16_t(0)); append_le(s, uint16_t(0)); append_le(s, uint32_t(0)); append_le(s, uint32_t(0));
  s += name;
  const uint32_t cd_size = uint32_t(s.size()) - cd;
  append_le(s, uint32_t(0x06054b50)); append_le(s, uint16_t(0)); append_le(s, uint16_t(0));
  append_le(s, uint16_t(1)); append_le(s, uint16_t(1)); append_le(s, cd_size); append_le(s, cd);
  append_le(s, uint16_t(0));
  return s;
}
}  // namespace

TEST(Npz, ReadsDeflatedPointECoordsWithRgbChannels) {
  bpc::testing::ScratchDir dir("npz");
  const float coords[6] = {1, 2, 3, 4, 5, 6};
  const float r[2] = {0.25f, 1.0f};
  // Point-E keys: coords [N,3] plus R, G, B [N]; only coords is deflated here (mixed archive
  // is unusual, so test deflate on its own and the channels via the stored writer below)
  write_bytes(dir / "d.npz", deflated_zip("coords.npy", io::encode_npy_f32(coords, {2, 3})));
  const io::PointCloud a = io::read_point_cloud(dir / "d.npz");
  ASSERT_EQ(a.size(), 2);
  EXPECT_EQ(a.coords(1, 2), 6.0f);
  EXPECT_FALSE(a.has_rgb());

  std::vector<io::ZipMember> m = {{"coords.npy", io::encode_npy_f32(coords, {2, 3})},
                                  {"R.npy", io::encode_npy_f32(r, {2})},
                                  {"G.npy", io::encode_npy_f32(r, {2})},
                                  {"B.npy", io::encode_npy_f32(r, {2})}};
  write_bytes(dir / "p.npz", io::write_zip_stored(m));
  const io::PointCloud b = io::read_point_cloud(dir / "p.npz");
  ASSERT_TRUE(b.has_rgb());
  EXPECT_EQ(b.rgb(0, 1), 0.25f);
  EXPECT_EQ(b.rgb(1, 2), 1.0f);
}

namespace {
const char* kTwoSquares =
    "# unit square in z=0 (group Seat) and a 1x3 rectangle in z=5 (group Tube)\n"
    "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n"
    "g Seat\nvt 0 0\nvn 0 0 1\nf 1/1/1 2/1/1 3/1/1 4/1/1\n"
    "v 0 0 5\nv 3 0 5\nv 3 1 5\nv 0 1 5\n"
    "o Tube\nf -4//1 -3//1 -2//1\nf 5/1 7/1 8/1\n";
}

TEST(Obj, ParsesQuadsRelativeIndicesSlashFormsAndGroups) {
  const io::ObjMesh m = io::parse_obj(kTwoSquares, "two.obj");
  EXPECT_EQ(m.vertices.rows(), 8);
  EXPECT_EQ(m.face_count, 3);
  ASSERT_EQ(m.triangles.size(), 4u);  // the quad fans into two triangles
  EXPECT_EQ(m.triangles[1], (std::array<int, 3>{0, 2, 3}));
  EXPECT_EQ(m.triangles[2], (std::array<int, 3>{4, 5, 6}));  // -4..-2 after 8 vertices
  EXPECT_EQ(m.group_names, (std::vector<std::string>{"Seat", "Tube"}));
  EXPECT_EQ(m.triangle_group, (std::vector<int>{0, 0, 1, 1}));
}

TEST(Obj, SamplesOnTheSurfaceInProportionToAreaWithGroupLabels) {
  const io::ObjMesh m = io::parse_obj(kTwoSquares, "two.obj");
  const int n = 20000;
  const io::PointCloud pc = io::sample_mesh(m, n, 7, "two.obj");
  ASSERT_EQ(pc.size(), n);
  EXPECT_EQ(pc.label_names, m.group_names);
  int seat = 0;
  for (int i = 0; i < n; ++i) {
    const float x = pc.coords(i, 0), y = pc.coords(i, 1), z = pc.coords(i, 2);
    ASSERT_TRUE(pc.labels[i] == 0 || pc.labels[i] == 1);
    if (pc.labels[i] == 0) {
      ++seat;
      EXPECT_EQ(z, 0.0f);
      EXPECT_TRUE(x >= 0 && x <= 1 && y >= 0 && y <= 1);
    } else {
      EXPECT_EQ(z, 5.0f);
      EXPECT_TRUE(x >= 0 && x <= 3 && y >= 0 && y <= 1);
    }
  }
  // areas 1 and 3: a quarter of the samples on the seat (binomial sd 0.003)
  EXPECT_NEAR(double(seat) / n, 0.25, 0.015);
  // uniform within the unit square: the mean x of seat points is 1/2
  double mean_x = 0;
  for (int i = 0; i < n; ++i)
    if (pc.labels[i] == 0) mean_x += pc.coords(i, 0);
  EXPECT_NEAR(mean_x / seat, 0.5, 0.02);
}

TEST(Obj, SamplingIsDeterministicForASeed) {
  const io::ObjMesh m = io::parse_obj(kTwoSquares, "two.obj");
  const io::PointCloud a = io::sample_mesh(m, 500, 42, "s"), b = io::sample_mesh(m, 500, 42, "s"),
                       c = io::sample_mesh(m, 500, 43, "s");
  EXPECT_TRUE((a.coords.array() == b.coords.array()).all());
  EXPECT_EQ(a.labels, b.labels);
  EXPECT_FALSE((a.coords.array() == c.coords.array()).all());
}

TEST(Obj, InterpolatesVertexColoursWhenEveryVertexHasOne) {
  const io::ObjMesh m = io::parse_obj("v 0 0 0 1 0 0\nv 1 0 0 1 0 0\nv 0 1 0 1 0 0\nf 1 2 3\n", "c.obj");
  const io::PointCloud pc = io::sample_mesh(m, 50, 1, "c.obj");
  ASSERT_TRUE(pc.has_rgb());
  for (int i = 0; i < 50; ++i) {
    EXPECT_NEAR(pc.rgb(i, 0), 1.0f, 1e-6);
    EXPECT_EQ(pc.rgb(i, 1), 0.0f);
  }
  EXPECT_EQ(pc.label_names, (std::vector<std::string>{"default"}));
}

TEST(Read, DispatchesOnExtensionCaseInsensitively) {
  bpc::testing::ScratchDir dir("read");
  write_bytes(dir / "A.XYZ", "1 2 3\n");
  EXPECT_EQ(io::read_point_cloud(dir / "A.XYZ").size(), 1);
  write_bytes(dir / "m.OBJ", kTwoSquares);
  io::ReadOptions ro;
  ro.obj_samples = 123;
  EXPECT_EQ(io::read_point_cloud(dir / "m.OBJ", ro).size(), 123);
}

// A text array beside the cloud (e.g. part names as '<U4') is skipped, not a
// reason to reject the file; a numeric member with a bad dtype still is.
TEST(Npz, TextArraysBesideTheCloudAreSkipped) {
  bpc::testing::ScratchDir dir("npz-text");
  const float coords[6] = {0.f, 1.f, 2.f, 3.f, 4.f, 5.f};
  // npy v1.0 of a '<U4' array of shape (2,): 8 UTF-32 code units.
  std::string header = "{'descr': '<U4', 'fortran_order': False, 'shape': (2,), }";
  while ((10 + header.size() + 1) % 64) header += ' ';
  header += '\n';
  std::vector<uint8_t> text = {0x93, 'N', 'U', 'M', 'P', 'Y', 1, 0, uint8_t(header.size() & 0xff), uint8_t(header.size() >> 8)};
  text.insert(text.end(), header.begin(), header.end());
  for (const char* w : {"leg\0", "seat"})
    for (int i = 0; i < 4; ++i) {
      const uint8_t c[4] = {uint8_t(w[i]), 0, 0, 0};
      text.insert(text.end(), c, c + 4);
    }
  write_bytes(dir / "t.npz", io::write_zip_stored({{"pointcloud.npy", io::encode_npy_f32(coords, {2, 3})},
                                                   {"parts.npy", text}}));
  const io::PointCloud pc = io::read_point_cloud(dir / "t.npz");
  ASSERT_EQ(pc.size(), 2);
  EXPECT_FLOAT_EQ(pc.coords(1, 2), 5.f);
  EXPECT_EQ(io::read_npz_arrays(dir / "t.npz").count("parts"), 0u);
}
