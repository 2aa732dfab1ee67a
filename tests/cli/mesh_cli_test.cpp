// `blendedpc mesh` through the real CLI on a tiny generated SDF model (label
// tiny): exit codes, the PLY / OBJ files, a mesh whose only open edges lie on
// the SDF grid's outer faces, and the bad inputs (exit 2, no output).
#include <cmath>
#include <cstring>
#include <fstream>
#include <map>
#include <sstream>

#include "blendedpc/core/fileutil.hpp"
#include "cli_helpers.hpp"
#include "testing/testing.hpp"

namespace fs = std::filesystem;
using namespace bpc::testing::cli;

namespace {

// A lumpy closed shell of n points, Y up, radius ~0.4 (an .xyz text file).
void write_cloud(const fs::path& p, int n, bool with_nan = false) {
  std::ostringstream s;
  for (int i = 0; i < n; ++i) {
    const double u = (i + 0.5) / n, phi = std::acos(1 - 2 * u), th = 2.399963229728653 * i;
    const double r = 0.35 + 0.05 * std::sin(3 * th) * std::sin(2 * phi);
    s << r * std::sin(phi) * std::cos(th) << " " << 1.3 * r * std::cos(phi) << " " << r * std::sin(phi) * std::sin(th)
      << "\n";
  }
  if (with_nan) s << "nan 0 0\n";
  bpc::write_text_atomically(p, s.str());
}

struct PlyMesh {
  std::vector<float> v;
  std::vector<int32_t> f;
  bool colours = false;
};

// Reads the binary PLY the CLI writes (float xyz [uchar rgb], list uchar int faces).
PlyMesh read_mesh_ply(const fs::path& p) {
  auto bytes = bpc::read_file_bytes(p);
  std::string head(bytes.begin(), bytes.begin() + std::min<size_t>(bytes.size(), 1024));
  const size_t end = head.find("end_header\n");
  EXPECT_NE(end, std::string::npos);
  PlyMesh m;
  size_t nv = 0, nf = 0;
  std::istringstream hs(head.substr(0, end));
  for (std::string line; std::getline(hs, line);) {
    if (line.rfind("element vertex ", 0) == 0) nv = std::stoul(line.substr(15));
    if (line.rfind("element face ", 0) == 0) nf = std::stoul(line.substr(13));
    if (line == "property uchar red") m.colours = true;
  }
  size_t o = end + 11;
  const size_t vsize = 12 + (m.colours ? 3 : 0);
  EXPECT_EQ(bytes.size(), o + nv * vsize + nf * 13);
  m.v.resize(nv * 3);
  for (size_t i = 0; i < nv; ++i) std::memcpy(&m.v[i * 3], &bytes[o + i * vsize], 12);
  o += nv * vsize;
  m.f.resize(nf * 3);
  for (size_t i = 0; i < nf; ++i) {
    EXPECT_EQ(bytes[o + i * 13], 3);
    std::memcpy(&m.f[i * 3], &bytes[o + i * 13 + 1], 12);
  }
  return m;
}

}  // namespace

TEST(MeshCli, MeshIsClosedExceptOnTheGridBoundary) {
  bpc::testing::ScratchDir dir("mesh_cli");
  write_cloud(dir / "cloud.xyz", 3000);
  std::string out;
  const std::string cmd = bin() + " mesh --quiet --in " + (dir / "cloud.xyz").string() + " --models " +
                          tiny_models().string() + " --grid 24 --out ";
  ASSERT_EQ(run_command(cmd + (dir / "m.ply").string(), &out), 0) << out;
  PlyMesh m = read_mesh_ply(dir / "m.ply");
  ASSERT_GT(m.f.size(), 0u);
  EXPECT_FALSE(m.colours);  // the cloud has none
  for (int32_t i : m.f) ASSERT_TRUE(i >= 0 && size_t(i) < m.v.size() / 3);
  // Marching cubes leaves the surface open only where it leaves the grid; the
  // grid's outer faces are where the vertices reach their extreme coordinates.
  float lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
  for (size_t i = 0; i < m.v.size(); ++i) lo[i % 3] = std::min(lo[i % 3], m.v[i]), hi[i % 3] = std::max(hi[i % 3], m.v[i]);
  std::map<std::pair<int32_t, int32_t>, int> uses;
  for (size_t f = 0; f < m.f.size() / 3; ++f)
    for (int j = 0; j < 3; ++j) {
      int32_t a = m.f[f * 3 + j], b = m.f[f * 3 + (j + 1) % 3];
      ++uses[{std::min(a, b), std::max(a, b)}];
    }
  size_t open = 0, open_inside = 0;
  auto on_boundary = [&](int32_t v) {
    for (int c = 0; c < 3; ++c) {
      const float tol = 1e-5f * std::max(1.f, hi[c] - lo[c]);
      if (std::fabs(m.v[v * 3 + c] - lo[c]) <= tol || std::fabs(m.v[v * 3 + c] - hi[c]) <= tol) return true;
    }
    return false;
  };
  for (auto& [e, k] : uses) {
    EXPECT_LE(k, 2) << "an edge shared by more than two faces";
    if (k == 1) {
      ++open;
      open_inside += !(on_boundary(e.first) && on_boundary(e.second));
    }
  }
  std::printf("mesh: %zu vertices, %zu faces, %zu open edges\n", m.v.size() / 3, m.f.size() / 3, open);
  EXPECT_EQ(open_inside, 0u) << "open edges away from the grid boundary";

  // .obj by extension: the same mesh
  ASSERT_EQ(run_command(cmd + (dir / "m.obj").string(), &out), 0) << out;
  std::ifstream obj(dir / "m.obj");
  size_t nv = 0, nf = 0;
  for (std::string line; std::getline(obj, line);) nv += line.rfind("v ", 0) == 0, nf += line.rfind("f ", 0) == 0;
  EXPECT_EQ(nv, m.v.size() / 3);
  EXPECT_EQ(nf, m.f.size() / 3);
}

TEST(MeshCli, BadInputExitsTwoWithoutOutput) {
  bpc::testing::ScratchDir dir("mesh_cli_bad");
  write_cloud(dir / "cloud.xyz", 3000);
  write_cloud(dir / "few.xyz", 200);
  write_cloud(dir / "nan.xyz", 3000, true);
  const std::string base = bin() + " mesh --quiet --models " + tiny_models().string();
  struct Case {
    std::string args, needle;
  } cases[] = {
      {" --in " + (dir / "cloud.xyz").string() + " --grid 1", "--grid 1"},
      {" --in " + (dir / "few.xyz").string(), "context"},
      {" --in " + (dir / "nan.xyz").string(), "nan.xyz"},
      {" --in " + (dir / "missing.xyz").string(), "missing.xyz"},
  };
  for (auto& c : cases) {
    std::string out;
    EXPECT_EQ(run_command(base + c.args + " --out " + (dir / "o.ply").string(), &out), 2) << c.args << "\n" << out;
    EXPECT_NE(out.find("blendedpc: error: "), std::string::npos) << out;
    EXPECT_NE(out.find(c.needle), std::string::npos) << out;
    EXPECT_FALSE(fs::exists(dir / "o.ply")) << c.args;
  }
  std::string out;
  EXPECT_EQ(run_command(base + " --in " + (dir / "cloud.xyz").string() + " --out " + (dir / "o.stl").string(), &out), 2);
  EXPECT_NE(out.find(".ply or .obj"), std::string::npos) << out;
}
