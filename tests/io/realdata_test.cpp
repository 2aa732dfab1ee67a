// Every mesh and cloud under ../shared/realdata (files no one here wrote) loads, with counts
// and bounds checked against facts stated beside them: INDEX.tsv (Sweet Home 3D), the
// fixtures README's ShapeTalk table, the KeypointNet annotations, the realdata README.
#include <algorithm>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>

#include "blendedpc/geometry/frames.hpp"
#include "blendedpc/io/obj.hpp"
#include "blendedpc/io/read.hpp"
#include "testing/testing.hpp"

namespace fs = std::filesystem;
namespace geometry = bpc::geometry;
namespace io = bpc::io;

namespace {

std::vector<std::string> split(const std::string& s, char sep) {
  std::vector<std::string> out;
  std::string cur;
  std::istringstream in(s);
  while (std::getline(in, cur, sep)) out.push_back(cur);
  return out;
}

// "40.265 x 86.768 x 48.871" -> {40.265, 86.768, 48.871}
std::vector<double> parse_extent(const std::string& s) {
  std::vector<double> v;
  for (const auto& part : split(s, 'x')) v.push_back(std::stod(part));
  return v;
}

Eigen::Vector3f extent(const io::Coords& c) {
  Eigen::Vector3f lo, hi;
  geometry::bounding_box(c, &lo, &hi);
  return hi - lo;
}

}  // namespace

TEST(RealData, SweetHome3dObjCountsGroupsAndBoundsMatchIndex) {
  const fs::path dir = bpc::testing::realdata_dir() / "sweethome3d";
  BPC_REQUIRE_DIR(dir);
  std::ifstream index(dir / "INDEX.tsv");
  std::string line;
  std::getline(index, line);
  const auto header = split(line, '\t');
  std::map<std::string, size_t> col;
  for (size_t i = 0; i < header.size(); ++i) col[header[i]] = i;
  for (const char* c : {"category", "folder", "obj", "vertices", "faces", "obj_groups", "bbox_extent_xyz(model units)"})
    ASSERT_TRUE(col.count(c)) << "INDEX.tsv lacks column " << c;
  int models = 0;
  while (std::getline(index, line)) {
    if (line.empty()) continue;
    const auto f = split(line, '\t');
    const fs::path obj = dir / f[col["category"]] / f[col["folder"]] / f[col["obj"]];
    SCOPED_TRACE(obj.string());
    const io::ObjMesh mesh = io::read_obj_mesh(obj);
    EXPECT_EQ(mesh.vertices.rows(), std::stoll(f[col["vertices"]]));
    EXPECT_EQ(mesh.face_count, std::stoll(f[col["faces"]]));
    EXPECT_EQ(int64_t(mesh.group_names.size()), std::stoll(f[col["obj_groups"]]));
    const auto ref = parse_extent(f[col["bbox_extent_xyz(model units)"]]);
    const Eigen::Vector3f ext = extent(mesh.vertices);
    for (int a = 0; a < 3; ++a)  // INDEX rounds to 3 decimals
      EXPECT_NEAR(ext[a], ref[size_t(a)], 5e-4 + 1e-5 * ref[size_t(a)]) << "axis " << a;

    // sampled points lie inside the vertex bounding box and carry group labels
    const io::PointCloud pc = io::sample_mesh(mesh, 2048, 0, obj.string());
    Eigen::Vector3f vlo, vhi, plo, phi;
    geometry::bounding_box(mesh.vertices, &vlo, &vhi);
    geometry::bounding_box(pc.coords, &plo, &phi);
    const float tol = 1e-5f * ext.maxCoeff();
    EXPECT_TRUE(((plo - vlo).array() >= -tol).all() && ((vhi - phi).array() >= -tol).all());
    for (int32_t l : pc.labels) ASSERT_TRUE(l >= 0 && l < int32_t(mesh.group_names.size()));
    ++models;
  }
  std::printf("[ info ] %d Sweet Home 3D meshes checked\n", models);
  EXPECT_GT(models, 0);
}

