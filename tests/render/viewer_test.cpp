// The HTML viewer page (render/viewer.hpp): what it embeds, checked by parsing
// the page's data back; the browser tests (tests/browser) check what it draws.
#include <gtest/gtest.h>

#include <cstring>
#include <fstream>
#include <nlohmann/json.hpp>

#include "blendedpc/core/error.hpp"
#include "blendedpc/core/fileutil.hpp"
#include "blendedpc/io/ply.hpp"
#include "blendedpc/render/viewer.hpp"
#include "testing/testing.hpp"

namespace fs = std::filesystem;
using namespace bpc::render;

namespace {

// A stand-in for libjs-three's two files, so the page can be built without it.
fs::path fake_three(const bpc::testing::ScratchDir& dir) {
  fs::create_directories(dir / "three/examples/js/controls");
  bpc::write_text_atomically(dir / "three/three.min.js", "var THREE_STANDIN = 1;\n");
  bpc::write_text_atomically(dir / "three/examples/js/controls/OrbitControls.js", "var ORBIT_STANDIN = 2;\n");
  return dir / "three";
}

std::vector<uint8_t> unbase64(const std::string& s) {
  auto v = [](char c) -> int {
    if (c >= 'A' && c <= 'Z') return c - 'A';
    if (c >= 'a' && c <= 'z') return c - 'a' + 26;
    if (c >= '0' && c <= '9') return c - '0' + 52;
    return c == '+' ? 62 : c == '/' ? 63 : -1;
  };
  std::vector<uint8_t> out;
  uint32_t acc = 0;
  int bits = 0;
  for (char c : s) {
    const int x = v(c);
    if (x < 0) break;  // '='
    acc = acc << 6 | uint32_t(x);
    bits += 6;
    if (bits >= 8) {
      bits -= 8;
      out.push_back(uint8_t(acc >> bits));
    }
  }
  return out;
}
template <class T>
std::vector<T> decode(const nlohmann::json& j) {
  auto b = unbase64(j.get<std::string>());
  std::vector<T> r(b.size() / sizeof(T));
  std::memcpy(r.data(), b.data(), r.size() * sizeof(T));
  return r;
}

nlohmann::json page_data(const std::string& page) {
  const std::string open = "<script type=\"application/json\" id=\"bpc-data\">";
  const size_t a = page.find(open);
  EXPECT_NE(a, std::string::npos);
  const size_t b = page.find("</script>", a);
  return nlohmann::json::parse(page.substr(a + open.size(), b - a - open.size()));
}

EditView small_edit() {
  EditView v;
  v.name = "chair-shorter-legs";
  v.metadata_json = R"({"prompt": "shorter legs </script><b>", "category": "chair", "part": "leg", "t_r": 20,
                        "frame": "Y up, bbox-centred and scaled to radius 0.4", "seconds": {"total": 1.5}})";
  // Y-up input: the four corners of a square in y = 0 and one point above.
  v.input.coords.resize(5, 3);
  v.input.coords << -1, 0, -1, 1, 0, -1, 1, 0, 1, -1, 0, 1, 0, 2, 0;
  v.output.coords.resize(7, 3);  // the 5 model points (the top one moved) and 2 upsampled points
  v.output.coords << -1, 0, -1, 1, 0, -1, 1, 0, 1, -1, 0, 1, 0, 1, 0,  //
      0.9f, 0.1f, 0.9f, 0.1f, 1.1f, 0.f;
  v.copy = v.input;
  v.edited = {0, 0, 0, 0, 1};
  return v;
}

}  // namespace

