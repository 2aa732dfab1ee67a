#pragma once
// Whitespace-separated text clouds (.xyz, .txt, .pts): one point per line, `#` starts a
// comment, blank lines are skipped. Column layout, one character per column:
//   x y z  coordinates, r g b  colour (0..1, or 0..255 when any value exceeds 1),
//   l  integer label, _  ignored (e.g. normals).
// Empty layout = by column count: 3 xyz, 4 xyzl, 6 xyzrgb, 7 xyzrgbl. Every line must have
// the same count. (ShapeNet-Part's `x y z nx ny nz label` files need "xyz___l".)
#include <filesystem>
#include <string>
#include <string_view>

#include "blendedpc/io/point_cloud.hpp"

namespace bpc::io {

PointCloud read_xyz(const std::filesystem::path& path, const std::string& columns = "");
PointCloud parse_xyz(std::string_view text, const std::string& subject,
                     const std::string& columns = "");

}  // namespace bpc::io