namespace {
// One row of the fixtures README's ShapeTalk table:
// | chair/ShapeNet/<id>.npz | `pointcloud` | float64 | [16384,3] | (min) | (max) | max norm |
struct ShapeTalkRow {
  std::string file;
  int64_t points = 0;
  double min[3], max[3], max_norm = 0;
};

std::vector<ShapeTalkRow> shapetalk_table(const fs::path& readme) {
  std::vector<ShapeTalkRow> rows;
  std::ifstream in(readme);
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind("| ", 0) != 0 || line.find(".npz") == std::string::npos || line.find("`pointcloud`") == std::string::npos)
      continue;
    auto cells = split(line, '|');
    if (cells.size() < 8) continue;
    for (auto& c : cells) {
      c.erase(0, c.find_first_not_of(" "));
      c.erase(c.find_last_not_of(" ") + 1);
    }
    ShapeTalkRow r;
    r.file = cells[1];
    r.points = std::stoll(cells[4].substr(1));
    auto triple = [](std::string s, double* out) {
      for (char& ch : s)
        if (ch == '(' || ch == ')' || ch == ',') ch = ' ';
      std::istringstream is(s);
      is >> out[0] >> out[1] >> out[2];
    };
    triple(cells[5], r.min);
    triple(cells[6], r.max);
    r.max_norm = std::stod(cells[7]);
    rows.push_back(r);
  }
  return rows;
}
}  // namespace

TEST(RealData, ShapeTalkNpzPointCountsAndBoundsMatchFixturesReadme) {
  const fs::path fixtures = bpc::testing::fixtures_dir();
  BPC_REQUIRE_DIR(fixtures / "shapetalk");
  const auto rows = shapetalk_table(fixtures / "README.md");
  ASSERT_FALSE(rows.empty()) << "no ShapeTalk table in the fixtures README";
  const fs::path restricted = bpc::testing::realdata_dir() / "shapetalk_restricted" / "pointclouds";
  for (const auto& r : rows) {
    for (const fs::path& base : {fixtures / "shapetalk", restricted}) {
      const fs::path p = base / r.file;
      if (!fs::exists(p)) continue;
      SCOPED_TRACE(p.string());
      const io::PointCloud pc = io::read_point_cloud(p);
      EXPECT_EQ(pc.size(), r.points);
      EXPECT_FALSE(pc.has_rgb());
      Eigen::Vector3f lo, hi;
      geometry::bounding_box(pc.coords, &lo, &hi);
      for (int a = 0; a < 3; ++a) {  // the table rounds to 3 decimals
        EXPECT_NEAR(lo[a], r.min[a], 5e-4 + 1e-6);
        EXPECT_NEAR(hi[a], r.max[a], 5e-4 + 1e-6);
      }
      EXPECT_NEAR(pc.coords.rowwise().norm().maxCoeff(), r.max_norm, 5e-4 + 1e-6);
    }
  }
}

TEST(RealData, PointEExampleNpzHave4096PointsWithRgbChannels) {
  const fs::path dir = bpc::testing::realdata_dir() / "pointe_examples";
  BPC_REQUIRE_DIR(dir);
  for (const char* name : {"pc_corgi.npz", "pc_cube_stack.npz"}) {
    SCOPED_TRACE(name);
    const io::PointCloud pc = io::read_point_cloud(dir / name);
    EXPECT_EQ(pc.size(), 4096);  // realdata README: coords (4096,3), R,G,B (4096,) in [0,1]
    ASSERT_TRUE(pc.has_rgb());
    const auto [lo, hi] = std::minmax_element(pc.rgb.data(), pc.rgb.data() + pc.rgb.size());
    EXPECT_GE(*lo, 0.0f);
    EXPECT_LE(*hi, 1.0f);
    EXPECT_GT(*hi - *lo, 0.1f);  // really coloured
  }
}

