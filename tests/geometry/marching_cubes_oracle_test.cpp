// Marching cubes against skimage 0.19.3 as Point-E calls it, on the volumes
// recorded in fixtures/sdf (docs/fidelity.md): the corgi grid, the mean-centred
// fallback grid and the mc_stress field (ambiguous cells, interior vertices,
// exact zeros). Sizes, spacing and offsets come from fixture.json.
#include "blendedpc/geometry/marching_cubes.hpp"

#include <nlohmann/json.hpp>

#include <fstream>

#include "blendedpc/weights/safetensors.hpp"
#include "mesh_compare.hpp"
#include "testing/testing.hpp"

using namespace bpc;
using namespace bpc::geometry;

namespace {

std::filesystem::path sdf_dir() { return bpc::testing::fixtures_dir() / "sdf"; }

nlohmann::json fixture_json() {
  std::ifstream in(sdf_dir() / "fixture.json");
  return nlohmann::json::parse(in);
}

std::vector<float> floats(const weights::SafeTensorsFile& f, const std::string& name) {
  auto t = f.floats(name);
  return {t.data, t.data + t.numel()};
}

std::vector<int64_t> longs(const weights::SafeTensorsFile& f, const std::string& name) {
  auto v = f.ints(name);
  return {v.begin(), v.end()};
}

// marching_cubes_mesh's steps 5-7 on a volume (point_e/util/pc_to_mesh.py).
Mesh upstream_mesh(const std::vector<float>& volume, int g, double side) {
  MarchingCubesOptions o;
  const double voxel = side / (g - 1);
  o.spacing = {voxel, voxel, voxel};
  Mesh m = marching_cubes(volume, {g, g, g}, o);
  for (size_t f = 0; f < m.face_count(); ++f) std::swap(m.faces[f * 3], m.faces[f * 3 + 1]);
  for (float& v : m.verts) v += float(-side / 2);
  return m;
}

void expect_matches(const std::string& label, const Mesh& m, const weights::SafeTensorsFile& f,
                    const std::string& prefix, bool normals = true) {
  auto rv = floats(f, prefix + ".verts");
  auto rf = longs(f, prefix + ".faces");
  EXPECT_EQ(m.face_count(), rf.size() / 3) << label;
  EXPECT_EQ(m.vertex_count(), rv.size() / 3) << label;
  auto d = test::compare_meshes(m.verts, m.faces, rv, rf, 1e-5);
  std::printf("[ mesh   ] %-28s V=%zu F=%zu  max vertex dist %.2e  unmatched %zu/%zu  face mismatches %zu\n",
              label.c_str(), m.vertex_count(), m.face_count(), d.max_vertex_dist, d.unmatched_ours, d.unmatched_ref,
              d.face_mismatches);
  EXPECT_EQ(d.unmatched_ours, 0u) << label;
  EXPECT_EQ(d.unmatched_ref, 0u) << label;
  EXPECT_EQ(d.face_mismatches, 0u) << label;
  if (normals && f.has(prefix + ".normals") && m.vertex_count() * 3 == rv.size()) {
    auto rn = floats(f, prefix + ".normals");
    BPC_EXPECT_CLOSE(label + " normals", m.normals.data(), rn.data(), rn.size(), 1e-5);
  }
}

}  // namespace

TEST(MarchingCubesOracle, CorgiGridMatchesSkimage) {
  BPC_REQUIRE_DIR(sdf_dir());
  auto fx = fixture_json()["marching_cubes_mesh"]["args"];
  auto f = weights::SafeTensorsFile::open(sdf_dir() / "mesh.safetensors");
  const int g = fx["grid_size"].get<int>();
  Mesh m = upstream_mesh(floats(*f, "grid.sdf"), g, fx["side_length"].get<double>());
  expect_matches("corgi grid", m, *f, "mesh");
}

TEST(MarchingCubesOracle, CentredFallbackGridMatchesSkimage) {
  BPC_REQUIRE_DIR(sdf_dir());
  auto fx = fixture_json()["fallback_case"];
  auto f = weights::SafeTensorsFile::open(sdf_dir() / "fallback.safetensors");
  Mesh m = upstream_mesh(floats(*f, "grid.sdf_centred"), fx["grid_size"].get<int>(), fx["side_length"].get<double>());
  expect_matches("fallback grid", m, *f, "mesh");
}

TEST(MarchingCubesOracle, StressFieldMatchesSkimage) {
  BPC_REQUIRE_DIR(sdf_dir());
  auto fx = fixture_json()["mc_stress"];
  auto f = weights::SafeTensorsFile::open(sdf_dir() / "mc_stress.safetensors");
  const int g = fx["grid_size"].get<int>();
  const double side = fx["side_length"].get<double>();
  auto volume = floats(*f, "volume");
  Mesh m = upstream_mesh(volume, g, side);
  expect_matches("mc_stress", m, *f, "mesh");
  // skimage's own output before remove_degenerate_faces (no shift, no swap)
  MarchingCubesOptions o;
  const double voxel = side / (g - 1);
  o.spacing = {voxel, voxel, voxel};
  o.allow_degenerate = true;
  Mesh raw = marching_cubes(volume, {g, g, g}, o);
  // allow_degenerate keeps skimage's float64 vertices; ours are float32 of them
  expect_matches("mc_stress allow_degenerate", raw, *f, "skimage_degenerate", false);
}

