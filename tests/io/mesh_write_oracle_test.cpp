// The mesh PLY writer against upstream's TriMesh.write_ply (fixtures/sdf
// mesh.ply): the recorded mesh written byte for byte.
#include "blendedpc/io/mesh_write.hpp"

#include "blendedpc/core/fileutil.hpp"
#include "blendedpc/weights/safetensors.hpp"
#include "testing/testing.hpp"

TEST(MeshWriteOracle, PlyIsByteIdenticalToUpstream) {
  const auto dir = bpc::testing::fixtures_dir() / "sdf";
  BPC_REQUIRE_DIR(dir);
  auto f = bpc::weights::SafeTensorsFile::open(dir / "mesh.safetensors");
  bpc::geometry::Mesh m;
  auto v = f->floats("mesh.verts");
  m.verts.assign(v.data, v.data + v.numel());
  auto c = f->floats("mesh.vertex_rgb");
  m.rgb.assign(c.data, c.data + c.numel());
  for (auto i : f->ints("mesh.faces")) m.faces.push_back(int32_t(i));
  auto ours = bpc::io::mesh_ply_bytes(m);
  auto ref = bpc::read_file_bytes(dir / "mesh.ply");
  ASSERT_EQ(ours.size(), ref.size());
  size_t diff = 0;
  for (size_t i = 0; i < ref.size(); ++i) diff += ours[i] != ref[i];
  EXPECT_EQ(diff, 0u) << "bytes differing from upstream's mesh.ply";
}
