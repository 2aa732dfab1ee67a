#include "blendedpc/model/sdf_mesh.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "blendedpc/core/error.hpp"
#include "blendedpc/geometry/marching_cubes.hpp"

namespace bpc::model {

std::vector<float> sdf_grid_coords(int g, double side_length, size_t start, size_t count) {
  // point_e/util/pc_to_mesh.py int_coord_to_float: int64 -> float32, times the
  // float64 voxel size and plus min_coord, each rounded to float32 by torch.
  const float voxel = float(side_length / (g - 1));
  const float min_coord = float(-side_length / 2);
  std::vector<float> out(3 * count);
  const size_t gg = size_t(g) * g;
  for (size_t k = 0; k < count; ++k) {
    const size_t i = start + k;
    const size_t idx[3] = {i / gg, (i / g) % g, i % g};
    for (int a = 0; a < 3; ++a) {
      const float scaled = float(idx[a]) * voxel;
      out[a * count + k] = scaled + min_coord;
    }
  }
  return out;
}

std::vector<float> sdf_grid(SdfModel& model, const SdfEncoded& cloud, const SdfGridOptions& o) {
  if (o.grid_size < 2) throw InputError("grid", std::to_string(o.grid_size) + ", expected at least 2");
  if (o.batch_size < 1) throw InputError("batch size", std::to_string(o.batch_size) + ", expected at least 1");
  if (!(o.side_length > 0) || !std::isfinite(o.side_length))
    throw InputError("side length", std::to_string(o.side_length) + ", expected a positive number");
  const size_t total = size_t(o.grid_size) * o.grid_size * o.grid_size;
  std::vector<float> volume(total);
  const int batches = int((total + o.batch_size - 1) / o.batch_size);
  for (int b = 0; b < batches; ++b) {
    const size_t start = size_t(b) * o.batch_size;
    const size_t count = std::min<size_t>(o.batch_size, total - start);
    const auto q = sdf_grid_coords(o.grid_size, o.side_length, start, count);
    model.predict(cloud, q, std::span<float>(volume.data() + start, count));
    if (o.progress) o.progress({"sdf grid", b + 1, batches});
  }
  return volume;
}

bool centre_one_signed(std::vector<float>& volume) {
  bool all_neg = true, all_pos = true;
  for (float v : volume) {
    all_neg = all_neg && v < 0;
    all_pos = all_pos && v > 0;
  }
  if (!all_neg && !all_pos) return false;
  // numpy's float32 mean: pairwise summation in float32 (blocks of 8
  // accumulators below 128 elements), then one float32 division.
  struct Pairwise {
    static float sum(const float* a, size_t n) {
      if (n < 8) {
        float s = 0.f;
        for (size_t i = 0; i < n; ++i) s += a[i];
        return s;
      }
      if (n <= 128) {
        float r[8];
        for (int j = 0; j < 8; ++j) r[j] = a[j];
        size_t i = 8;
        for (; i + 8 <= n; i += 8)
          for (int j = 0; j < 8; ++j) r[j] += a[i + j];
        float s = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
        for (; i < n; ++i) s += a[i];
        return s;
      }
      size_t n2 = n / 2;
      n2 -= n2 % 8;
      return sum(a, n2) + sum(a + n2, n - n2);
    }
  };
  const float mean = Pairwise::sum(volume.data(), volume.size()) / float(volume.size());
  for (float& v : volume) v -= mean;
  return true;
}

geometry::Mesh mesh_from_grid(std::vector<float> volume, int g, double side_length,
                              std::span<const float> cloud_xyz, std::span<const float> cloud_rgb) {
  centre_one_signed(volume);
  geometry::MarchingCubesOptions mc;
  const double voxel = side_length / (g - 1);
  mc.level = 0.0;
  mc.spacing = {voxel, voxel, voxel};
  mc.descent = true;
  mc.allow_degenerate = false;
  geometry::Mesh m = geometry::marching_cubes(volume, {g, g, g}, mc);
  // "the triangles follow the left-hand rule, but we want to follow the right-hand rule"
  for (size_t f = 0; f < m.face_count(); ++f) std::swap(m.faces[f * 3], m.faces[f * 3 + 1]);
  const float min_coord = float(-side_length / 2);
  for (float& v : m.verts) v += min_coord;
  if (!cloud_rgb.empty()) {
    const size_t n = cloud_xyz.size() / 3;
    if (cloud_rgb.size() != n * 3) throw InputError("cloud colours", "expected [N, 3] for the cloud's N points");
    // Nearest cloud point of each vertex (point_e/util/point_cloud.py
    // nearest_points), in double: first index on ties.
    const size_t nv = m.vertex_count();
    m.rgb.resize(nv * 3);
#pragma omp parallel for schedule(static)
    for (long long i = 0; i < (long long)nv; ++i) {
      const double vx = m.verts[i * 3], vy = m.verts[i * 3 + 1], vz = m.verts[i * 3 + 2];
      double best = std::numeric_limits<double>::infinity();
      size_t arg = 0;
      for (size_t j = 0; j < n; ++j) {
        const double dx = cloud_xyz[j] - vx, dy = cloud_xyz[n + j] - vy, dz = cloud_xyz[2 * n + j] - vz;
        const double d = dx * dx + dy * dy + dz * dz;
        if (d < best) {
          best = d;
          arg = j;
        }
      }
      for (int c = 0; c < 3; ++c) m.rgb[i * 3 + c] = cloud_rgb[arg * 3 + c];
    }
  }
  return m;
}

geometry::Mesh mesh_from_cloud(SdfModel& model, std::span<const float> cloud_xyz, std::span<const float> cloud_rgb,
                               const SdfGridOptions& options) {
  if (cloud_xyz.empty() || cloud_xyz.size() % 3 != 0)
    throw InputError("cloud", "expected [3, N] coordinates with N >= 1");
  for (float v : cloud_xyz)
    if (!std::isfinite(v)) throw InputError("cloud", "non-finite coordinates");
  SdfEncoded enc = model.encode(cloud_xyz);
  std::vector<float> volume = sdf_grid(model, enc, options);
  return mesh_from_grid(std::move(volume), options.grid_size, options.side_length, cloud_xyz, cloud_rgb);
}

}  // namespace bpc::model
