// Compressed inputs made by the reference implementations, read by ours:
// PCD binary_compressed with LZF streams from liblzf's own lzf_compress
// (Debian liblzf-dev, linked into this test only), and an .npz written by
// numpy.savez_compressed (deflated zip members) through /usr/bin/python3.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include "blendedpc/core/error.hpp"
#include "blendedpc/io/npy.hpp"
#include "blendedpc/io/pcd.hpp"
#include "blendedpc/io/read.hpp"
#include "testing/testing.hpp"

#if defined(BLENDEDPC_HAVE_LIBLZF)
extern "C" {
#include <lzf.h>
}
#endif

namespace {

using bpc::testing::ScratchDir;

struct Cloud {
  std::vector<float> x, y, z;
  std::vector<uint32_t> rgb;
  std::vector<int32_t> label;
};

// Points on a noisy helix: smooth enough that LZF finds back references,
// noisy enough that it also emits literal runs.
Cloud make_cloud(int n, uint32_t seed) {
  std::mt19937 g(seed);
  std::uniform_real_distribution<float> u(-0.01f, 0.01f);
  Cloud c;
  for (int i = 0; i < n; ++i) {
    const float t = 0.05f * float(i);
    c.x.push_back(std::cos(t) * 0.4f + (i % 7 == 0 ? u(g) : 0.f));
    c.y.push_back(0.002f * float(i % 200));
    c.z.push_back(std::sin(t) * 0.4f);
    c.rgb.push_back(uint32_t(i % 3 == 0 ? 0xff2040 : 0x30a0c0));
    c.label.push_back(i % 4);
  }
  return c;
}

#if defined(BLENDEDPC_HAVE_LIBLZF)
// PCL's binary_compressed body: u32 compressed size, u32 uncompressed size,
// then the LZF stream of the fields one after another (all x, all y, ...).
std::vector<uint8_t> pcd_binary_compressed(const Cloud& c, unsigned* csize_out) {
  const size_t n = c.x.size();
  std::vector<uint8_t> soa(n * 20);
  size_t o = 0;
  auto put = [&](const void* p, size_t bytes) {
    std::memcpy(soa.data() + o, p, bytes);
    o += bytes;
  };
  put(c.x.data(), 4 * n);
  put(c.y.data(), 4 * n);
  put(c.z.data(), 4 * n);
  put(c.rgb.data(), 4 * n);
  put(c.label.data(), 4 * n);
  std::vector<uint8_t> comp(soa.size() * 2 + 64);
  const unsigned cs = lzf_compress(soa.data(), unsigned(soa.size()), comp.data(), unsigned(comp.size()));
  EXPECT_GT(cs, 0u);
  EXPECT_LT(cs, soa.size()) << "the stream should really compress (back references)";
  *csize_out = cs;
  const std::string header = "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS x y z rgb label\n"
                             "SIZE 4 4 4 4 4\nTYPE F F F U I\nCOUNT 1 1 1 1 1\nWIDTH " + std::to_string(n) +
                             "\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS " + std::to_string(n) +
                             "\nDATA binary_compressed\n";
  std::vector<uint8_t> file(header.begin(), header.end());
  const uint32_t words[2] = {cs, uint32_t(soa.size())};
  const auto* wb = reinterpret_cast<const uint8_t*>(words);
  file.insert(file.end(), wb, wb + 8);
  file.insert(file.end(), comp.begin(), comp.begin() + cs);
  return file;
}
#endif

TEST(CompressedReal, PcdBinaryCompressedFromLiblzf) {
#if !defined(BLENDEDPC_HAVE_LIBLZF)
  GTEST_SKIP() << "liblzf-dev not installed (scripts/setup.sh installs it)";
#else
  ScratchDir dir("pcd-lzf");
  for (int n : {1, 37, 5000}) {
    const Cloud c = make_cloud(n, uint32_t(n));
    unsigned cs = 0;
    const auto bytes = pcd_binary_compressed(c, &cs);
    const auto path = dir / ("c" + std::to_string(n) + ".pcd");
    std::ofstream(path, std::ios::binary).write(reinterpret_cast<const char*>(bytes.data()), std::streamsize(bytes.size()));
    const bpc::io::PointCloud pc = bpc::io::read_pcd(path);
    ASSERT_EQ(pc.size(), n);
    ASSERT_TRUE(pc.has_rgb());
    ASSERT_TRUE(pc.has_labels());
    for (int i = 0; i < n; ++i) {
      ASSERT_EQ(pc.coords(i, 0), c.x[size_t(i)]) << i;
      ASSERT_EQ(pc.coords(i, 1), c.y[size_t(i)]) << i;
      ASSERT_EQ(pc.coords(i, 2), c.z[size_t(i)]) << i;
      ASSERT_EQ(pc.labels[size_t(i)], c.label[size_t(i)]) << i;
      const uint32_t rgb = c.rgb[size_t(i)];
      EXPECT_NEAR(pc.rgb(i, 0), float((rgb >> 16) & 255) / 255.f, 1e-6) << i;
      EXPECT_NEAR(pc.rgb(i, 2), float(rgb & 255) / 255.f, 1e-6) << i;
    }
    // the same stream cut short: an error naming the file, not a crash
    auto cut = bytes;
    cut.resize(cut.size() - std::min<size_t>(cs / 2 + 1, cut.size()));
    EXPECT_THROW(bpc::io::parse_pcd(cut, "cut.pcd"), bpc::InputError) << n;
  }
#endif
}

TEST(CompressedReal, NpzFromNumpySavezCompressed) {
  if (std::system("/usr/bin/python3 -c 'import numpy' >/dev/null 2>&1") != 0)
    GTEST_SKIP() << "/usr/bin/python3 with numpy is needed to write the .npz";
  ScratchDir dir("npz-deflate");
  const auto path = dir / "shape.npz";
  // ShapeTalk's layout (a 'pointcloud' [N,3] member), deflated; float32 and a
  // float64 extra member; values the test recomputes independently.
  const std::string py =
      "import numpy as np, zipfile, sys\n"
      "i = np.arange(3000, dtype=np.float64)\n"
      "pc = np.stack([np.cos(0.05 * i) * 0.4, 0.002 * (i % 200), np.sin(0.05 * i) * 0.4], 1).astype(np.float32)\n"
      "np.savez_compressed(sys.argv[1], pointcloud=pc, extra=i)\n"
      "z = zipfile.ZipFile(sys.argv[1])\n"
      "assert all(m.compress_type == zipfile.ZIP_DEFLATED for m in z.infolist()), 'not deflated'\n";
  std::ofstream(dir / "make.py") << py;
  std::string out;
  ASSERT_EQ(bpc::testing::run_command("/usr/bin/python3 " + (dir / "make.py").string() + " " + path.string(), &out), 0)
      << out;
  const auto arrays = bpc::io::read_npz_arrays(path);
  ASSERT_EQ(arrays.count("pointcloud"), 1u);
  ASSERT_EQ(arrays.count("extra"), 1u);
  EXPECT_EQ(arrays.at("extra").values.size(), 3000u);
  EXPECT_EQ(arrays.at("extra").values[2999], 2999.0);
  const bpc::io::PointCloud pc = bpc::io::read_npz(path);
  ASSERT_EQ(pc.size(), 3000);
  for (int i = 0; i < 3000; ++i) {
    const double t = 0.05 * i;
    // numpy's cos/sin and ours may differ by an ulp in double: 1e-7 covers the float32 rounding
    ASSERT_NEAR(pc.coords(i, 0), std::cos(t) * 0.4, 1e-7) << i;
    ASSERT_NEAR(pc.coords(i, 1), 0.002 * (i % 200), 1e-7) << i;
    ASSERT_NEAR(pc.coords(i, 2), std::sin(t) * 0.4, 1e-7) << i;
  }
}

}  // namespace
