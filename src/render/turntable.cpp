#include "blendedpc/render/turntable.hpp"

#include <zlib.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstdlib>
#include <string>

#include "blendedpc/core/error.hpp"
#include "blendedpc/core/fileutil.hpp"

namespace bpc::render {

namespace {

void put_u32(std::vector<uint8_t>& b, uint32_t v) {
  for (int s = 24; s >= 0; s -= 8) b.push_back(uint8_t(v >> s));
}
void put_u16(std::vector<uint8_t>& b, uint16_t v) {
  b.push_back(uint8_t(v >> 8));
  b.push_back(uint8_t(v));
}

// One chunk: length, type, data, CRC-32 of type + data.
void put_chunk(std::vector<uint8_t>& out, const char type[4], const std::vector<uint8_t>& data) {
  put_u32(out, uint32_t(data.size()));
  const size_t start = out.size();
  out.insert(out.end(), type, type + 4);
  out.insert(out.end(), data.begin(), data.end());
  const uLong crc = crc32(0L, out.data() + start, uInt(out.size() - start));
  put_u32(out, uint32_t(crc));
}

int paeth(int a, int b, int c) {
  const int p = a + b - c, pa = std::abs(p - a), pb = std::abs(p - b), pc = std::abs(p - c);
  return pa <= pb && pa <= pc ? a : pb <= pc ? b : c;
}

// The zlib stream of an RGB image, every row Paeth-filtered (filter type 4).
std::vector<uint8_t> compress_image(const Image& im) {
  const size_t row = size_t(im.width) * 3;
  std::vector<uint8_t> raw((row + 1) * size_t(im.height));
  for (int y = 0; y < im.height; ++y) {
    uint8_t* dst = raw.data() + size_t(y) * (row + 1);
    dst[0] = 4;
    const uint8_t* cur = im.pixel(0, y);
    const uint8_t* up = y > 0 ? im.pixel(0, y - 1) : nullptr;
    for (size_t i = 0; i < row; ++i) {
      const int a = i >= 3 ? cur[i - 3] : 0, b = up ? up[i] : 0, c = (up && i >= 3) ? up[i - 3] : 0;
      dst[1 + i] = uint8_t(cur[i] - paeth(a, b, c));
    }
  }
  uLongf n = compressBound(uLong(raw.size()));
  std::vector<uint8_t> z(n);
  if (compress2(z.data(), &n, raw.data(), uLong(raw.size()), 9) != Z_OK) throw Error("apng", "zlib compression failed");
  z.resize(n);
  return z;
}

}  // namespace

Camera turntable_camera(const Camera& base, int k, int n) {
  if (n < 1) throw InputError("turntable", "frame count must be >= 1");
  constexpr double kPi = 3.14159265358979323846;
  const float angle = float(2.0 * kPi * double(k % n) / double(n));
  Camera c = base;
  const Eigen::Vector3f axis = base.up.normalized();
  c.eye = base.target + Eigen::AngleAxisf(angle, axis) * (base.eye - base.target);
  return c;
}

std::vector<Image> turntable_frames(const std::vector<io::PointCloud>& clouds, const TurntableOptions& o) {
  if (clouds.empty()) throw InputError("turntable", "no point clouds");
  if (o.frames < 2 || o.frames > 720) throw InputError("--turntable", "frame count " + std::to_string(o.frames) + " must be within 2..720");
  std::vector<Image> frames;
  frames.reserve(size_t(o.frames));
  for (int k = 0; k < o.frames; ++k) {
    RenderOptions ro = o.render;
    ro.camera = turntable_camera(o.render.camera, k, o.frames);
    std::vector<Image> views;
    for (const auto& c : clouds) views.push_back(render_point_cloud(c, ro));
    frames.push_back(views.size() == 1 ? std::move(views[0]) : tile_images(views, o.columns, o.gap));
  }
  return frames;
}

void write_apng(const std::filesystem::path& path, const std::vector<Image>& frames, int frame_ms) {
  if (frames.empty()) throw InputError(path.string(), "no frames to write");
  if (frame_ms < 1 || frame_ms > 65535) throw InputError(path.string(), "frame time must be within 1..65535 ms");
  const int w = frames[0].width, h = frames[0].height;
  if (w < 1 || h < 1) throw InputError(path.string(), "cannot write an empty image");
  for (const auto& f : frames)
    if (f.width != w || f.height != h || f.rgb.size() != size_t(w) * size_t(h) * 3)
      throw InputError(path.string(), "animation frames differ in size");

  std::vector<uint8_t> out = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  std::vector<uint8_t> d;
  put_u32(d, uint32_t(w));
  put_u32(d, uint32_t(h));
  d.insert(d.end(), {8, 2, 0, 0, 0});  // 8-bit RGB, deflate, adaptive filters, no interlace
  put_chunk(out, "IHDR", d);
  d.clear();
  put_u32(d, uint32_t(frames.size()));  // num_frames
  put_u32(d, 0);                        // num_plays: 0 = loop forever
  put_chunk(out, "acTL", d);
  uint32_t seq = 0;
  for (size_t k = 0; k < frames.size(); ++k) {
    d.clear();
    put_u32(d, seq++);
    put_u32(d, uint32_t(w));
    put_u32(d, uint32_t(h));
    put_u32(d, 0);  // x offset
    put_u32(d, 0);  // y offset
    put_u16(d, uint16_t(frame_ms));
    put_u16(d, 1000);  // delay = frame_ms / 1000 s
    d.push_back(0);    // dispose_op NONE
    d.push_back(0);    // blend_op SOURCE (every frame is whole and opaque)
    put_chunk(out, "fcTL", d);
    const std::vector<uint8_t> z = compress_image(frames[k]);
    if (k == 0) {
      put_chunk(out, "IDAT", z);  // frame 0 is also the default image
    } else {
      d.clear();
      put_u32(d, seq++);
      d.insert(d.end(), z.begin(), z.end());
      put_chunk(out, "fdAT", d);
    }
  }
  put_chunk(out, "IEND", {});
  write_file_atomically(path, out.data(), out.size());
}

void write_turntable(const std::filesystem::path& path, const std::vector<io::PointCloud>& clouds,
                     const TurntableOptions& options) {
  write_apng(path, turntable_frames(clouds, options), options.frame_ms);
}

void write_edit_turntable(const std::filesystem::path& path, const io::PointCloud& input_pointe,
                          const io::PointCloud& output_pointe, TurntableOptions options) {
  const Fit fit = fit_to_radius(input_pointe.coords, 0.4f);
  io::PointCloud a = input_pointe, b = output_pointe;
  apply_fit(a.coords, fit);
  apply_fit(b.coords, fit);
  options.render.use_rgb = false;
  options.render.fit_radius = 0.f;
  write_turntable(path, {a, b}, options);
}

}  // namespace bpc::render
