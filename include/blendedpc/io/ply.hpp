#pragma once
// PLY point clouds (Stanford polygon format): ascii, binary_little_endian and
// binary_big_endian. Reads the `vertex` element: x/y/z (any scalar type), colours as
// red/green/blue or r/g/b (uchar/ushort scaled to 0..1, float/double taken as 0..1), an
// integer `label` property as labels. Every other element and property, lists included
// (faces), is skipped, so a mesh PLY reads as its vertices.
// Writes float x/y/z, uchar red/green/blue = round(rgb*255) when present, int `label`
// when present; binary little endian by default.
#include <cstdint>
#include <filesystem>
#include <span>
#include <string>

#include "blendedpc/io/point_cloud.hpp"

namespace bpc::io {

PointCloud read_ply(const std::filesystem::path& path);
// `subject` names the data in errors (the file name).
PointCloud parse_ply(std::span<const uint8_t> bytes, const std::string& subject);

void write_ply(const std::filesystem::path& path, const PointCloud& cloud, bool ascii = false);

}  // namespace bpc::io
