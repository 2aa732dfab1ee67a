#include "blendedpc/render/image.hpp"

#include <algorithm>
#include <cstring>

#include "blendedpc/core/error.hpp"

namespace bpc::render {

Image::Image(int w, int h, uint8_t fill) : width(w), height(h) {
  if (w < 0 || h < 0) throw InputError("image", "negative size");
  rgb.assign(size_t(w) * size_t(h) * 3, fill);
}

Image tile_images(const std::vector<Image>& images, int columns, int gap, uint8_t background) {
  if (images.empty()) throw InputError("tile_images", "no images to tile");
  if (gap < 0) throw InputError("tile_images", "gap must be >= 0");
  const int n = int(images.size());
  const int cols = columns <= 0 ? n : std::min(columns, n);
  const int rows = (n + cols - 1) / cols;
  int cell_w = 0, cell_h = 0;
  for (const auto& im : images) {
    cell_w = std::max(cell_w, im.width);
    cell_h = std::max(cell_h, im.height);
  }
  Image out(gap + cols * (cell_w + gap), gap + rows * (cell_h + gap), background);
  for (int k = 0; k < n; ++k) {
    const Image& im = images[size_t(k)];
    const int x0 = gap + (k % cols) * (cell_w + gap) + (cell_w - im.width) / 2;
    const int y0 = gap + (k / cols) * (cell_h + gap) + (cell_h - im.height) / 2;
    for (int y = 0; y < im.height; ++y)
      std::memcpy(out.pixel(x0, y0 + y), im.pixel(0, y), size_t(im.width) * 3);
  }
  return out;
}

}  // namespace bpc::render