TEST(Viewer, PageEmbedsThreeJsAndTheCloudsInThePointEFrame) {
  bpc::testing::ScratchDir dir("viewer");
  ViewerOptions o;
  o.three_dir = fake_three(dir);
  o.title = "a <title> & more";
  const std::string page = viewer_html({small_edit()}, o);
  EXPECT_NE(page.find("var THREE_STANDIN = 1;"), std::string::npos);
  EXPECT_NE(page.find("var ORBIT_STANDIN = 2;"), std::string::npos);
  EXPECT_NE(page.find("<title>a &lt;title&gt; &amp; more</title>"), std::string::npos);
  EXPECT_EQ(page.find("@@"), std::string::npos);  // every marker filled
  EXPECT_EQ(page.find("</script><b>"), std::string::npos);  // the prompt cannot close the data script

  const auto data = page_data(page);
  ASSERT_EQ(data["entries"].size(), 1u);
  const auto& e = data["entries"][0];
  EXPECT_EQ(e["meta"]["prompt"], "shorter legs </script><b>");
  EXPECT_EQ(e["meta"]["t_r"], 20);
  // Point-E frame of a Y-up point (x, y, z) is (-z, x, y); the input's bounding-box
  // centre (0, 1, 0) goes to the origin and its farthest point (the four corners at
  // distance sqrt(3), and the top at 1) to radius 0.4.
  const auto in = decode<float>(e["input"]["pos"]);
  ASSERT_EQ(in.size(), 15u);
  const float s = 0.4f / std::sqrt(3.f);
  const float expect_in[15] = {s, -s, -s, s, s, -s, -s, s, -s, -s, -s, -s, 0, 0, s};
  for (int i = 0; i < 15; ++i) EXPECT_NEAR(in[size_t(i)], expect_in[i], 1e-6f) << i;
  const auto out = decode<float>(e["output"]["pos"]);
  ASSERT_EQ(out.size(), 21u);
  EXPECT_NEAR(out[14], 0.f, 1e-6f);  // the moved top point: y = 1 is the centre height
  // Morph sources: the model's points by index, upsampled ones by their nearest base point.
  EXPECT_EQ(decode<int32_t>(e["output"]["src"]), (std::vector<int32_t>{0, 1, 2, 3, 4, 2, 4}));
  EXPECT_EQ(decode<uint8_t>(e["edited"]), (std::vector<uint8_t>{0, 0, 0, 0, 1}));
  EXPECT_EQ(decode<uint8_t>(e["input"]["col"]).size(), 15u);
  EXPECT_TRUE(e.contains("copy"));
}

TEST(Viewer, ZUpCloudsAreNotRotated) {
  bpc::testing::ScratchDir dir("viewer_z");
  ViewerOptions o;
  o.three_dir = fake_three(dir);
  EditView v = small_edit();
  v.up = "z";
  const auto in = decode<float>(page_data(viewer_html({v}, o))["entries"][0]["input"]["pos"]);
  const float s = 0.4f / std::sqrt(3.f);  // centre (0, 1, 0), the same radius
  EXPECT_NEAR(in[0], -s, 1e-6f);
  EXPECT_NEAR(in[1], -s, 1e-6f);
  EXPECT_NEAR(in[2], -s, 1e-6f);
}

TEST(Viewer, MissingThreeJsSaysHowToInstallIt) {
  ViewerOptions o;
  o.three_dir = "/nonexistent/three";
  try {
    find_three_js(o);
    FAIL() << "no error";
  } catch (const bpc::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("apt-get install libjs-three"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("/nonexistent/three/three.min.js"), std::string::npos) << e.what();
  }
}

TEST(Viewer, ReadsEditFoldersAndTheParentOfAMultiPromptRun) {
  bpc::testing::ScratchDir dir("viewer_folders");
  const EditView v = small_edit();
  for (const char* name : {"b-taller-back", "a-shorter-legs"}) {
    const fs::path d = dir / "run" / name;
    fs::create_directories(d);
    bpc::io::write_ply(d / "output.ply", v.output);
    bpc::io::write_ply(d / "input_5.ply", v.input);
    bpc::io::PointCloud masked = v.input;
    masked.labels = {0, 0, 0, 0, 1};
    bpc::io::write_ply(d / "masked.ply", masked);
    bpc::write_text_atomically(d / "metadata.json", R"({"prompt": "p", "frame": "Z up, bbox-centred"})");
  }
  fs::create_directories(dir / "run" / "not-an-edit");
  const auto folders = edit_folders(dir / "run");
  ASSERT_EQ(folders.size(), 2u);
  EXPECT_EQ(folders[0].filename(), "a-shorter-legs");
  EXPECT_EQ(edit_folders(folders[1]), std::vector<fs::path>{folders[1]});
  const EditView r = load_edit_folder(folders[0]);
  EXPECT_EQ(r.name, "a-shorter-legs");
  EXPECT_EQ(r.up, "z");
  EXPECT_EQ(r.input.size(), 5);
  EXPECT_EQ(r.output.size(), 7);
  EXPECT_EQ(r.copy.size(), 0);
  EXPECT_EQ(r.edited, (std::vector<int32_t>{0, 0, 0, 0, 1}));
  EXPECT_THROW(edit_folders(dir / "run" / "not-an-edit"), bpc::InputError);
  EXPECT_THROW(load_edit_folder(dir / "run" / "not-an-edit"), bpc::InputError);
  bpc::write_text_atomically(folders[1] / "metadata.json", "{not json");
  EXPECT_THROW(load_edit_folder(folders[1]), bpc::InputError);
}
