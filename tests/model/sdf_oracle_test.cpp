// Point-E's SDF model against fixtures/sdf (docs/fidelity.md): encoder latents, the
// SDF at random queries, the debug intermediates and the whole
// marching_cubes_mesh grid, with every size taken from the files.
#include "blendedpc/model/sdf.hpp"

#include <map>

#include "blendedpc/model/sdf_mesh.hpp"
#include "geometry/mesh_compare.hpp"
#include "model_test_util.hpp"
#include "testing/testing.hpp"

using namespace bpc;
using namespace bpc::model;
using bpc::model::test::floats;
using bpc::model::test::ints;

namespace {

std::filesystem::path sdf_dir() { return bpc::testing::fixtures_dir() / "sdf"; }

SdfModel load_fixture_model() {
  auto cfg = test::read_json(sdf_dir() / "fixture.json")["config"];
  SdfLoadOptions o;
  o.check_kind = false;
  o.encoder_heads = cfg["encoder_heads"].get<int>();
  o.decoder_heads = cfg["decoder_heads"].get<int>();
  o.n_ctx = cfg["n_ctx"].get<int>();
  SdfModel m = SdfModel::load(sdf_dir() / "model.safetensors", o);
  EXPECT_EQ(m.config().width, cfg["width"].get<int>());
  EXPECT_EQ(m.config().encoder_layers, cfg["encoder_layers"].get<int>());
  EXPECT_EQ(m.config().decoder_layers, cfg["decoder_layers"].get<int>());
  return m;
}

// Rows [0, rows) of item b of a [B, C, K] tensor, as [C, rows].
std::vector<float> item(const std::vector<float>& v, int b, int c, int k, int rows) {
  std::vector<float> out(size_t(c) * rows);
  for (int ch = 0; ch < c; ++ch)
    for (int i = 0; i < rows; ++i) out[size_t(ch) * rows + i] = v[(size_t(b) * c + ch) * k + i];
  return out;
}

}  // namespace

TEST(SdfOracle, LatentsAndQueriesMatchUpstream) {
  BPC_REQUIRE_DIR(sdf_dir());
  SdfModel m = load_fixture_model();
  auto cases = weights::SafeTensorsFile::open(sdf_dir() / "cases.safetensors");
  const auto cshape = cases->info("clouds").shape;
  const auto qshape = cases->info("queries").shape;
  const int batch = int(cshape[0]), n = int(cshape[2]), mq = int(qshape[2]), w = m.config().width;
  ASSERT_EQ(cshape[1], 3);
  auto clouds = floats(*cases, "clouds");
  auto latents = floats(*cases, "latents");
  auto queries = floats(*cases, "queries");
  auto sdf = floats(*cases, "sdf");
  for (int b = 0; b < batch; ++b) {
    SdfEncoded e = m.encode(item(clouds, b, 3, n, n));
    ASSERT_EQ(e.n, n);
    BPC_EXPECT_CLOSE("latents[" + std::to_string(b) + "]", e.latents.data(), latents.data() + size_t(b) * n * w,
                     size_t(n) * w, 1e-4);
    std::vector<float> out(mq);
    m.predict(e, item(queries, b, 3, mq, mq), out);
    BPC_EXPECT_CLOSE("sdf[" + std::to_string(b) + "]", out.data(), sdf.data() + size_t(b) * mq, mq, 1e-4);
    // Queries are independent: an odd split of the same queries gives the same values.
    const int half = mq / 3 + 1;
    std::vector<float> a(half), rest(mq - half);
    auto q = item(queries, b, 3, mq, mq);
    std::vector<float> qa(3 * size_t(half)), qr(3 * size_t(mq - half));
    for (int c = 0; c < 3; ++c)
      for (int i = 0; i < mq; ++i)
        (i < half ? qa[size_t(c) * half + i] : qr[size_t(c) * (mq - half) + i - half]) = q[size_t(c) * mq + i];
    m.predict(e, qa, a);
    m.predict(e, qr, rest);
    a.insert(a.end(), rest.begin(), rest.end());
    BPC_EXPECT_CLOSE("sdf split[" + std::to_string(b) + "]", a.data(), sdf.data() + size_t(b) * mq, mq, 1e-4);
  }
}

TEST(SdfOracle, DebugIntermediatesMatchUpstream) {
  BPC_REQUIRE_DIR(sdf_dir());
  SdfModel m = load_fixture_model();
  auto cases = weights::SafeTensorsFile::open(sdf_dir() / "cases.safetensors");
  auto dbg = weights::SafeTensorsFile::open(sdf_dir() / "debug.safetensors");
  const auto cshape = cases->info("clouds").shape;
  const auto qshape = cases->info("queries").shape;
  const int n = int(cshape[2]), mq = int(qshape[2]);
  const int dq = int(dbg->info("dec.input_proj").shape[0]);
  std::map<std::string, std::vector<float>> got;
  m.set_debug_hook([&](const std::string& name, int, const float* d, int rows, int cols) {
    got[name].assign(d, d + size_t(rows) * cols);
  });
  auto e = m.encode(item(floats(*cases, "clouds"), 0, 3, n, n));
  std::vector<float> out(dq);
  m.predict(e, item(floats(*cases, "queries"), 0, 3, mq, dq), out);
  int checked = 0;
  for (const char* name : {"enc.input_proj", "enc.after_block_0", "dec.input_proj", "dec.block0.attn",
                           "dec.after_block_0", "dec.ln_post"}) {
    if (!dbg->has(name)) continue;
    auto ref = floats(*dbg, name);
    ASSERT_EQ(got[name].size(), ref.size()) << name;
    BPC_EXPECT_CLOSE(name, got[name].data(), ref.data(), ref.size(), 1e-4);
    ++checked;
  }
  EXPECT_GT(checked, 0);
}

