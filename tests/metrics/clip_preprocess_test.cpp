// CLIP preprocessing on hand-computed cases (Pillow's bicubic, worked out by
// hand from Resample.c's formulas; torchvision's size and crop rules).
#include <gtest/gtest.h>

#include "blendedpc/core/error.hpp"
#include "blendedpc/metrics/clip_preprocess.hpp"

using bpc::render::Image;
using namespace bpc::metrics;

namespace {
Image row_image(std::initializer_list<uint8_t> grey) {
  Image im(int(grey.size()), 1);
  int x = 0;
  for (uint8_t g : grey) {
    for (int c = 0; c < 3; ++c) im.pixel(x, 0)[c] = g;
    ++x;
  }
  return im;
}
std::vector<int> grey_row(const Image& im) {
  std::vector<int> v;
  for (int x = 0; x < im.width; ++x) v.push_back(im.pixel(x, 0)[0]);
  return v;
}
}  // namespace

TEST(PillowBicubic, UpsamplesTwoToFourWithCubicOvershootClamped) {
  // scale 0.5: out 1 = 255 * K(0.75) / (K(0.25) + K(0.75)) = 255 * 0.2265625 / 1.09375 = 52.8 -> 53;
  // out 0 = 255 * K(1.25) / (K(0.25) + K(1.25)) < 0 -> 0.
  EXPECT_EQ(grey_row(resize_bicubic(row_image({0, 255}), 4, 1)), (std::vector<int>{0, 53, 202, 255}));
}

TEST(PillowBicubic, DownsamplesWithAntialiasWidenedKernel) {
  // scale 2: support 4, taps at (j - 1 + 0.5) / 2 = -0.25, 0.25, 0.75, 1.25:
  // 255 * (K(0.75) + K(1.25)) / sum = 255 * 0.15625 / 1.890625 = 21.07 -> 21, and 255 - 21.07 -> 234.
  EXPECT_EQ(grey_row(resize_bicubic(row_image({0, 0, 255, 255}), 2, 1)), (std::vector<int>{21, 234}));
}

TEST(PillowBicubic, ConstantImageStaysConstantAndSameSizeIsIdentity) {
  Image im(37, 23, 200);
  Image r = resize_bicubic(im, 19, 41);
  for (uint8_t v : r.rgb) ASSERT_EQ(v, 200);
  Image g(5, 4);
  for (size_t i = 0; i < g.rgb.size(); ++i) g.rgb[i] = uint8_t(i * 13);
  EXPECT_TRUE(resize_bicubic(g, 5, 4) == g);
}

TEST(PillowBicubic, IsSeparableHorizontalFirst) {
  // A single bright pixel: resizing both axes equals resizing x then y.
  Image im(6, 6, 0);
  for (int c = 0; c < 3; ++c) im.pixel(2, 3)[c] = 255;
  Image both = resize_bicubic(im, 9, 4);
  Image xy = resize_bicubic(resize_bicubic(im, 9, 6), 9, 4);
  EXPECT_TRUE(both == xy);
}

TEST(TorchvisionResize, ShorterSideBecomesNLongerTruncated) {
  EXPECT_EQ(resize_shorter_side_size(300, 256, 224), (std::array<int, 2>{262, 224}));  // 224*300/256 = 262.5
  EXPECT_EQ(resize_shorter_side_size(256, 303, 224), (std::array<int, 2>{224, 265}));  // 265.1
  EXPECT_EQ(resize_shorter_side_size(500, 500, 224), (std::array<int, 2>{224, 224}));
}

TEST(TorchvisionCenterCrop, RoundsHalfToEven) {
  EXPECT_EQ(center_crop_offsets(262, 224, 224), (std::array<int, 2>{0, 19}));
  EXPECT_EQ(center_crop_offsets(224, 265, 224), (std::array<int, 2>{20, 0}));  // 20.5 -> 20
  EXPECT_EQ(center_crop_offsets(224, 267, 224), (std::array<int, 2>{22, 0}));  // 21.5 -> 22
  Image small(100, 300);
  EXPECT_THROW(center_crop(small, 224), bpc::InputError);
}

TEST(ClipPreprocess, WhiteImageNormalisesToOneMinusMeanOverStd) {
  Image white(300, 256, 255);
  auto px = clip_preprocess(white, 224);
  ASSERT_EQ(px.size(), size_t(3 * 224 * 224));
  for (int c = 0; c < 3; ++c) {
    const float expect = (1.0f - kClipMean[size_t(c)]) / kClipStd[size_t(c)];
    EXPECT_EQ(px[size_t(c) * 224 * 224], expect);
    EXPECT_EQ(px[size_t(c) * 224 * 224 + 224 * 224 - 1], expect);
  }
  EXPECT_NEAR(px[0], 1.9303361, 1e-6);  // (1 - 0.48145466) / 0.26862954
}

TEST(ClipPreprocess, RejectsEmptyImage) { EXPECT_THROW(clip_preprocess(Image{}, 224), bpc::InputError); }
