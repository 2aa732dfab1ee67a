#include "blendedpc/metrics/clip_preprocess.hpp"

#include <cmath>
#include <cstdint>
#include <cstring>
#include <string>

#include "blendedpc/core/error.hpp"

namespace bpc::metrics {

namespace {

// Pillow's fixed-point precision for 8-bit resampling (Resample.c PRECISION_BITS).
constexpr int kPrecisionBits = 32 - 8 - 2;

// Pillow's bicubic filter, a = -0.5, in its own evaluation order (Resample.c bicubic_filter).
double bicubic(double x) {
  constexpr double a = -0.5;
  if (x < 0.0) x = -x;
  if (x < 1.0) return ((a + 2.0) * x - (a + 3.0)) * x * x + 1;
  if (x < 2.0) return (((x - 5) * x + 8) * x - 4) * a;
  return 0.0;
}

// Per output index: first input tap and its fixed-point weights.
struct Taps {
  std::vector<int> first, count;
  std::vector<int32_t> k;  // [out, ksize]
  int ksize = 0;
};

// Resample.c precompute_coeffs + normalize_coeffs_8bpc, for the full input span.
Taps coefficients(int in_size, int out_size) {
  const double scale = double(in_size) / double(out_size);
  const double filterscale = scale < 1.0 ? 1.0 : scale;  // antialias: widen when shrinking
  const double support = 2.0 * filterscale;
  Taps t;
  t.ksize = int(std::ceil(support)) * 2 + 1;
  t.first.resize(size_t(out_size));
  t.count.resize(size_t(out_size));
  t.k.assign(size_t(out_size) * size_t(t.ksize), 0);
  std::vector<double> w(size_t(t.ksize));
  const double ss = 1.0 / filterscale;
  for (int o = 0; o < out_size; ++o) {
    const double center = (o + 0.5) * scale;
    int xmin = int(center - support + 0.5);
    if (xmin < 0) xmin = 0;
    int xmax = int(center + support + 0.5);
    if (xmax > in_size) xmax = in_size;
    xmax -= xmin;
    double ww = 0.0;
    for (int x = 0; x < xmax; ++x) {
      w[size_t(x)] = bicubic((x + xmin - center + 0.5) * ss);
      ww += w[size_t(x)];
    }
    for (int x = 0; x < xmax; ++x) {
      double v = ww != 0.0 ? w[size_t(x)] / ww : w[size_t(x)];
      t.k[size_t(o) * t.ksize + x] =
          int32_t(v < 0 ? std::trunc(-0.5 + v * (1 << kPrecisionBits)) : std::trunc(0.5 + v * (1 << kPrecisionBits)));
    }
    t.first[size_t(o)] = xmin;
    t.count[size_t(o)] = xmax;
  }
  return t;
}

inline uint8_t clip8(int32_t v) {
  v >>= kPrecisionBits;  // arithmetic shift, as Pillow's clip8
  return uint8_t(v < 0 ? 0 : (v > 255 ? 255 : v));
}

render::Image resample_horizontal(const render::Image& in, int out_w) {
  const Taps t = coefficients(in.width, out_w);
  render::Image out(out_w, in.height);
  for (int y = 0; y < in.height; ++y) {
    const uint8_t* row = in.pixel(0, y);
    for (int o = 0; o < out_w; ++o) {
      const int32_t* k = &t.k[size_t(o) * t.ksize];
      const int x0 = t.first[size_t(o)];
      for (int c = 0; c < 3; ++c) {
        int32_t ss = 1 << (kPrecisionBits - 1);
        for (int x = 0; x < t.count[size_t(o)]; ++x) ss += int32_t(row[size_t(x0 + x) * 3 + c]) * k[x];
        out.pixel(o, y)[c] = clip8(ss);
      }
    }
  }
  return out;
}

render::Image resample_vertical(const render::Image& in, int out_h) {
  const Taps t = coefficients(in.height, out_h);
  render::Image out(in.width, out_h);
  for (int o = 0; o < out_h; ++o) {
    const int32_t* k = &t.k[size_t(o) * t.ksize];
    const int y0 = t.first[size_t(o)];
    for (int x = 0; x < in.width; ++x)
      for (int c = 0; c < 3; ++c) {
        int32_t ss = 1 << (kPrecisionBits - 1);
        for (int y = 0; y < t.count[size_t(o)]; ++y) ss += int32_t(in.pixel(x, y0 + y)[c]) * k[y];
        out.pixel(x, o)[c] = clip8(ss);
      }
  }
  return out;
}

void check_image(const render::Image& in, const char* what) {
  if (in.empty() || in.rgb.size() != size_t(in.width) * size_t(in.height) * 3)
    throw InputError(what, "image is empty or its buffer does not match its size");
}

// Python's round() on a float: half to even.
int round_half_even(double v) { return int(std::nearbyint(v)); }

}  // namespace

render::Image resize_bicubic(const render::Image& in, int out_width, int out_height) {
  check_image(in, "resize");
  if (out_width < 1 || out_height < 1) throw InputError("resize", "output size must be positive");
  // Resample.c ImagingResampleInner: horizontal pass first, each pass only when its size changes.
  render::Image h = out_width != in.width ? resample_horizontal(in, out_width) : in;
  return out_height != in.height ? resample_vertical(h, out_height) : h;
}

std::array<int, 2> resize_shorter_side_size(int width, int height, int n) {
  // torchvision transforms.functional._compute_resized_output_size with an int size
  if (width <= height) return {n, int(int64_t(n) * height / width)};
  return {int(int64_t(n) * width / height), n};
}

std::array<int, 2> center_crop_offsets(int width, int height, int size) {
  // torchvision center_crop: int(round((h - size) / 2.0))
  return {round_half_even((height - size) / 2.0), round_half_even((width - size) / 2.0)};
}

render::Image center_crop(const render::Image& in, int size) {
  check_image(in, "center crop");
  if (in.width < size || in.height < size)
    throw InputError("center crop", "image " + std::to_string(in.width) + "x" + std::to_string(in.height) +
                                        " is smaller than the crop " + std::to_string(size));
  auto [top, left] = center_crop_offsets(in.width, in.height, size);
  render::Image out(size, size);
  for (int y = 0; y < size; ++y) std::memcpy(out.pixel(0, y), in.pixel(left, top + y), size_t(size) * 3);
  return out;
}

render::Image clip_resize_crop(const render::Image& in, int n_px) {
  check_image(in, "clip preprocess");
  auto [w, h] = resize_shorter_side_size(in.width, in.height, n_px);
  return center_crop(resize_bicubic(in, w, h), n_px);
}

std::vector<float> clip_preprocess(const render::Image& in, int n_px) {
  const render::Image c = clip_resize_crop(in, n_px);
  const size_t plane = size_t(n_px) * size_t(n_px);
  std::vector<float> out(3 * plane);
  for (size_t i = 0; i < plane; ++i)
    for (int ch = 0; ch < 3; ++ch) {
      // ToTensor: a float32 division; Normalize: sub then div, float32
      const float x = float(c.rgb[3 * i + ch]) / 255.0f;
      out[size_t(ch) * plane + i] = (x - kClipMean[size_t(ch)]) / kClipStd[size_t(ch)];
    }
  return out;
}

}  // namespace bpc::metrics
