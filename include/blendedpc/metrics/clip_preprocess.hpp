#pragma once
// CLIP's image preprocessing, bit-exact with openai/CLIP clip/clip.py
// _transform(n_px) on a PIL RGB image:
//   1. Resize(n_px, BICUBIC): shorter side -> n_px, longer -> int(n_px * long / short)
//      (truncated), resampled exactly as Pillow's Image.resize does on uint8:
//      separable, horizontal pass to uint8 then vertical pass to uint8, with
//      antialiased bicubic (a = -0.5) weights in 22-bit fixed point
//      (Pillow src/libImaging/Resample.c);
//   2. CenterCrop(n_px): top = round((H' - n_px) / 2), left likewise, Python
//      round (half to even);
//   3. ToTensor: float32 u8 / 255, CHW;
//   4. Normalize: (x - mean_c) / std_c in float32 with CLIP's mean and std.
//
// Inputs:  render::Image (RGB u8, H x W x 3).
// Outputs: pixel_values [3, n_px, n_px] float32, channel-major.
#include <array>
#include <vector>

#include "blendedpc/render/image.hpp"

namespace bpc::metrics {

inline constexpr std::array<float, 3> kClipMean = {0.48145466f, 0.4578275f, 0.40821073f};
inline constexpr std::array<float, 3> kClipStd = {0.26862954f, 0.26130258f, 0.27577711f};

// Pillow Image.resize((out_width, out_height), Image.BICUBIC) on an RGB image.
render::Image resize_bicubic(const render::Image& in, int out_width, int out_height);

// torchvision Resize(n) output size for a w x h image: {w', h'}.
std::array<int, 2> resize_shorter_side_size(int width, int height, int n);

// torchvision CenterCrop(size) offsets {top, left} (Python round, half to even).
std::array<int, 2> center_crop_offsets(int width, int height, int size);
render::Image center_crop(const render::Image& in, int size);

// Steps 1-2: the uint8 image CLIP's ToTensor sees.
render::Image clip_resize_crop(const render::Image& in, int n_px = 224);

// All four steps: pixel_values [3, n_px, n_px].
std::vector<float> clip_preprocess(const render::Image& in, int n_px = 224);

}  // namespace bpc::metrics
