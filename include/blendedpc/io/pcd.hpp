#pragma once
// PCL's PCD format (v0.7 and older headers): DATA ascii, binary and binary_compressed
// (LZF). Fields x y z are required; `rgb`/`rgba` (a packed 0x00RRGGBB stored as F or U)
// give colours; `label` gives labels; other fields (normals, curvature...) are skipped.
#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <vector>

#include "blendedpc/io/point_cloud.hpp"

namespace bpc::io {

PointCloud read_pcd(const std::filesystem::path& path);
PointCloud parse_pcd(std::span<const uint8_t> bytes, const std::string& subject);

// LZF decompression (liblzf's format, as PCL writes it). Throws InputError(subject) when
// the stream is corrupt or does not expand to exactly `expected_size` bytes.
std::vector<uint8_t> lzf_decompress(std::span<const uint8_t> in, size_t expected_size,
                                    const std::string& subject);

}  // namespace bpc::io
