#pragma once
// Reading and writing point clouds by file extension.
//   read_point_cloud(path, options)  .ply .pcd .xyz .txt .pts .npy .npz .obj
//   write_point_cloud(path, cloud, options)  .ply .npz .npy
// Every reader validates its result (point_cloud.hpp validate) and raises bpc::InputError
// naming the file and the field that is wrong; nothing is printed.
#include <cstdint>
#include <filesystem>
#include <string>

#include "blendedpc/io/point_cloud.hpp"

namespace bpc::io {

struct ReadOptions {
  int obj_samples = 16384;   // points sampled from an OBJ mesh's surface
  uint64_t obj_seed = 0;     // seed of that sampling (std::mt19937_64, see obj.hpp)
  std::string xyz_columns;   // XYZ/TXT column layout (xyz.hpp); empty = by column count
};

PointCloud read_point_cloud(const std::filesystem::path& path, const ReadOptions& options = {});

struct WriteOptions {
  bool ply_ascii = false;      // PLY: binary_little_endian unless asked for ascii
  bool npz_float64 = false;    // NPZ/NPY: float32 unless asked for float64
};

void write_point_cloud(const std::filesystem::path& path, const PointCloud& cloud,
                       const WriteOptions& options = {});

}  // namespace bpc::io
