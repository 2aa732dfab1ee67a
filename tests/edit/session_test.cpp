// The edit module's small pieces: prompt slugs, the category a path names, the
// official post-process's nearest-input snap, per-point value files, the
// per-stage noise streams.
#include <gtest/gtest.h>

#include <fstream>

#include "blendedpc/core/error.hpp"
#include "blendedpc/diffusion/noise.hpp"
#include "blendedpc/edit/postprocess.hpp"
#include "blendedpc/edit/session.hpp"
#include "blendedpc/io/point_values.hpp"
#include "testing/testing.hpp"

namespace fs = std::filesystem;
using namespace bpc;

TEST(PromptSlug, LowercasesAndJoinsWordsWithDashes) {
  EXPECT_EQ(edit::prompt_slug("Shorter legs!"), "shorter-legs");
  EXPECT_EQ(edit::prompt_slug("  a   b  "), "a-b");
  EXPECT_EQ(edit::prompt_slug("!!!"), "edit");
  EXPECT_LE(edit::prompt_slug(std::string(200, 'x')).size(), 48u);
}

TEST(CategoryFromPath, FileNameWordsAndFoldersNameTheCategory) {
  EXPECT_EQ(edit::category_from_path("chair.ply"), "chair");
  EXPECT_EQ(edit::category_from_path("/data/My-Lamp_02.obj"), "lamp");
  EXPECT_EQ(edit::category_from_path("/data/tables/x.ply"), "table");
  EXPECT_EQ(edit::category_from_path("/st/chair/ShapeNet/abc123.npz"), "chair");
  EXPECT_EQ(edit::category_from_path("/data/chair2.obj"), "chair");
  EXPECT_EQ(edit::category_from_path("/data/armchair.ply"), "");      // a word, not a part of one
  EXPECT_EQ(edit::category_from_path("/data/shape.ply"), "");
  EXPECT_EQ(edit::category_from_path("/chairs/table.ply"), "");       // two categories: none decides
  EXPECT_EQ(edit::category_from_path("legs.ply"), "");                // part words never decide
}

// Hand-computed: input points on a line at x = 0, 1, 2, 3; an output of two
// base points (the second edited) and two upsampled points.
TEST(Postprocess, KeptPointsSnapToTheirNearestInputPointAndEditedOnesStay) {
  io::Coords input(4, 3);
  input << 0, 0, 0, 1, 0, 0, 2, 0, 0, 3, 0, 0;
  io::Coords out(4, 3);
  out << 0.4f, 0.1f, 0,   // base 0, kept -> (0,0,0)
      2.6f, 0, 0,         // base 1, edited: stays
      0.9f, 0, 0,         // upsampled, nearest base point 0 (kept) -> (1,0,0)
      2.4f, 0.2f, 0;      // upsampled, nearest base point 1 (edited): stays
  auto kept = edit::kept_by_base_mask(out, 2, {1});
  ASSERT_EQ(kept, (std::vector<char>{1, 0, 1, 0}));
  edit::snap_to_nearest(out, kept, input);
  EXPECT_EQ(out.row(0), input.row(0));
  EXPECT_FLOAT_EQ(out(1, 0), 2.6f);
  EXPECT_EQ(out.row(2), input.row(1));
  EXPECT_FLOAT_EQ(out(3, 1), 0.2f);
  // Ties go to the lowest index (scipy's KDTree query returns the first of equals).
  io::Coords q(1, 3);
  q << 0.5f, 0, 0;
  edit::snap_to_nearest(q, {1}, input);
  EXPECT_EQ(q.row(0), input.row(0));
}

TEST(PointValues, TextAndNpyGiveIntegersAndBadValuesNameTheLine) {
  bpc::testing::ScratchDir dir("values");
  std::ofstream(dir / "ok.txt") << "0 1\n2\n";
  EXPECT_EQ(io::read_point_ints(dir / "ok.txt", "label"), (std::vector<int64_t>{0, 1, 2}));
  std::ofstream(dir / "frac.txt") << "0\n1.5\n";
  std::ofstream(dir / "huge.txt") << "0\n1e300\n";
  std::ofstream(dir / "word.txt") << "0\nleg\n";
  std::ofstream(dir / "empty.txt") << "\n";
  for (const char* f : {"frac.txt", "huge.txt", "word.txt"}) {
    try {
      io::read_point_ints(dir / f, "label");
      ADD_FAILURE() << f;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find("line 2"), std::string::npos) << e.what();
    }
  }
  EXPECT_THROW(io::read_point_ints(dir / "empty.txt", "label"), InputError);
}

TEST(StageSeededNoise, EachRunAndStageHasItsOwnStreamWhateverTheOrder) {
  diffusion::StageSeededNoise a(7), b(7);
  std::vector<float> x(8), y(8), z(8), w(8);
  a.randn(x.data(), 8, diffusion::NoiseRole::x_T("copy", "base"));
  a.randn(y.data(), 8, diffusion::NoiseRole::x_T("edit", "upsampler"));
  b.randn(w.data(), 8, diffusion::NoiseRole::x_T("edit", "upsampler"));  // other order
  b.randn(z.data(), 8, diffusion::NoiseRole::x_T("copy", "base"));
  EXPECT_EQ(x, z);
  EXPECT_EQ(y, w);
  EXPECT_NE(x, y);
  diffusion::StageSeededNoise c(8);
  c.randn(z.data(), 8, diffusion::NoiseRole::x_T("copy", "base"));
  EXPECT_NE(x, z);
}
