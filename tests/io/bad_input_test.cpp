// Bad files: each raises a bpc::InputError that names the file and the field at fault;
// nothing crashes (test.sh runs this suite under ASan+UBSan).
#include <random>

#include "blendedpc/io/npy.hpp"
#include "blendedpc/io/pcd.hpp"
#include "blendedpc/io/ply.hpp"
#include "blendedpc/io/read.hpp"
#include "blendedpc/io/zip.hpp"
#include "io_test_util.hpp"
#include "testing/testing.hpp"

namespace fs = std::filesystem;
namespace io = bpc::io;
using namespace bpc::io::test;
using bpc::testing::contains;

namespace {

class BadInput : public ::testing::Test {
 protected:
  bpc::testing::ScratchDir dir{"bad"};
  // Writes `bytes` to `name`, reads it, returns the InputError message (checked to name the file).
  std::string error_reading(const std::string& name, const std::string& bytes, const io::ReadOptions& ro = {}) {
    const fs::path p = dir / name;
    write_bytes(p, bytes);
    const std::string msg = input_error([&] { io::read_point_cloud(p, ro); });
    EXPECT_NE(msg.find(name), std::string::npos) << "message does not name the file: " << msg;
    return msg;
  }
};

const std::string kPlyHeader3 =
    "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
    "property float z\nend_header\n";

std::string ply_binary(int n_written, const std::string& header = kPlyHeader3) {
  std::string s = header;
  for (int i = 0; i < n_written * 3; ++i) append_le(s, float(i));
  return s;
}

}  // namespace

TEST_F(BadInput, PlyBinaryShorterThanItsHeaderSays) {
  const std::string msg = error_reading("short.ply", ply_binary(2));
  EXPECT_TRUE(contains(msg, "vertex")) << msg;
  EXPECT_TRUE(contains(msg, "truncated")) << msg;
}

TEST_F(BadInput, PlyAsciiHeaderCountsThatLie) {
  const std::string h = "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\nend_header\n";
  std::string msg = error_reading("fewer.ply", h + "0 0 0\n1 1 1\n2 2 2\n");
  EXPECT_TRUE(contains(msg, "element vertex") && contains(msg, "4")) << msg;
  std::string h2 = h;
  h2.replace(h2.find("vertex 4"), 8, "vertex 2");
  msg = error_reading("more.ply", h2 + "0 0 0\n1 1 1\n2 2 2\n");
  EXPECT_TRUE(contains(msg, "header")) << msg;
  // a count far beyond the file's size is refused before anything is allocated
  std::string h3 = kPlyHeader3;
  h3.replace(h3.find("vertex 3"), 8, "vertex 999999999999");
  msg = error_reading("huge.ply", ply_binary(3, h3));
  EXPECT_TRUE(contains(msg, "999999999999")) << msg;
}

TEST_F(BadInput, PlyNonNumericField) {
  const std::string h = "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nend_header\n";
  const std::string msg = error_reading("text.ply", h + "0 abc 0\n");
  EXPECT_TRUE(contains(msg, "'y'") && contains(msg, "abc")) << msg;
}

TEST_F(BadInput, PlyWithoutZ) {
  const std::string msg = error_reading(
      "noz.ply", "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nend_header\n1 2\n");
  EXPECT_TRUE(contains(msg, "'z'")) << msg;
}

TEST_F(BadInput, PlyWithoutEndHeaderOrMagic) {
  EXPECT_TRUE(contains(error_reading("nohead.ply", "ply\nformat ascii 1.0\nelement vertex 1\n"), "end_header"));
  EXPECT_TRUE(contains(error_reading("magic.ply", "PK\x03\x04 not a ply"), "ply"));
}

TEST_F(BadInput, NanAndInfCoordinates) {
  const std::string h = "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\nend_header\n";
  std::string msg = error_reading("nan.ply", h + "0 0 0\n1 nan 1\n");
  EXPECT_TRUE(contains(msg, "point 1") && contains(msg, "NaN")) << msg;
  msg = error_reading("inf.xyz", "0 0 0\n1 1 inf\n");
  EXPECT_TRUE(contains(msg, "point 1 coordinate z")) << msg;
  msg = error_reading("big.xyz", "0 0 1e999\n");  // overflows to Inf
  EXPECT_TRUE(contains(msg, "not finite")) << msg;
}