TEST(RealData, PointECorgiPlyReadsItsVerticesAndUcharColours) {
  const fs::path p = bpc::testing::realdata_dir() / "pointe_examples" / "corgi.ply";
  BPC_REQUIRE_DIR(p.parent_path());
  const io::PointCloud pc = io::read_point_cloud(p);
  EXPECT_EQ(pc.size(), 1585);  // realdata README: 1585 vertices with uchar RGB, 3170 faces (skipped)
  ASSERT_TRUE(pc.has_rgb());
  // uchar colours become multiples of 1/255
  for (int64_t i = 0; i < pc.size(); ++i)
    for (int k = 0; k < 3; ++k) {
      const float v = pc.rgb(i, k) * 255.0f;
      ASSERT_NEAR(v, std::round(v), 1e-3);
    }
}

TEST(RealData, KeypointNetCloudAndMeshAgreeWithTheKeypointAnnotations) {
  const fs::path dir =
      bpc::testing::realdata_dir() / "keypointnet" / "03001627" / "88382b877be91b2a572f8e1c1caad99e";
  BPC_REQUIRE_DIR(dir);
  const io::PointCloud pcd = io::read_point_cloud(dir / "88382b877be91b2a572f8e1c1caad99e.pcd");
  EXPECT_EQ(pcd.size(), 2048);  // realdata README: ASCII PCD, 2048 points, x y z rgb
  ASSERT_TRUE(pcd.has_rgb());
  const io::PointCloud ply = io::read_point_cloud(dir / "model_normalized.ply");
  EXPECT_EQ(ply.size(), 814);  // 814 vertices with normals and colours, 3304 faces
  EXPECT_TRUE(ply.has_rgb());
  const io::ObjMesh obj = io::read_obj_mesh(dir / "model_normalized.obj");
  EXPECT_EQ(obj.face_count, 3304);
  // ShapeNetCore.v2 model_normalized: bounding-box diagonal 1
  EXPECT_NEAR(extent(obj.vertices).norm(), 1.0, 1e-5);

  nlohmann::json kp;
  std::ifstream(dir / "keypoints_chair.json") >> kp;
  const auto& points = kp.at(0).at("keypoints");
  ASSERT_FALSE(points.empty());
  for (const auto& k : points) {
    const Eigen::Vector3f xyz(k["xyz"][0].get<float>(), k["xyz"][1].get<float>(), k["xyz"][2].get<float>());
    // the annotated point is the cloud's point at pcd_info.point_index (printed to 6 decimals)
    const int pi = k["pcd_info"]["point_index"].get<int>();
    ASSERT_LT(pi, pcd.size());
    EXPECT_LT((pcd.coords.row(pi).transpose() - xyz).cwiseAbs().maxCoeff(), 1e-6f);
    // ... and lies on mesh face face_index at barycentric face_uv
    const int fi = k["mesh_info"]["face_index"].get<int>();
    ASSERT_LT(size_t(fi), obj.triangles.size());
    Eigen::Vector3f on_face = Eigen::Vector3f::Zero();
    for (int c = 0; c < 3; ++c)
      on_face += k["mesh_info"]["face_uv"][c].get<float>() * obj.vertices.row(obj.triangles[fi][c]).transpose();
    EXPECT_LT((on_face - xyz).cwiseAbs().maxCoeff(), 1e-6f);
  }
}

TEST(RealData, ShapeNetPartTextCloudReadsLabelsWithANormalsLayout) {
  const fs::path p = bpc::testing::realdata_dir() / "shapenet_part" / "03001627" / "4c97f421c4ea4396d8ac5d7ad0953104.txt";
  BPC_REQUIRE_DIR(p.parent_path());
  io::ReadOptions ro;
  ro.xyz_columns = "xyz___l";  // x y z nx ny nz label
  const io::PointCloud pc = io::read_point_cloud(p, ro);
  EXPECT_EQ(pc.size(), 2764);  // realdata README
  std::map<int, int> count;
  for (int32_t l : pc.labels) ++count[l];
  EXPECT_EQ(count[12], 1042);  // back
  EXPECT_EQ(count[13], 1399);  // seat
  EXPECT_EQ(count[14], 323);   // leg
  EXPECT_EQ(count.count(15), 0u);
}
