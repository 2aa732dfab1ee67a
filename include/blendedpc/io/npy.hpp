#pragma once
// NumPy .npy arrays (format 1.0-3.0) and .npz archives of them.
// An NpyArray holds the values as doubles in C order whatever the stored dtype
// (f4/f8/f2, i1..i8, u1..u8, b1; either byte order; Fortran order is reordered).
// Point clouds: an .npy of shape [N,3] or [N,>=6] (columns 3..5 = RGB); an .npz with key
// `pointcloud` (ShapeTalk) or `coords` (Point-E, plus its `R`,`G`,`B` channel arrays when
// present). Writers: float32 (or float64) arrays; the ShapeTalk npz layout
// (a single `pointcloud` member, uncompressed zip, like np.savez).
#include <cstdint>
#include <filesystem>
#include <map>
#include <span>
#include <string>
#include <vector>

#include "blendedpc/io/point_cloud.hpp"

namespace bpc::io {

struct NpyArray {
  std::string descr;            // as stored, e.g. "<f8"
  std::vector<int64_t> shape;
  std::vector<double> values;   // C order
  int64_t dim(size_t i) const { return i < shape.size() ? shape[i] : 1; }
};

NpyArray parse_npy(std::span<const uint8_t> bytes, const std::string& subject);
std::vector<uint8_t> encode_npy_f32(const float* data, const std::vector<int64_t>& shape);
std::vector<uint8_t> encode_npy_f64(const double* data, const std::vector<int64_t>& shape);

// Every member `<key>.npy` of an npz, keyed by <key>.
std::map<std::string, NpyArray> read_npz_arrays(const std::filesystem::path& path);

PointCloud read_npy(const std::filesystem::path& path);
PointCloud read_npz(const std::filesystem::path& path);

void write_npy(const std::filesystem::path& path, const PointCloud& cloud, bool float64 = false);
// ShapeTalk layout: one member `pointcloud.npy`, [N,3], stored (not deflated).
void write_npz_shapetalk(const std::filesystem::path& path, const PointCloud& cloud,
                         bool float64 = false);

}  // namespace bpc::io