TEST_F(BadInput, EmptyClouds) {
  const std::string h = "ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty float y\nproperty float z\nend_header\n";
  EXPECT_TRUE(contains(error_reading("empty.ply", h), "empty"));
  EXPECT_TRUE(contains(error_reading("empty.xyz", "# only a comment\n\n"), "empty"));
  float none[1] = {0};
  const auto npy = io::encode_npy_f32(none, {0, 3});
  EXPECT_TRUE(contains(error_reading("empty.npy", std::string(npy.begin(), npy.end())), "empty"));
}

TEST_F(BadInput, NpyTruncatedDataAndHeader) {
  const float v[6] = {1, 2, 3, 4, 5, 6};
  const auto full = io::encode_npy_f32(v, {2, 3});
  std::string msg = error_reading("trunc.npy", std::string(full.begin(), full.end() - 5));
  EXPECT_TRUE(contains(msg, "truncated") && contains(msg, "shape")) << msg;
  msg = error_reading("head.npy", std::string(full.begin(), full.begin() + 30));
  EXPECT_TRUE(contains(msg, "header")) << msg;
  const auto wrong = io::encode_npy_f32(v, {3, 2});
  msg = error_reading("shape.npy", std::string(wrong.begin(), wrong.end()));
  EXPECT_TRUE(contains(msg, "[N,3]")) << msg;
}

TEST_F(BadInput, NpzTruncatedCorruptOrWithoutTheKey) {
  const float v[6] = {1, 2, 3, 4, 5, 6};
  const auto good = io::write_zip_stored({{"pointcloud.npy", io::encode_npy_f32(v, {2, 3})}});
  std::string msg = error_reading("half.npz", std::string(good.begin(), good.begin() + long(good.size() / 2)));
  EXPECT_TRUE(contains(msg, "truncated")) << msg;
  std::string flipped(good.begin(), good.end());
  flipped[140] ^= 0x40;  // a byte of the array data
  msg = error_reading("crc.npz", flipped);
  EXPECT_TRUE(contains(msg, "CRC")) << msg;
  const auto other = io::write_zip_stored({{"points.npy", io::encode_npy_f32(v, {2, 3})}});
  msg = error_reading("key.npz", std::string(other.begin(), other.end()));
  EXPECT_TRUE(contains(msg, "'pointcloud'") && contains(msg, "points")) << msg;
}

TEST_F(BadInput, PcdTruncatedLyingOrCorrupt) {
  const std::string h = "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 3\nHEIGHT 1\nPOINTS 3\nDATA ";
  std::string msg = error_reading("short.pcd", h + "ascii\n0 0 0\n1 1 1\n");
  EXPECT_TRUE(contains(msg, "3 points")) << msg;
  std::string bin = h + "binary\n";
  for (int i = 0; i < 7; ++i) append_le(bin, float(i));
  msg = error_reading("short_bin.pcd", bin);
  EXPECT_TRUE(contains(msg, "truncated")) << msg;
  std::string comp = h + "binary_compressed\n";
  append_le(comp, uint32_t(4));
  append_le(comp, uint32_t(36));
  comp += std::string("\x05" "abc", 4);  // literal run of 6 with only 3 bytes
  msg = error_reading("lzf.pcd", comp);
  EXPECT_TRUE(contains(msg, "corrupt")) << msg;
  msg = error_reading("nox.pcd", "FIELDS a b c\nSIZE 4 4 4\nTYPE F F F\nPOINTS 1\nDATA ascii\n1 2 3\n");
  EXPECT_TRUE(contains(msg, "x, y, z")) << msg;
}

TEST_F(BadInput, XyzRaggedOrNonNumeric) {
  EXPECT_TRUE(contains(error_reading("ragged.xyz", "1 2 3\n4 5 6 7\n"), "line 2"));
  EXPECT_TRUE(contains(error_reading("word.xyz", "1 2 3\n4 five 6\n"), "five"));
  EXPECT_TRUE(contains(error_reading("two.xyz", "1 2\n"), "columns"));
}

