#pragma once
// Helpers shared by the CLI tests: the binary, the tiny models, generated shapes.
#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include "testing/testing.hpp"

namespace bpc::testing::cli {

namespace fs = std::filesystem;
using bpc::testing::run_command;

inline std::string bin() { return bpc::testing::blendedpc_bin().string(); }
inline fs::path tiny_tool() { return fs::path(BLENDEDPC_TEST_BINARY_DIR) / "tools/make-tiny-weights/make-tiny-weights"; }

// Tiny models, generated once per test binary run.
inline const fs::path& tiny_models() {
  static fs::path dir = [] {
    fs::path d = fs::path(BLENDEDPC_TEST_BINARY_DIR) / "test-scratch" / "tiny-models";
    std::string out;
    int rc = run_command(tiny_tool().string() + " --out " + d.string(), &out);
    if (rc != 0) throw std::runtime_error("make-tiny-weights failed: " + out);
    return d;
  }();
  return dir;
}

// A chair the project generates: seat slab, four legs, a back, Y up, with
// ShapeNet-part labels of BlendedPC's table (back 0, seat 1, leg 2).
inline void write_generated_chair(const fs::path& ply, const fs::path& labels_txt, int n = 6000) {
  std::mt19937 g(7);
  std::uniform_real_distribution<float> u(0.f, 1.f);
  struct Box { float x0, x1, y0, y1, z0, z1; int label; };
  std::vector<Box> boxes = {
      {-0.25f, 0.25f, 0.40f, 0.46f, -0.25f, 0.25f, 1},                      // seat
      {-0.25f, 0.25f, 0.46f, 1.00f, -0.25f, -0.20f, 0},                     // back
      {-0.25f, -0.20f, 0.f, 0.40f, -0.25f, -0.20f, 2}, {0.20f, 0.25f, 0.f, 0.40f, -0.25f, -0.20f, 2},
      {-0.25f, -0.20f, 0.f, 0.40f, 0.20f, 0.25f, 2},   {0.20f, 0.25f, 0.f, 0.40f, 0.20f, 0.25f, 2}};
  std::ofstream f(ply), l(labels_txt);
  f << "ply\nformat ascii 1.0\nelement vertex " << n << "\nproperty float x\nproperty float y\nproperty float z\nend_header\n";
  for (int i = 0; i < n; ++i) {
    const Box& b = boxes[size_t(i) % boxes.size()];
    f << b.x0 + u(g) * (b.x1 - b.x0) << " " << b.y0 + u(g) * (b.y1 - b.y0) << " " << b.z0 + u(g) * (b.z1 - b.z0) << "\n";
    l << b.label << "\n";
  }
}

inline fs::path sweethome_chair() {
  return bpc::testing::realdata_dir() / "sweethome3d/chairs/BlendSwap-CC-0__chair2/chair2.obj";
}

inline std::string edit_cmd(const fs::path& in, const fs::path& out, const std::string& extra) {
  return bin() + " edit --quiet --in " + in.string() + " --category chair --prompt 'shorter legs' --models " +
         tiny_models().string() + " --out " + out.string() + " " + extra;
}

// A copy of the tiny models folder without some files.
inline fs::path models_without(const fs::path& dir, const std::vector<std::string>& leave_out) {
  fs::create_directories(dir);
  for (const auto& e : fs::directory_iterator(tiny_models())) {
    bool skip = false;
    for (auto& l : leave_out) skip |= e.path().filename() == l;
    if (!skip) fs::copy_file(e.path(), dir / e.path().filename(), fs::copy_options::overwrite_existing);
  }
  return dir;
}

}  // namespace bpc::testing::cli
