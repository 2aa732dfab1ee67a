#include "blendedpc/core/strings.hpp"
#include "blendedpc/edit/prepare.hpp"

#include <algorithm>

#include "blendedpc/core/error.hpp"
#include "blendedpc/geometry/fps.hpp"
#include "blendedpc/io/npy.hpp"

namespace bpc::edit {

namespace fs = std::filesystem;

InputFrame detect_frame(const fs::path& path, const std::string& up) {
  const std::string ext = to_lower(path.extension().string());
  if (ext == ".npz") {
    auto arrays = io::read_npz_arrays(path);
    if (arrays.count("pointcloud")) return InputFrame::shapetalk_npz;
  }
  if (up == "z") return InputFrame::z_up;
  if (up == "y") return InputFrame::y_up;
  throw InputError("--up", "expected y or z, got '" + up + "'");
}

std::string frame_description(InputFrame f) {
  switch (f) {
    case InputFrame::shapetalk_npz: return "ShapeTalk NPZ, Y up, used at its own scale";
    case InputFrame::y_up: return "Y up, bbox-centred and scaled to radius 0.4";
    case InputFrame::z_up: return "Z up, bbox-centred and scaled to radius 0.4";
  }
  return "?";
}

io::Coords Prepared::to_source(const io::Coords& pointe) const {
  io::Coords c = frame == InputFrame::z_up ? pointe : geometry::pointe_to_shapetalk(pointe);
  return frame == InputFrame::shapetalk_npz ? c : norm.invert(c);
}

Prepared prepare_input(const io::PointCloud& cloud, InputFrame frame, int n_points, int64_t start_first,
                       int64_t start_second, const geometry::Normalization* fixed) {
  Prepared p;
  p.frame = frame;
  p.source_points = cloud.size();
  if (cloud.size() < n_points)
    throw InputError("input", "has " + std::to_string(cloud.size()) + " points; the model needs at least " +
                                  std::to_string(n_points) + " (sample a mesh with more points)");
  io::Coords c = cloud.coords;
  // Checked for every frame (a ShapeTalk NPZ too, used at its own scale): finite extent
  // within geometry::kMaxExtent, not a single repeated point.
  geometry::Normalization u = geometry::unit_sphere_normalization(c, geometry::Centering::BoundingBox);
  if (u.scale == 1.0f && (c.rowwise() - c.row(0)).cwiseAbs().maxCoeff() == 0.0f)
    throw InputError("input", "all " + std::to_string(cloud.size()) + " points are the same point: nothing to edit");
  if (frame != InputFrame::shapetalk_npz && fixed) {
    p.norm = *fixed;  // an earlier edit's frame and scale (a chained edit)
    c = p.norm.apply(c);
  } else if (frame != InputFrame::shapetalk_npz) {
    // ShapeTalk-like scale: bbox centre at the origin, largest radius geometry::kShapeTalkRadius.
    p.norm.center = u.center;
    p.norm.scale = u.scale * geometry::kShapeTalkRadius;
    c = p.norm.apply(c);
  }
  io::Coords pe = frame == InputFrame::z_up ? c : geometry::shapetalk_to_pointe(c);
  p.fps_indices = geometry::farthest_point_sample(pe, kFirstFpsPoints, start_first);
  p.fps_coords.resize(int(p.fps_indices.size()), 3);
  for (size_t i = 0; i < p.fps_indices.size(); ++i) p.fps_coords.row(int(i)) = pe.row(p.fps_indices[i]);
  p.model_in_fps = geometry::farthest_point_sample(p.fps_coords, n_points, start_second);
  p.model_coords.resize(n_points, 3);
  p.model_indices.resize(size_t(n_points));
  for (int i = 0; i < n_points; ++i) {
    p.model_coords.row(i) = p.fps_coords.row(p.model_in_fps[size_t(i)]);
    p.model_indices[size_t(i)] = p.fps_indices[size_t(p.model_in_fps[size_t(i)])];
  }
  p.full_guidance.assign(size_t(6) * n_points, 0.f);  // RGB 0: encode() of a colourless cloud
  channels_first(p.model_coords, p.full_guidance.data());
  return p;
}

void channels_first(const io::Coords& coords, float* dst) {
  const Eigen::Index n = coords.rows();
  for (Eigen::Index i = 0; i < n; ++i)
    for (int c = 0; c < 3; ++c) dst[size_t(c) * size_t(n) + size_t(i)] = coords(i, c);
}

SdfContext sdf_context(const io::PointCloud& cloud, InputFrame frame, int n_ctx, const std::string& subject) {
  if (cloud.size() < n_ctx)
    throw InputError(subject, "has " + std::to_string(cloud.size()) + " points; the SDF model's context is " +
                                  std::to_string(n_ctx) + " points (sample the shape with more)");
  SdfContext s;
  s.prep = prepare_input(cloud, frame, n_ctx, 0, 0);
  s.xyz.resize(size_t(3) * n_ctx);
  channels_first(s.prep.model_coords, s.xyz.data());
  if (cloud.has_rgb()) {
    const io::Colors rgb = cloud.rgb(s.prep.model_indices, Eigen::all);  // [n_ctx, 3] row-major
    s.rgb.assign(rgb.data(), rgb.data() + rgb.size());
  }
  return s;
}

void mesh_to_source(geometry::Mesh& m, const Prepared& prep) {
  io::Coords v(Eigen::Index(m.vertex_count()), 3);
  for (Eigen::Index i = 0; i < v.rows(); ++i)
    for (int c = 0; c < 3; ++c) v(i, c) = m.verts[size_t(i) * 3 + c];
  v = prep.to_source(v);
  for (Eigen::Index i = 0; i < v.rows(); ++i)
    for (int c = 0; c < 3; ++c) m.verts[size_t(i) * 3 + c] = v(i, c);
  if (prep.frame != InputFrame::z_up)
    for (size_t f = 0; f < m.face_count(); ++f) std::swap(m.faces[f * 3], m.faces[f * 3 + 1]);
}

}  // namespace bpc::edit
