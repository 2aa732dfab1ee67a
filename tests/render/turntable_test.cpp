// The turntable APNG (render/turntable.hpp): parsed here chunk by chunk (CRC,
// acTL/fcTL/fdAT, sequence numbers), each frame re-wrapped as a plain PNG and
// decoded by libpng, and compared with the static renderer's views.
#include <gtest/gtest.h>
#include <zlib.h>

#include <cmath>
#include <cstring>
#include <fstream>

#include "blendedpc/core/error.hpp"
#include "blendedpc/core/fileutil.hpp"
#include "blendedpc/render/png.hpp"
#include "blendedpc/render/render.hpp"
#include "blendedpc/render/turntable.hpp"
#include "testing/testing.hpp"

namespace fs = std::filesystem;
using namespace bpc::render;

namespace {

// An L of points (a long arm along +x, a short one along +y) and a post up +z:
// no turn about z maps it onto itself, so every view differs.
bpc::io::PointCloud l_shape() {
  bpc::io::PointCloud pc;
  pc.coords.resize(300, 3);
  for (int i = 0; i < 300; ++i) {
    const float t = float(i % 100) / 100.f;
    if (i < 100) pc.coords.row(i) << -0.3f + 0.7f * t, -0.3f, -0.2f;
    else if (i < 200) pc.coords.row(i) << -0.3f, -0.3f + 0.35f * t, -0.2f;
    else pc.coords.row(i) << 0.4f, -0.3f, -0.2f + 0.5f * t;
  }
  return pc;
}

uint32_t be32(const uint8_t* p) { return uint32_t(p[0]) << 24 | uint32_t(p[1]) << 16 | uint32_t(p[2]) << 8 | p[3]; }

struct Chunk {
  std::string type;
  std::vector<uint8_t> data;
};

std::vector<Chunk> parse_chunks(const std::vector<uint8_t>& f) {
  static const uint8_t sig[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  EXPECT_GE(f.size(), 8u);
  EXPECT_EQ(std::memcmp(f.data(), sig, 8), 0);
  std::vector<Chunk> r;
  size_t i = 8;
  while (i + 12 <= f.size()) {
    const uint32_t n = be32(&f[i]);
    EXPECT_LE(i + 12 + n, f.size());
    Chunk c;
    c.type.assign(reinterpret_cast<const char*>(&f[i + 4]), 4);
    c.data.assign(f.begin() + long(i + 8), f.begin() + long(i + 8 + n));
    EXPECT_EQ(uint32_t(crc32(0, &f[i + 4], uInt(n + 4))), be32(&f[i + 8 + n])) << "CRC of " << c.type;
    r.push_back(std::move(c));
    i += 12 + n;
  }
  EXPECT_EQ(i, f.size());
  return r;
}

std::vector<uint8_t> read_bytes(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), {}};
}

void put_chunk(std::vector<uint8_t>& out, const std::string& type, const std::vector<uint8_t>& d) {
  for (int s = 24; s >= 0; s -= 8) out.push_back(uint8_t(d.size() >> s));
  const size_t at = out.size();
  out.insert(out.end(), type.begin(), type.end());
  out.insert(out.end(), d.begin(), d.end());
  const uint32_t crc = uint32_t(crc32(0, &out[at], uInt(out.size() - at)));
  for (int s = 24; s >= 0; s -= 8) out.push_back(uint8_t(crc >> s));
}

// The frames of an APNG, each decoded by libpng from a plain PNG made of the
// file's IHDR and that frame's data (IDAT, or fdAT less its sequence number).
std::vector<Image> decode_frames(const fs::path& path, const bpc::testing::ScratchDir& dir, uint32_t* num_frames,
                                 int* delay_num, int* delay_den) {
  auto chunks = parse_chunks(read_bytes(path));
  EXPECT_GE(chunks.size(), 4u);
  EXPECT_EQ(chunks.front().type, "IHDR");
  EXPECT_EQ(chunks.back().type, "IEND");
  const Chunk ihdr = chunks.front();
  std::vector<std::vector<uint8_t>> data;
  uint32_t expect_seq = 0;
  *num_frames = 0;
  for (const auto& c : chunks) {
    if (c.type == "acTL") {
      *num_frames = be32(c.data.data());
      EXPECT_EQ(be32(c.data.data() + 4), 0u);  // loops forever
    } else if (c.type == "fcTL") {
      EXPECT_EQ(c.data.size(), 26u);
      EXPECT_EQ(be32(c.data.data()), expect_seq++);
      EXPECT_EQ(be32(c.data.data() + 4), be32(ihdr.data.data()));      // whole-image frames
      EXPECT_EQ(be32(c.data.data() + 8), be32(ihdr.data.data() + 4));
      *delay_num = c.data[20] << 8 | c.data[21];
      *delay_den = c.data[22] << 8 | c.data[23];
      data.emplace_back();
    } else if (c.type == "IDAT") {
      EXPECT_EQ(data.size(), 1u);  // frame 0 is the default image
      data.back().insert(data.back().end(), c.data.begin(), c.data.end());
    } else if (c.type == "fdAT") {
      EXPECT_EQ(be32(c.data.data()), expect_seq++);
      data.back().insert(data.back().end(), c.data.begin() + 4, c.data.end());
    }
  }
  std::vector<Image> frames;
  for (size_t k = 0; k < data.size(); ++k) {
    std::vector<uint8_t> png = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
    put_chunk(png, "IHDR", ihdr.data);
    put_chunk(png, "IDAT", data[k]);
    put_chunk(png, "IEND", {});
    const fs::path f = dir / ("frame" + std::to_string(k) + ".png");
    bpc::write_file_atomically(f, png.data(), png.size());
    frames.push_back(read_png(f));
  }
  return frames;
}

