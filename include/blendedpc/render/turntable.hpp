#pragma once
// Turntables: N views of point clouds around the up axis (+z, the Point-E
// frame), written as one animated PNG (APNG).
//
// APNG rather than GIF: it keeps full 24-bit colour (the position colormap and
// the shading are smooth gradients that a 256-colour GIF palette bands), and a
// viewer without APNG support still shows frame 0, the static render. Debian's
// libpng has no APNG API, so the acTL/fcTL/fdAT chunks are written here with
// zlib (PNG spec + the APNG extension, https://wiki.mozilla.org/APNG_Specification).
//
// Frame k of N uses the renderer's camera (render.hpp) turned about the up
// axis through the target by 360 k / N degrees, counter-clockwise seen from
// above: frame 0 is exactly render_point_cloud's static view.
#include <filesystem>
#include <vector>

#include "blendedpc/io/point_cloud.hpp"
#include "blendedpc/render/image.hpp"
#include "blendedpc/render/render.hpp"

namespace bpc::render {

// The camera of frame k of n: `base` with its eye rotated about the up axis
// (through the target) by 2 pi k / n.
Camera turntable_camera(const Camera& base, int k, int n);

struct TurntableOptions {
  int frames = 36;          // views per turn, 2..720
  int frame_ms = 100;       // display time of each frame, 1..65535 ms
  RenderOptions render;     // size, radius, shading, ... and the camera of frame 0
  int gap = 8;              // pixels between the clouds of one frame (tile_images)
  int columns = 0;          // clouds per row of a frame (0 = one row)
};

// Frame k: every cloud rendered from turntable_camera(k), tiled left to right
// (e.g. before | after; `columns` per row). Clouds are in the Point-E frame, already fitted.
std::vector<Image> turntable_frames(const std::vector<io::PointCloud>& clouds, const TurntableOptions& options);

// Writes frames (all the same size) as an APNG that loops forever, atomically.
// Throws InputError for no frames, frames of different sizes or a bad delay.
void write_apng(const std::filesystem::path& path, const std::vector<Image>& frames, int frame_ms = 100);

// turntable_frames + write_apng: the library call behind `render --turntable`.
void write_turntable(const std::filesystem::path& path, const std::vector<io::PointCloud>& clouds,
                     const TurntableOptions& options = {});

// An edit's before | after turntable, as the edit's PNG renders draw them: both
// clouds in the Point-E frame, centred and scaled by the input's fit to radius
// 0.4 (render::fit_to_radius), position colours (use_rgb off).
void write_edit_turntable(const std::filesystem::path& path, const io::PointCloud& input_pointe,
                          const io::PointCloud& output_pointe, TurntableOptions options = {});

}  // namespace bpc::render
