// Fuzz targets of the point-cloud readers (src/io): bytes in memory, as the readers
// get them from read_file_bytes.
#include <span>
#include <string_view>

#include "blendedpc/io/npy.hpp"
#include "blendedpc/io/obj.hpp"
#include "blendedpc/io/pcd.hpp"
#include "blendedpc/io/ply.hpp"
#include "blendedpc/io/point_values.hpp"
#include "blendedpc/io/xyz.hpp"
#include "blendedpc/io/zip.hpp"
#include "fuzz_target.hpp"

namespace {
std::string_view text_of(const uint8_t* data, size_t size) { return {reinterpret_cast<const char*>(data), size}; }
}  // namespace

BPC_FUZZ_TARGET(ply) { bpc::io::parse_ply({data, size}, "fuzz.ply"); }

BPC_FUZZ_TARGET(pcd) {
  bpc::io::parse_pcd({data, size}, "fuzz.pcd");
}

// The LZF decoder alone: the first 4 bytes (little-endian) are the declared size.
BPC_FUZZ_TARGET(lzf) {
  if (size < 4) return;
  const uint32_t declared = uint32_t(data[0]) | uint32_t(data[1]) << 8 | uint32_t(data[2]) << 16 | uint32_t(data[3]) << 24;
  bpc::io::lzf_decompress({data + 4, size - 4}, declared, "fuzz.pcd");
}

// The first byte picks the column layout (by count, or one of the named layouts).
BPC_FUZZ_TARGET(xyz) {
  static const char* layouts[] = {"", "xyz", "xyzrgb", "xyznnn", "xyzl", "xyzrgbl"};
  const char* cols = size ? layouts[data[0] % 6] : "";
  if (size) { ++data; --size; }
  bpc::io::parse_xyz(text_of(data, size), "fuzz.xyz", cols);
}

BPC_FUZZ_TARGET(npy) { bpc::io::parse_npy({data, size}, "fuzz.npy"); }

// The zip reader (stored and deflate members) and each member through the npy parser.
BPC_FUZZ_TARGET(npz) {
  for (const auto& m : bpc::io::read_zip({data, size}, "fuzz.npz")) {
    try {
      bpc::io::parse_npy(m.data, "fuzz.npz:" + m.name);
    } catch (const bpc::Error&) {
    }
  }
}

// Parse, then sample a few surface points (the index checks meet the sampler).
BPC_FUZZ_TARGET(obj) {
  const bpc::io::ObjMesh mesh = bpc::io::parse_obj(text_of(data, size), "fuzz.obj");
  bpc::io::sample_mesh(mesh, 64, 1, "fuzz.obj");
}

BPC_FUZZ_TARGET(point_values) { bpc::io::parse_point_ints(text_of(data, size), "fuzz.txt", "mask value", {0, 1}); }
