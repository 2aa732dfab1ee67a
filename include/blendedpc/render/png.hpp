#pragma once
// PNG files through libpng: 8-bit RGB out; any PNG in (grey, palette, 16-bit
// and alpha are converted; alpha is composited over white, the renderer's
// background).
#include <filesystem>

#include "blendedpc/render/image.hpp"

namespace bpc::render {

// Writes an 8-bit RGB PNG atomically (temp file + rename). Throws bpc::Error
// when the file cannot be written, InputError for an empty image.
void write_png(const std::filesystem::path& path, const Image& image);

// Reads a PNG; throws bpc::InputError naming the file when it is not a PNG
// or is damaged.
Image read_png(const std::filesystem::path& path);

}  // namespace bpc::render
