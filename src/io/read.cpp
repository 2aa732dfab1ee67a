#include "blendedpc/core/strings.hpp"
#include "blendedpc/io/read.hpp"

#include <algorithm>
#include <cctype>
#include <filesystem>

#include "blendedpc/core/error.hpp"
#include "blendedpc/core/fileutil.hpp"
#include "blendedpc/io/npy.hpp"
#include "blendedpc/io/obj.hpp"
#include "blendedpc/io/pcd.hpp"
#include "blendedpc/io/ply.hpp"
#include "blendedpc/io/xyz.hpp"

namespace bpc::io {
namespace {

std::string lower_extension(const std::filesystem::path& path) {
  return to_lower(path.extension().string());
}

}  // namespace

PointCloud read_point_cloud(const std::filesystem::path& path, const ReadOptions& options) {
  const std::string ext = lower_extension(path);
  require_regular_file(path);  // not found, a directory, a FIFO or a device: refused by type
  if (ext == ".ply") return read_ply(path);
  if (ext == ".pcd") return read_pcd(path);
  if (ext == ".xyz" || ext == ".txt" || ext == ".pts") return read_xyz(path, options.xyz_columns);
  if (ext == ".npy") return read_npy(path);
  if (ext == ".npz") return read_npz(path);
  if (ext == ".obj") return read_obj(path, options.obj_samples, options.obj_seed);
  throw InputError(path.string(), "unknown point-cloud extension '" + ext +
                                      "' (expected .ply, .pcd, .xyz, .txt, .pts, .npy, .npz or .obj)");
}

void write_point_cloud(const std::filesystem::path& path, const PointCloud& cloud, const WriteOptions& options) {
  const std::string ext = lower_extension(path);
  if (ext == ".ply") return write_ply(path, cloud, options.ply_ascii);
  if (ext == ".npz") return write_npz_shapetalk(path, cloud, options.npz_float64);
  if (ext == ".npy") return write_npy(path, cloud, options.npz_float64);
  throw InputError(path.string(), "unknown output extension '" + ext + "' (expected .ply, .npz or .npy)");
}

}  // namespace bpc::io
