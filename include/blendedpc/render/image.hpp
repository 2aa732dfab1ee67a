#pragma once
// Image: 8-bit RGB pixels, row-major, 3 bytes per pixel (H x W x 3, H first,
// like a PIL RGB image / numpy [H, W, 3]). The renderer's output, the PNG
// reader's result, and the input of CLIP preprocessing
// (metrics/clip_preprocess.hpp).
// See also: render.hpp (point splatting), png.hpp (files).
#include <cstddef>
#include <cstdint>
#include <vector>

namespace bpc::render {

struct Image {
  int width = 0;
  int height = 0;
  std::vector<uint8_t> rgb;  // [height, width, 3]

  Image() = default;
  // A width x height image filled with one grey level (255 = white).
  Image(int width, int height, uint8_t fill = 255);

  bool empty() const { return width == 0 || height == 0; }
  uint8_t* pixel(int x, int y) { return rgb.data() + (std::size_t(y) * std::size_t(width) + std::size_t(x)) * 3; }
  const uint8_t* pixel(int x, int y) const {
    return rgb.data() + (std::size_t(y) * std::size_t(width) + std::size_t(x)) * 3;
  }
  bool operator==(const Image& o) const = default;
};

// Lays images out left to right, `columns` per row (0 = all in one row), each
// cell as large as the largest image, `gap` background pixels between cells
// and around the edge; images are centred in their cells. For before/after
// previews (input | copy | output).
Image tile_images(const std::vector<Image>& images, int columns = 0, int gap = 8,
                  uint8_t background = 255);

}  // namespace bpc::render