TEST_F(BadInput, ObjBadIndicesOrNothingToSample) {
  EXPECT_TRUE(contains(error_reading("range.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n"), "out of range"));
  EXPECT_TRUE(contains(error_reading("zero.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n"), "index 0"));
  EXPECT_TRUE(contains(error_reading("rel.obj", "v 0 0 0\nf -1 -2 -3\n"), "relative index"));
  EXPECT_TRUE(contains(error_reading("flat.obj", "v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n"), "non-zero area"));
  EXPECT_TRUE(contains(error_reading("verts.obj", "v 0 x 0\n"), "vertex y"));
}

TEST_F(BadInput, UnknownExtensionAndMissingFile) {
  EXPECT_TRUE(contains(error_reading("cloud.stl", "solid x\n"), "unknown point-cloud extension"));
  const std::string msg = input_error([&] { io::read_point_cloud(dir / "absent.ply"); });
  EXPECT_TRUE(contains(msg, "absent.ply") && contains(msg, "not found")) << msg;
  io::PointCloud pc;
  pc.coords = io::Coords::Zero(1, 3);
  EXPECT_TRUE(contains(input_error([&] { io::write_point_cloud(dir / "out.stl", pc); }), "out.stl"));
}

// Every prefix and many random byte flips of small valid files: each either reads or raises
// InputError (never another exception, never a crash under the sanitizers).
TEST_F(BadInput, EveryPrefixAndRandomCorruptionOfValidFilesFailsCleanly) {
  const float v[12] = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12};
  const auto npy = io::encode_npy_f32(v, {4, 3});
  const auto npz = io::write_zip_stored({{"pointcloud.npy", npy}});
  std::string pcdc =
      "VERSION 0.7\nFIELDS x y z label\nSIZE 4 4 4 4\nTYPE F F F U\nCOUNT 1 1 1 1\nWIDTH 1\nHEIGHT 1\nPOINTS 1\nDATA "
      "binary_compressed\n";
  append_le(pcdc, uint32_t(17));
  append_le(pcdc, uint32_t(16));
  pcdc.push_back(15);
  for (float f : {1.0f, 2.0f, 3.0f}) append_le(pcdc, f);
  append_le(pcdc, uint32_t(4));
  const std::vector<std::pair<std::string, std::string>> files = {
      {"f.ply", ply_binary(3)},
      {"a.ply", "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\n"
                "property uchar red\nproperty uchar green\nproperty uchar blue\nelement face 1\n"
                "property list uchar int vertex_indices\nend_header\n0 0 0 1 2 3\n1 1 1 4 5 6\n3 0 1 1\n"},
      {"f.npy", std::string(npy.begin(), npy.end())},
      {"f.npz", std::string(npz.begin(), npz.end())},
      {"f.pcd", pcdc},
      {"f.xyz", "1 2 3 4\n5 6 7 8\n"},
      {"f.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 1\ng a\nf 1 2 3\nf -1 -2 -3 1\n"},
  };
  io::ReadOptions ro;
  ro.obj_samples = 16;
  std::mt19937 rng(1);
  int failures = 0, reads = 0;
  for (const auto& [name, good] : files) {
    const fs::path p = dir / name;
    auto attempt = [&](const std::string& bytes) {
      write_bytes(p, bytes);
      try {
        io::read_point_cloud(p, ro);
        ++reads;
      } catch (const bpc::InputError& e) {
        ++failures;
        EXPECT_NE(std::string(e.what()).find(name), std::string::npos) << e.what();
      }
    };
    attempt(good);
    for (size_t n = 0; n < good.size(); ++n) attempt(good.substr(0, n));
    for (int t = 0; t < 150; ++t) {
      std::string bad = good;
      const int flips = 1 + int(rng() % 3);
      for (int f = 0; f < flips; ++f) bad[rng() % bad.size()] = char(rng() & 0xFF);
      attempt(bad);
    }
  }
  std::printf("[ info ] corrupted inputs: %d read, %d rejected with InputError\n", reads, failures);
  EXPECT_GT(failures, 0);
}
