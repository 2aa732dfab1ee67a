#include "blendedpc/core/strings.hpp"
#include "blendedpc/io/mesh_write.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstring>

#include "blendedpc/core/error.hpp"
#include "blendedpc/core/fileutil.hpp"

namespace bpc::io {

namespace {

void put(std::vector<uint8_t>& out, const void* p, size_t n) {
  const auto* b = static_cast<const uint8_t*>(p);
  out.insert(out.end(), b, b + n);
}

std::string lower_ext(const std::filesystem::path& p) {
  return to_lower(p.extension().string());
}

void check(const geometry::Mesh& m) {
  if (m.verts.size() % 3 || m.faces.size() % 3 || (!m.rgb.empty() && m.rgb.size() != m.verts.size()))
    throw Error("mesh", "inconsistent vertex, face or colour arrays");
  const int32_t nv = int32_t(m.vertex_count());
  for (int32_t f : m.faces)
    if (f < 0 || f >= nv) throw Error("mesh", "face index " + std::to_string(f) + " out of range");
}

}  // namespace

std::vector<uint8_t> mesh_ply_bytes(const geometry::Mesh& m) {
  check(m);
  const bool colours = !m.rgb.empty();
  std::string h = "ply\nformat binary_little_endian 1.0\nelement vertex " + std::to_string(m.vertex_count()) +
                  "\nproperty float x\nproperty float y\nproperty float z\n";
  if (colours) h += "property uchar red\nproperty uchar green\nproperty uchar blue\n";
  h += "element face " + std::to_string(m.face_count()) + "\nproperty list uchar int vertex_index\nend_header\n";
  std::vector<uint8_t> out(h.begin(), h.end());
  out.reserve(out.size() + m.vertex_count() * 15 + m.face_count() * 13);
  for (size_t i = 0; i < m.vertex_count(); ++i) {
    put(out, &m.verts[i * 3], 3 * sizeof(float));
    if (colours)
      for (int c = 0; c < 3; ++c) {
        // np.round(rgb * 255.499).astype(uint8): a float32 product, half to even
        const float v = std::nearbyint(m.rgb[i * 3 + c] * 255.499f);
        out.push_back(uint8_t(std::clamp(v, 0.f, 255.f)));
      }
  }
  for (size_t f = 0; f < m.face_count(); ++f) {
    out.push_back(3);
    put(out, &m.faces[f * 3], 3 * sizeof(int32_t));
  }
  return out;
}

std::string mesh_obj_text(const geometry::Mesh& m) {
  check(m);
  std::string s;
  s.reserve(m.vertex_count() * 40 + m.face_count() * 24);
  char buf[160];
  for (size_t i = 0; i < m.vertex_count(); ++i) {
    const float* v = &m.verts[i * 3];
    int n = m.rgb.empty() ? std::snprintf(buf, sizeof buf, "v %.9g %.9g %.9g\n", v[0], v[1], v[2])
                          : std::snprintf(buf, sizeof buf, "v %.9g %.9g %.9g %.6g %.6g %.6g\n", v[0], v[1], v[2],
                                          m.rgb[i * 3], m.rgb[i * 3 + 1], m.rgb[i * 3 + 2]);
    s.append(buf, size_t(n));
  }
  for (size_t f = 0; f < m.face_count(); ++f) {
    int n = std::snprintf(buf, sizeof buf, "f %d %d %d\n", m.faces[f * 3] + 1, m.faces[f * 3 + 1] + 1,
                          m.faces[f * 3 + 2] + 1);
    s.append(buf, size_t(n));
  }
  return s;
}

void write_mesh_ply(const std::filesystem::path& path, const geometry::Mesh& m) {
  auto bytes = mesh_ply_bytes(m);
  write_file_atomically(path, bytes.data(), bytes.size());
}

void write_mesh_obj(const std::filesystem::path& path, const geometry::Mesh& m) {
  write_text_atomically(path, mesh_obj_text(m));
}

bool is_mesh_extension(const std::filesystem::path& path) {
  const auto e = lower_ext(path);
  return e == ".ply" || e == ".obj";
}

void write_mesh(const std::filesystem::path& path, const geometry::Mesh& m) {
  const auto e = lower_ext(path);
  if (e == ".ply") return write_mesh_ply(path, m);
  if (e == ".obj") return write_mesh_obj(path, m);
  throw InputError(path.string(), "unknown mesh format '" + e + "', expected .ply or .obj");
}

}  // namespace bpc::io