// Fraction of bytes that differ by more than 2 levels.
double differing(const Image& a, const Image& b) {
  EXPECT_EQ(a.width, b.width);
  EXPECT_EQ(a.height, b.height);
  if (a.rgb.size() != b.rgb.size()) return 1.0;
  size_t n = 0;
  for (size_t i = 0; i < a.rgb.size(); ++i) n += std::abs(int(a.rgb[i]) - int(b.rgb[i])) > 2;
  return double(n) / double(a.rgb.size());
}

}  // namespace

TEST(Turntable, CameraTurnsAboutTheUpAxis) {
  const Camera base;  // eye (1.7, 1.7, 1.7)
  const Camera quarter = turntable_camera(base, 1, 4);
  EXPECT_NEAR(quarter.eye.x(), -1.7f, 1e-5f);
  EXPECT_NEAR(quarter.eye.y(), 1.7f, 1e-5f);
  EXPECT_NEAR(quarter.eye.z(), 1.7f, 1e-6f);
  const Camera half = turntable_camera(base, 2, 4);
  EXPECT_NEAR(half.eye.x(), -1.7f, 1e-5f);
  EXPECT_NEAR(half.eye.y(), -1.7f, 1e-5f);
  EXPECT_EQ(turntable_camera(base, 0, 4).eye, base.eye);  // frame 0 is the static camera
  EXPECT_EQ(turntable_camera(base, 4, 4).eye, base.eye);
}

TEST(Turntable, ApngParsesWithEveryFrameAndMatchesTheStaticViews) {
  bpc::testing::ScratchDir dir("turntable");
  const auto cloud = l_shape();
  TurntableOptions o;
  o.frames = 8;
  o.frame_ms = 125;
  o.render.width = o.render.height = 64;
  o.render.supersample = 1;
  const fs::path path = dir / "turn.png";
  write_turntable(path, {cloud, cloud}, o);

  uint32_t num_frames = 0;
  int num = 0, den = 0;
  const auto frames = decode_frames(path, dir, &num_frames, &num, &den);
  EXPECT_EQ(num_frames, 8u);
  ASSERT_EQ(frames.size(), 8u);
  EXPECT_EQ(num, 125);
  EXPECT_EQ(den, 1000);
  EXPECT_EQ(frames[0].width, 8 + 2 * (64 + 8));  // two views side by side, tile_images' gap 8
  EXPECT_EQ(frames[0].height, 8 + 64 + 8);
  // libpng alone (no APNG support) sees frame 0.
  EXPECT_EQ(read_png(path), frames[0]);

  RenderOptions ro = o.render;
  const Image still = render_point_cloud(cloud, ro);
  EXPECT_EQ(frames[0], tile_images({still, still}));  // exactly the static view
  // Frame 2 of 8 is a quarter turn: the camera at (-1.7, 1.7, 1.7), given here by hand.
  ro.camera.eye = Eigen::Vector3f(-1.7f, 1.7f, 1.7f);
  const Image quarter = render_point_cloud(cloud, ro);
  const double d = differing(frames[2], tile_images({quarter, quarter}));
  std::printf("[ turntable ] frame 2 vs the static quarter-turn view: %.4f%% of bytes differ by > 2\n", 100 * d);
  EXPECT_LT(d, 0.002);
  for (size_t k = 1; k < frames.size(); ++k)
    EXPECT_GT(differing(frames[k], frames[k - 1]), 0.01) << "frame " << k << " repeats frame " << k - 1;
}

TEST(Turntable, RejectsBadFrameCountsAndMixedSizes) {
  bpc::testing::ScratchDir dir("turntable_bad");
  TurntableOptions o;
  o.frames = 1;
  EXPECT_THROW(turntable_frames({l_shape()}, o), bpc::InputError);
  EXPECT_THROW(write_apng(dir / "x.png", {}), bpc::InputError);
  EXPECT_THROW(write_apng(dir / "x.png", {Image(4, 4), Image(5, 4)}), bpc::InputError);
  EXPECT_THROW(write_apng(dir / "x.png", {Image(4, 4)}, 0), bpc::InputError);
  EXPECT_FALSE(fs::exists(dir / "x.png"));
}
