#include "blendedpc/io/obj.hpp"

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <random>
#include <unordered_map>

#include "blendedpc/core/error.hpp"
#include "blendedpc/core/fileutil.hpp"
#include "parse_util.hpp"

namespace bpc::io {

ObjMesh parse_obj(std::string_view text, const std::string& subject) {
  ObjMesh mesh;
  std::vector<float> v, rgb;
  int64_t with_colour = 0;
  std::unordered_map<std::string, int> group_index;
  int current_group = -1;
  auto open_group = [&](const std::string& name) {
    auto [it, inserted] = group_index.emplace(name, int(mesh.group_names.size()));
    if (inserted) mesh.group_names.push_back(name);
    current_group = it->second;
  };
  std::vector<std::array<int64_t, 3>> tris;  // resolved 0-based, checked after parsing
  std::vector<size_t> tri_line;
  std::vector<int64_t> corners;
  detail::LineReader lines(text);
  std::string_view line;
  while (lines.next(&line)) {
    const auto tok = detail::split_ws(line);
    if (tok.empty() || tok[0][0] == '#') continue;
    const size_t line_no = lines.line_no();
    auto where_s = [&] { return "line " + std::to_string(line_no); };
    if (tok[0] == "v") {
      if (tok.size() < 4) throw InputError(subject, where_s() + ": vertex needs x y z");
      for (int a = 1; a <= 3; ++a)
        v.push_back(float(detail::parse_double(tok[a], subject, [&] { return where_s() + " vertex " + "xyz"[a - 1]; })));
      if (tok.size() >= 7) {  // `v x y z r g b` (colour extension)
        for (int a = 4; a <= 6; ++a)
          rgb.push_back(float(detail::parse_double(tok[a], subject, [&] { return where_s() + " vertex colour"; })));
        ++with_colour;
      } else {
        rgb.insert(rgb.end(), {0.f, 0.f, 0.f});
      }
    } else if (tok[0] == "f") {
      if (tok.size() < 2) throw InputError(subject, where_s() + ": face has no vertex indices");
      corners.clear();
      const int64_t nv = int64_t(v.size() / 3);
      for (size_t c = 1; c < tok.size(); ++c) {
        std::string_view t = tok[c];
        t = t.substr(0, t.find('/'));  // v, v/vt, v//vn, v/vt/vn: the vertex index comes first
        const int64_t idx = detail::parse_int(t, subject, [&] { return where_s() + " face vertex index"; });
        if (idx == 0) throw InputError(subject, where_s() + ": face vertex index 0 (OBJ indices start at 1)");
        corners.push_back(idx > 0 ? idx - 1 : nv + idx);  // negative: relative to the vertices so far
        if (idx < 0 && nv + idx < 0)
          throw InputError(subject, where_s() + ": relative index " + std::to_string(idx) + " before the first vertex");
      }
      if (current_group < 0) open_group("default");
      // a 1- or 2-corner face (exporters write edges this way: Sweet Home 3D's little_lamp2)
      // has no area; it is counted but gives no triangle
      for (size_t k = 1; k + 1 < corners.size(); ++k) {  // fan from the first corner
        tris.push_back({corners[0], corners[k], corners[k + 1]});
        tri_line.push_back(lines.line_no());
        mesh.triangle_group.push_back(current_group);
      }
      ++mesh.face_count;
    } else if (tok[0] == "g" || tok[0] == "o") {
      std::string name;
      for (size_t i = 1; i < tok.size(); ++i) {
        if (i > 1) name.push_back(' ');
        name.append(tok[i].data(), tok[i].size());
      }
      open_group(name.empty() ? "default" : name);
    }
    // vt, vn, usemtl, mtllib, s, l, p and unknown statements carry nothing we sample
  }
  const int64_t nv = int64_t(v.size() / 3);
  mesh.vertices = Eigen::Map<Coords>(v.data(), nv, 3);
  if (nv > 0 && with_colour == nv) mesh.vertex_rgb = Eigen::Map<Colors>(rgb.data(), nv, 3);
  mesh.triangles.reserve(tris.size());
  for (size_t t = 0; t < tris.size(); ++t) {
    std::array<int, 3> tri;
    for (int c = 0; c < 3; ++c) {
      if (tris[t][c] < 0 || tris[t][c] >= nv)
        throw InputError(subject, "line " + std::to_string(tri_line[t]) + ": face vertex index " +
                                      std::to_string(tris[t][c] + 1) + " out of range (the file has " +
                                      std::to_string(nv) + " vertices)");
      tri[c] = int(tris[t][c]);
    }
    mesh.triangles.push_back(tri);
  }
  return mesh;
}

ObjMesh read_obj_mesh(const std::filesystem::path& path) {
  const std::string text = read_file_text(path);
  return parse_obj(text, path.string());
}

PointCloud sample_mesh(const ObjMesh& mesh, int num_points, uint64_t seed, const std::string& subject) {
  if (num_points <= 0 || num_points > kMaxObjSamples)
    throw InputError(subject, "sample count must be in 1.." + std::to_string(kMaxObjSamples) + ", got " +
                                  std::to_string(num_points));
  const size_t nt = mesh.triangles.size();
  std::vector<double> cumulative(nt);
  double total = 0;
  for (size_t t = 0; t < nt; ++t) {
    const auto& tri = mesh.triangles[t];
    const Eigen::Vector3d a = mesh.vertices.row(tri[0]).cast<double>().transpose();
    const Eigen::Vector3d b = mesh.vertices.row(tri[1]).cast<double>().transpose();
    const Eigen::Vector3d c = mesh.vertices.row(tri[2]).cast<double>().transpose();
    const double area = 0.5 * (b - a).cross(c - a).norm();
    if (std::isfinite(area)) total += area;
    cumulative[t] = total;
  }
  if (!(total > 0) || !std::isfinite(total))
    throw InputError(subject, "mesh has no face of non-zero area to sample (" + std::to_string(nt) +
                                  " triangles, " + std::to_string(mesh.vertices.rows()) + " vertices)");
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  PointCloud pc;
  pc.coords.resize(num_points, 3);
  const bool with_rgb = mesh.vertex_rgb.rows() > 0;
  if (with_rgb) pc.rgb.resize(num_points, 3);
  pc.labels.resize(size_t(num_points));
  pc.label_names = mesh.group_names;
  for (int i = 0; i < num_points; ++i) {
    const double r = uniform(rng) * total;
    size_t t = size_t(std::upper_bound(cumulative.begin(), cumulative.end(), r) - cumulative.begin());
    if (t >= nt) t = nt - 1;
    const double su = std::sqrt(uniform(rng)), w = uniform(rng);
    const double wa = 1.0 - su, wb = su * (1.0 - w), wc = su * w;
    const auto& tri = mesh.triangles[t];
    for (int k = 0; k < 3; ++k) {
      pc.coords(i, k) = float(wa * mesh.vertices(tri[0], k) + wb * mesh.vertices(tri[1], k) +
                              wc * mesh.vertices(tri[2], k));
      if (with_rgb)
        pc.rgb(i, k) = float(wa * mesh.vertex_rgb(tri[0], k) + wb * mesh.vertex_rgb(tri[1], k) +
                             wc * mesh.vertex_rgb(tri[2], k));
    }
    pc.labels[size_t(i)] = mesh.triangle_group[t];
  }
  validate(pc, subject);
  return pc;
}

PointCloud read_obj(const std::filesystem::path& path, int num_points, uint64_t seed) {
  return sample_mesh(read_obj_mesh(path), num_points, seed, path.string());
}

}  // namespace bpc::io
