// The mesh writers' formats on a hand-written triangle, and their refusals.
#include "blendedpc/io/mesh_write.hpp"

#include <gtest/gtest.h>

#include "blendedpc/core/error.hpp"

TEST(MeshWrite, ObjListsVerticesAndOneBasedFaces) {
  bpc::geometry::Mesh m;
  m.verts = {0, 0, 0, 1, 0, 0, 0, 1, 0};
  m.faces = {0, 1, 2};
  EXPECT_EQ(bpc::io::mesh_obj_text(m), "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
  m.faces = {0, 1, 3};
  EXPECT_THROW(bpc::io::mesh_ply_bytes(m), bpc::Error);
  EXPECT_THROW(bpc::io::write_mesh("x.stl", bpc::geometry::Mesh{}), bpc::InputError);
}