TEST(SdfOracle, MarchingCubesGridMatchesUpstream) {
  BPC_REQUIRE_DIR(sdf_dir());
  SdfModel m = load_fixture_model();
  auto fx = test::read_json(sdf_dir() / "fixture.json");
  for (const char* file : {"mesh.safetensors", "fallback.safetensors"}) {
    SCOPED_TRACE(file);
    auto mesh = weights::SafeTensorsFile::open(sdf_dir() / "mesh.safetensors");
    auto f = weights::SafeTensorsFile::open(sdf_dir() / file);
    const bool fallback = std::string(file) == "fallback.safetensors";
    const auto& args = fallback ? fx["fallback_case"] : fx["marching_cubes_mesh"]["args"];
    SdfGridOptions g;
    g.grid_size = args["grid_size"].get<int>();
    g.side_length = args["side_length"].get<double>();
    g.batch_size = args["batch_size"].get<int>();
    // the input cloud, [N, 3] -> [3, N]
    auto coords = floats(*mesh, "input.coords");
    const int n = int(coords.size() / 3);
    std::vector<float> cloud(coords.size());
    for (int i = 0; i < n; ++i)
      for (int c = 0; c < 3; ++c) cloud[size_t(c) * n + i] = coords[size_t(i) * 3 + c];
    // grid coordinates: bit for bit
    auto ref_coords = floats(*f, "grid.coords");
    auto ours = sdf_grid_coords(g.grid_size, g.side_length, 0, size_t(g.grid_size) * g.grid_size * g.grid_size);
    ASSERT_EQ(ours.size(), ref_coords.size());
    size_t mismatched = 0;
    for (size_t i = 0; i < ours.size(); ++i) mismatched += ours[i] != ref_coords[i];
    EXPECT_EQ(mismatched, 0u) << "grid coordinates differ from upstream's float32 arithmetic";
    auto enc = m.encode(cloud);
    std::vector<float> vol = sdf_grid(m, enc, g);
    auto ref = floats(*f, fallback ? "grid.sdf_raw" : "grid.sdf");
    ASSERT_EQ(vol.size(), ref.size());
    BPC_EXPECT_CLOSE(std::string(file) + " grid sdf", vol.data(), ref.data(), ref.size(), 1e-4);
    if (fallback) {
      // upstream's mean-centring of a one-signed grid, on the recorded values
      auto centred = floats(*f, "grid.sdf_centred");
      auto raw = ref;
      EXPECT_TRUE(centre_one_signed(raw));
      BPC_EXPECT_CLOSE("fallback centred", raw.data(), centred.data(), raw.size(), 1e-6);
    } else {
      auto copy = ref;
      EXPECT_FALSE(centre_one_signed(copy));
    }
  }
}

// marching_cubes_mesh after the network (point_e/util/pc_to_mesh.py marching_cubes_mesh) on the recorded
// volumes: centring, skimage, the face swap, + min_coord, nearest-point colours.
TEST(SdfOracle, MeshFromRecordedGridsMatchesUpstream) {
  BPC_REQUIRE_DIR(sdf_dir());
  auto fx = test::read_json(sdf_dir() / "fixture.json");
  auto mesh = weights::SafeTensorsFile::open(sdf_dir() / "mesh.safetensors");
  auto coords = floats(*mesh, "input.coords");
  auto rgb = floats(*mesh, "input.rgb");
  const int n = int(coords.size() / 3);
  std::vector<float> cloud(coords.size());
  for (int i = 0; i < n; ++i)
    for (int c = 0; c < 3; ++c) cloud[size_t(c) * n + i] = coords[size_t(i) * 3 + c];
  struct Case {
    const char* file;
    const char* volume;
    nlohmann::json args;
  } cases[] = {{"mesh.safetensors", "grid.sdf", fx["marching_cubes_mesh"]["args"]},
               {"fallback.safetensors", "grid.sdf_raw", fx["fallback_case"]},
               {"mc_stress.safetensors", "volume", fx["mc_stress"]}};
  for (auto& c : cases) {
    SCOPED_TRACE(c.file);
    auto f = weights::SafeTensorsFile::open(sdf_dir() / c.file);
    geometry::Mesh m = mesh_from_grid(floats(*f, c.volume), c.args["grid_size"].get<int>(),
                                      c.args["side_length"].get<double>(), cloud, rgb);
    auto rv = floats(*f, "mesh.verts");
    auto rf = f->ints("mesh.faces");
    std::vector<int64_t> rfaces(rf.begin(), rf.end());
    ASSERT_EQ(m.face_count(), rfaces.size() / 3);
    auto d = geometry::test::compare_meshes(m.verts, m.faces, rv, rfaces, 1e-5);
    std::printf("[ mesh   ] %-22s V=%zu F=%zu max vertex dist %.2e, face mismatches %zu\n", c.file, m.vertex_count(),
                m.face_count(), d.max_vertex_dist, d.face_mismatches);
    EXPECT_EQ(d.unmatched_ours + d.unmatched_ref + d.face_mismatches, 0u);
    // our vertex order is upstream's, so colours compare row by row
    auto ref_rgb = floats(*f, "mesh.vertex_rgb");
    ASSERT_EQ(m.rgb.size(), ref_rgb.size());
    BPC_EXPECT_CLOSE(std::string(c.file) + " vertex rgb", m.rgb.data(), ref_rgb.data(), ref_rgb.size(), 0.0);
  }
}
