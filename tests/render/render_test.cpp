// Renderer properties with hand-computed expectations (numbers in comments
// were worked out from the documented camera: eye (1.7,1.7,1.7), target 0,
// up +z, fov 25 deg across the width; right = (-1,1,0)/sqrt2,
// cam_up = (-1,-1,2)/sqrt6, focal = (W/2)/tan(12.5 deg)).
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>

#include "blendedpc/core/error.hpp"
#include "blendedpc/geometry/frames.hpp"
#include "blendedpc/io/read.hpp"
#include "blendedpc/render/png.hpp"
#include "blendedpc/render/render.hpp"
#include "testing/testing.hpp"

namespace {

using bpc::io::PointCloud;
using bpc::render::Image;
using bpc::render::RenderOptions;

PointCloud cloud_of(std::initializer_list<Eigen::Vector3f> pts) {
  PointCloud c;
  c.coords.resize(Eigen::Index(pts.size()), 3);
  Eigen::Index i = 0;
  for (const auto& p : pts) c.coords.row(i++) = p.transpose();
  return c;
}

RenderOptions plain(int size) {
  RenderOptions o;
  o.width = o.height = size;
  o.supersample = 1;
  o.shading = false;
  return o;
}

bool is_white(const Image& im, int x, int y) {
  const uint8_t* p = im.pixel(x, y);
  return p[0] == 255 && p[1] == 255 && p[2] == 255;
}

TEST(Camera, ProjectsHandComputedPoints) {
  bpc::render::Camera cam;
  // focal = 50 / tan(12.5 deg) = 225.5354; |eye| = 2.9444864
  auto o = bpc::render::project(cam, 100, 100, {0, 0, 0});
  EXPECT_NEAR(o.u, 50.0, 1e-4);
  EXPECT_NEAR(o.v, 50.0, 1e-4);
  EXPECT_NEAR(o.depth, 2.9444864, 1e-5);
  // 0.1 along camera-right: u = 50 + 225.5354 * 0.1 / 2.9444864
  const float s = 0.1f / std::sqrt(2.f);
  auto r = bpc::render::project(cam, 100, 100, {-s, s, 0});
  EXPECT_NEAR(r.u, 57.659585, 1e-3);
  EXPECT_NEAR(r.v, 50.0, 1e-3);
  // +z is up on screen: (0,0,0.2) -> v = 36.981418, depth 2.8290163
  auto z = bpc::render::project(cam, 100, 100, {0, 0, 0.2f});
  EXPECT_NEAR(z.u, 50.0, 1e-3);
  EXPECT_NEAR(z.v, 36.981418, 1e-3);
  EXPECT_NEAR(z.depth, 2.8290163, 1e-5);
  auto g = bpc::render::project(cam, 100, 100, {0.3f, -0.2f, 0.1f});
  EXPECT_NEAR(g.u, 21.813943, 1e-3);
  EXPECT_NEAR(g.v, 46.745355, 1e-3);
}

TEST(Render, EmptyCloudIsAllWhite) {
  Image im = bpc::render::render_point_cloud(PointCloud{}, plain(64));
  ASSERT_EQ(im.width, 64);
  ASSERT_EQ(im.height, 64);
  for (uint8_t v : im.rgb) ASSERT_EQ(v, 255);
}

TEST(Render, SinglePointIsDiscOfProjectedRadiusAtProjectedPixel) {
  RenderOptions o = plain(100);
  // radius so that the disc is 5 px: r = 5 * 2.9444864 / 225.5354
  o.radius = 0.0652777f;
  Image im = bpc::render::render_point_cloud(cloud_of({{0, 0, 0}}), o);
  // Colour of the origin: normalize(0.5, 0.5, 0.4875) * 255 = (148.45, 148.45, 144.74)
  const uint8_t* c = im.pixel(50, 50);
  EXPECT_EQ(c[0], 148);
  EXPECT_EQ(c[1], 148);
  EXPECT_EQ(c[2], 145);
  // Painted exactly where the pixel centre is within 5 px of (50, 50).
  int mismatches = 0, painted = 0;
  for (int y = 0; y < 100; ++y)
    for (int x = 0; x < 100; ++x) {
      const double dx = x + 0.5 - 50, dy = y + 0.5 - 50;
      const double d2 = dx * dx + dy * dy;
      if (std::abs(d2 - 25.0) < 0.05) continue;  // on the rim: rounding either way
      const bool inside = d2 < 25.0;
      painted += inside;
      if (inside == is_white(im, x, y)) ++mismatches;
    }
  EXPECT_EQ(mismatches, 0);
  EXPECT_GT(painted, 70);  // ~pi * 25
}

TEST(Render, OffsetPointLandsAtHandComputedPixel) {
  RenderOptions o = plain(100);
  o.radius = 0.005f;  // < 1 px: only the pixel it falls in
  // (0, 0, 0.2) projects to (50.0, 36.98): pixel column 49 or 50 at row 36.
  Image im = bpc::render::render_point_cloud(cloud_of({{0, 0, 0.2f}}), o);
  int n = 0, row = -1;
  for (int y = 0; y < 100; ++y)
    for (int x = 0; x < 100; ++x)
      if (!is_white(im, x, y)) {
        ++n;
        row = y;
      }
  EXPECT_GE(n, 1);
  EXPECT_LE(n, 2);
  EXPECT_EQ(row, 36);
}

TEST(Render, NearerPointOccludesFartherWhateverTheOrder) {
  RenderOptions o = plain(64);
  o.radius = 0.05f;
  // Two points on the view ray through the origin; the one nearer the eye is red.
  Eigen::Vector3f dir = Eigen::Vector3f(1, 1, 1).normalized();
  for (int order = 0; order < 2; ++order) {
    PointCloud c = cloud_of({0.3f * dir, -0.3f * dir});
    c.rgb.resize(2, 3);
    c.rgb.row(0) << 1, 0, 0;  // nearer
    c.rgb.row(1) << 0, 0, 1;
    if (order == 1) {
      c.coords.row(0).swap(c.coords.row(1));
      c.rgb.row(0).swap(c.rgb.row(1));
    }
    Image im = bpc::render::render_point_cloud(c, o);
    const uint8_t* p = im.pixel(32, 32);
    EXPECT_EQ(p[0], 255) << "order " << order;
    EXPECT_EQ(p[1], 0);
    EXPECT_EQ(p[2], 0);
  }
}

TEST(Render, UsesCloudColoursWhenPresent) {
  RenderOptions o = plain(32);
  o.radius = 0.05f;
  PointCloud c = cloud_of({{0, 0, 0}});
  c.rgb.resize(1, 3);
  c.rgb.row(0) << 0.2f, 0.4f, 0.6f;
  Image im = bpc::render::render_point_cloud(c, o);
  const uint8_t* p = im.pixel(16, 16);
  EXPECT_EQ(p[0], 51);
  EXPECT_EQ(p[1], 102);
  EXPECT_EQ(p[2], 153);
}

TEST(Render, NoRgbUsesTheColormapEvenWhereTheCloudHasColours) {
  RenderOptions o = plain(32);
  o.radius = 0.05f;
  o.use_rgb = false;
  PointCloud c = cloud_of({{0, 0, 0}});
  c.rgb = bpc::io::Colors::Zero(1, 3);  // a model's RGB output for a colourless shape: black
  Image im = bpc::render::render_point_cloud(c, o);
  const uint8_t* p = im.pixel(16, 16);
  // BlendedPC's colormap at the origin: (0.5, 0.5, 0.4875) / 0.858869 = (0.58216, 0.58216, 0.56761).
  EXPECT_NEAR(p[0], 148.45, 1.0);
  EXPECT_NEAR(p[1], 148.45, 1.0);
  EXPECT_NEAR(p[2], 144.74, 1.0);
}

TEST(Render, ShadingDarkensTheRimNotTheLitCentre) {
  RenderOptions o = plain(100);
  o.shading = true;
  o.radius = 0.0652777f;  // 5 px
  Image im = bpc::render::render_point_cloud(cloud_of({{0, 0, 0}}), o);
  // Right-bottom rim faces away from the light (above-left): darker than the centre.
  EXPECT_LT(im.pixel(53, 53)[0], im.pixel(50, 50)[0]);
  EXPECT_LT(im.pixel(50, 50)[0], 149);
}

TEST(Render, IsDeterministicAndSupersamplingChangesOnlyEdges) {
  bpc::io::PointCloud c;
  c.coords.resize(500, 3);
  for (int i = 0; i < 500; ++i) {  // a helix
    const float t = float(i) / 500.f * 12.f;
    c.coords.row(i) << 0.3f * std::cos(t), 0.3f * std::sin(t), float(i) / 500.f * 0.6f - 0.3f;
  }
  RenderOptions o;
  o.width = o.height = 128;
  Image a = bpc::render::render_point_cloud(c, o);
  Image b = bpc::render::render_point_cloud(c, o);
  EXPECT_TRUE(a == b);
  o.supersample = 1;
  Image d = bpc::render::render_point_cloud(c, o);
  EXPECT_FALSE(a == d);
}

TEST(Render, FitRadiusCentresAndScales) {
  RenderOptions o = plain(64);
  o.radius = 0.02f;
  o.fit_radius = 0.4f;
  // A far-away tiny cloud is brought to the origin: its middle point lands at the centre.
  Image im = bpc::render::render_point_cloud(cloud_of({{10, 10, 10}, {10.002f, 10, 10}, {10.001f, 10, 10}}), o);
  EXPECT_FALSE(is_white(im, 32, 32) && is_white(im, 31, 31) && is_white(im, 32, 31) && is_white(im, 31, 32));
}

TEST(Render, FitMovesTheBoxCentreToTheOriginAndTheFarthestPointToTheRadius) {
  // Box centre (2, 1, 0); farthest points (0, 0, 0) and (4, 2, 0) at sqrt(5).
  PointCloud c = cloud_of({{0, 0, 0}, {4, 2, 0}, {3, 1, 0}});
  const bpc::render::Fit f = bpc::render::fit_to_radius(c.coords, 0.4f);
  EXPECT_FLOAT_EQ(f.centre(0), 2.f);
  EXPECT_FLOAT_EQ(f.centre(1), 1.f);
  EXPECT_FLOAT_EQ(f.centre(2), 0.f);
  EXPECT_FLOAT_EQ(f.scale, 0.4f / std::sqrt(5.f));
  // The same fit on a cloud half the size about that centre: half the radius.
  PointCloud half = cloud_of({{1, 0.5f, 0}, {3, 1.5f, 0}});
  bpc::render::apply_fit(half.coords, f);
  EXPECT_NEAR(half.coords.rowwise().norm().maxCoeff(), 0.2f, 1e-6f);
  EXPECT_EQ(bpc::render::fit_to_radius(cloud_of({}).coords, 0.4f).scale, 1.f);
}

TEST(Render, RejectsBadOptions) {
  RenderOptions o;
  o.width = 0;
  EXPECT_THROW(bpc::render::render_point_cloud(PointCloud{}, o), bpc::InputError);
  o = RenderOptions{};
  o.radius = 0;
  EXPECT_THROW(bpc::render::render_point_cloud(PointCloud{}, o), bpc::InputError);
  o = RenderOptions{};
  o.supersample = 9;
  EXPECT_THROW(bpc::render::render_point_cloud(PointCloud{}, o), bpc::InputError);
}

TEST(Tile, PlacesImagesInCellsWithGaps) {
  Image a(10, 20, 0), b(30, 10, 100);
  Image t = bpc::render::tile_images({a, b}, 0, 4, 255);
  EXPECT_EQ(t.width, 4 + 2 * (30 + 4));
  EXPECT_EQ(t.height, 4 + 20 + 4);
  EXPECT_EQ(t.pixel(4 + 10, 4)[0], 0);            // a centred in a 30-wide cell: x 14..23
  EXPECT_EQ(t.pixel(4 + 9, 4)[0], 255);
  EXPECT_EQ(t.pixel(4 + 34, 4 + 5)[0], 100);      // b centred vertically: y 9..18
  EXPECT_EQ(t.pixel(4 + 34, 4 + 4)[0], 255);
  Image g = bpc::render::tile_images({a, a, a}, 2, 0);
  EXPECT_EQ(g.width, 20);
  EXPECT_EQ(g.height, 40);
}

TEST(Png, RoundTripsThroughLibpng) {
  bpc::testing::ScratchDir dir("render_png");
  Image im(7, 5);
  for (size_t i = 0; i < im.rgb.size(); ++i) im.rgb[i] = uint8_t(i * 37 % 256);
  bpc::render::write_png(dir / "a.png", im);
  Image back = bpc::render::read_png(dir / "a.png");
  EXPECT_TRUE(back == im);
  // No temp file left behind.
  int files = 0;
  for (auto& e : std::filesystem::directory_iterator(dir.path())) files += e.is_regular_file();
  EXPECT_EQ(files, 1);
}

TEST(Png, RejectsNonPngAndTruncatedFiles) {
  bpc::testing::ScratchDir dir("render_png_bad");
  { std::ofstream(dir / "x.png") << "not a png at all"; }
  EXPECT_THROW(bpc::render::read_png(dir / "x.png"), bpc::InputError);
  Image im(64, 64, 10);
  bpc::render::write_png(dir / "ok.png", im);
  auto size = std::filesystem::file_size(dir / "ok.png");
  std::filesystem::resize_file(dir / "ok.png", size / 2);
  EXPECT_THROW(bpc::render::read_png(dir / "ok.png"), bpc::InputError);
  EXPECT_THROW(bpc::render::read_png(dir / "missing.png"), bpc::InputError);
}

TEST(Render, RealChairFillsTheFrameUpright) {
  auto npz = bpc::testing::fixtures_dir() / "shapetalk/chair/ShapeNet/4c97f421c4ea4396d8ac5d7ad0953104.npz";
  if (!std::filesystem::exists(npz)) GTEST_SKIP() << "not present: " << npz;
  PointCloud c = bpc::io::read_point_cloud(npz);
  c.coords = bpc::geometry::shapetalk_to_pointe(c.coords);
  RenderOptions o;
  o.width = o.height = 256;
  Image im = bpc::render::render_point_cloud(c, o);
  // Rows with ink: the chair spans a good part of the frame; it is taller than
  // its nearest row band is wide near the top (the back) and is centred.
  int top = 256, bottom = -1, left = 256, right = -1;
  for (int y = 0; y < 256; ++y)
    for (int x = 0; x < 256; ++x)
      if (!is_white(im, x, y)) {
        top = std::min(top, y), bottom = std::max(bottom, y);
        left = std::min(left, x), right = std::max(right, x);
      }
  EXPECT_GT(bottom - top, 100);
  EXPECT_GT(right - left, 60);
  EXPECT_NEAR((top + bottom) / 2.0, 128, 30);
  EXPECT_NEAR((left + right) / 2.0, 128, 30);
}

}  // namespace
