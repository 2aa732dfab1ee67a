#pragma once
// Triangle mesh writers (atomic: temp file + rename).
//  * PLY as point_e/util/ply_util.py write_ply: binary little endian, float
//    x/y/z, uchar red/green/blue = round(rgb * 255.499) (half to even) when
//    the mesh has colours, faces as `list uchar int vertex_index`.
//  * OBJ: `v x y z [r g b]` (colours 0..1, the common extension), `f a b c`
//    (1-based).
// write_mesh picks the format by extension (.ply / .obj).
#include <filesystem>
#include <string>
#include <vector>

#include "blendedpc/geometry/mesh.hpp"

namespace bpc::io {

std::vector<uint8_t> mesh_ply_bytes(const geometry::Mesh& mesh);
std::string mesh_obj_text(const geometry::Mesh& mesh);

void write_mesh_ply(const std::filesystem::path& path, const geometry::Mesh& mesh);
void write_mesh_obj(const std::filesystem::path& path, const geometry::Mesh& mesh);
// .ply or .obj (case-insensitive); anything else is an InputError.
void write_mesh(const std::filesystem::path& path, const geometry::Mesh& mesh);
bool is_mesh_extension(const std::filesystem::path& path);

}  // namespace bpc::io
