#include "blendedpc/render/png.hpp"

#include <png.h>

#include <cerrno>
#include <csetjmp>
#include <cstdlib>
#include <memory>
#include <cstdio>
#include <cstring>
#include <string>

#include "blendedpc/core/error.hpp"
#include "blendedpc/core/fileutil.hpp"

namespace bpc::render {

namespace {

// libpng reports errors by longjmp to png_jmpbuf. The functions holding the
// setjmp below keep only trivially destructible locals, so the jump skips no
// destructor; the message is copied into a caller-owned buffer and turned into
// an exception after the C part returns.
struct PngMessage {
  char text[256] = {};
};

void on_png_error(png_structp png, png_const_charp msg) {
  auto* m = static_cast<PngMessage*>(png_get_error_ptr(png));
  if (m) std::snprintf(m->text, sizeof m->text, "%s", msg ? msg : "unknown libpng error");
  png_longjmp(png, 1);
}
void on_png_warning(png_structp, png_const_charp) {}

// Returns false (message in *m) on a libpng error.
bool write_png_c(std::FILE* f, const Image* image, PngMessage* m) {
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, m, on_png_error, on_png_warning);
  if (!png) {
    std::snprintf(m->text, sizeof m->text, "out of memory");
    return false;
  }
  png_infop info = png_create_info_struct(png);
  if (!info || setjmp(png_jmpbuf(png))) {
    png_destroy_write_struct(&png, &info);
    return false;
  }
  png_init_io(png, f);
  png_set_IHDR(png, info, png_uint_32(image->width), png_uint_32(image->height), 8, PNG_COLOR_TYPE_RGB,
               PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
  png_write_info(png, info);
  for (int y = 0; y < image->height; ++y) png_write_row(png, const_cast<png_bytep>(image->pixel(0, y)));
  png_write_end(png, nullptr);
  png_destroy_write_struct(&png, &info);
  return true;
}

// Reads into *rgba (8-bit RGBA, allocated here with malloc); false on error.
bool read_png_c(std::FILE* f, uint8_t** rgba, png_uint_32* w, png_uint_32* h, PngMessage* m) {
  png_structp png = png_create_read_struct(PNG_LIBPNG_VER_STRING, m, on_png_error, on_png_warning);
  if (!png) {
    std::snprintf(m->text, sizeof m->text, "out of memory");
    return false;
  }
  png_infop info = png_create_info_struct(png);
  png_bytep* rows = nullptr;
  *rgba = nullptr;
  if (!info || setjmp(png_jmpbuf(png))) {
    std::free(rows);
    std::free(*rgba);
    *rgba = nullptr;
    png_destroy_read_struct(&png, &info, nullptr);
    return false;
  }
  png_init_io(png, f);
  png_set_sig_bytes(png, 8);
  png_set_user_limits(png, 65535, 65535);
  png_read_info(png, info);
  *w = png_get_image_width(png, info);
  *h = png_get_image_height(png, info);
  // Every colour type to 8-bit RGBA.
  png_set_expand(png);
  png_set_strip_16(png);
  png_set_gray_to_rgb(png);
  png_set_add_alpha(png, 0xff, PNG_FILLER_AFTER);
  png_set_interlace_handling(png);
  png_read_update_info(png, info);
  if (png_get_rowbytes(png, info) != size_t(*w) * 4) png_error(png, "unexpected row layout after conversion");
  *rgba = static_cast<uint8_t*>(std::malloc(size_t(*w) * size_t(*h) * 4));
  rows = static_cast<png_bytep*>(std::malloc(sizeof(png_bytep) * size_t(*h)));
  if (!*rgba || !rows) png_error(png, "out of memory");
  for (png_uint_32 y = 0; y < *h; ++y) rows[y] = *rgba + size_t(y) * size_t(*w) * 4;
  png_read_image(png, rows);
  png_read_end(png, nullptr);
  std::free(rows);
  png_destroy_read_struct(&png, &info, nullptr);
  return true;
}

struct FileCloser {
  void operator()(std::FILE* f) const {
    if (f) std::fclose(f);
  }
};

}  // namespace

void write_png(const std::filesystem::path& path, const Image& image) {
  if (image.empty()) throw InputError(path.string(), "cannot write an empty image");
  if (image.rgb.size() != size_t(image.width) * size_t(image.height) * 3)
    throw InputError(path.string(), "image buffer does not match its size");
  write_atomically(path, [&](const std::filesystem::path& tmp) {
    std::unique_ptr<std::FILE, FileCloser> f(std::fopen(tmp.c_str(), "wb"));
    if (!f) throw_file_error(path, "cannot create the output file", errno);
    PngMessage m;
    errno = 0;
    if (!write_png_c(f.get(), &image, &m)) {
      if (errno == ENOSPC || errno == EFBIG || errno == EDQUOT) throw_file_error(path, "write failed", errno);
      throw Error(path.string(), std::string("libpng: ") + m.text);
    }
    if (std::fflush(f.get()) != 0 || std::ferror(f.get())) throw_file_error(path, "write failed", errno ? errno : EIO);
    if (std::fclose(f.release()) != 0) throw_file_error(path, "write failed", errno);
  });
}

Image read_png(const std::filesystem::path& path) {
  const std::string subject = path.string();
  std::unique_ptr<std::FILE, FileCloser> f(std::fopen(path.c_str(), "rb"));
  if (!f) throw InputError(subject, "cannot open file for reading");
  png_byte sig[8] = {};
  if (std::fread(sig, 1, 8, f.get()) != 8 || png_sig_cmp(sig, 0, 8) != 0)
    throw InputError(subject, "not a PNG file (bad signature)");
  PngMessage m;
  uint8_t* rgba = nullptr;
  png_uint_32 w = 0, h = 0;
  if (!read_png_c(f.get(), &rgba, &w, &h, &m)) throw InputError(subject, std::string("damaged PNG: ") + m.text);
  Image out(static_cast<int>(w), static_cast<int>(h));
  for (size_t i = 0; i < size_t(w) * h; ++i) {
    const unsigned a = rgba[4 * i + 3];
    for (int c = 0; c < 3; ++c)  // alpha over white, rounded
      out.rgb[3 * i + c] = uint8_t((rgba[4 * i + c] * a + 255u * (255u - a) + 127u) / 255u);
  }
  std::free(rgba);
  return out;
}

}  // namespace bpc::render
