// The edit module's small pieces: prompt slugs, the category a path names, the
// official post-process's nearest-input snap, the copy-pass cache key.
#include <gtest/gtest.h>

#include <fstream>

#include "blendedpc/core/error.hpp"
#include "blendedpc/edit/postprocess.hpp"
#include "blendedpc/edit/session.hpp"
#include "blendedpc/synth/random_weights.hpp"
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

// The copy pass depends only on (model file, prepared points, copy prompt, guidance,
// steps, noise, precision): the key changes with each of those and with nothing else.
TEST(CopyPassKey, ChangesWithWhatTheCopyPassReadsAndNothingElse) {
  bpc::testing::ScratchDir dir("copy-key");
  synth::tiny_inpaint_e_weights(synth::inpaint_e_config(16, 1, 2, 64), 3).write(dir / "inpaint-e-chair.safetensors");
  edit::EditSession s({.models_dir = dir.path()});
  edit::InputShape in;
  in.frame = edit::InputFrame::z_up;
  in.cloud.coords = io::Coords::Random(300, 3);
  const edit::PreparedShape shape = s.prepare(in, 0, "chair");
  edit::EditRequest req;
  req.prompt = "shorter legs";
  const std::string key = s.copy_key(shape, req);
  EXPECT_EQ(key.size(), 64u);  // a sha256 in hex

  edit::EditRequest same = req;  // what only the edit pass reads
  same.prompt = "a taller back";
  same.parts = {"back"};
  same.edit.t_r = req.edit.t_r + 5;
  same.postprocess = true;
  EXPECT_EQ(s.copy_key(shape, same), key);

  auto changed = [&](auto&& tweak) {
    edit::EditRequest r = req;
    tweak(r);
    return s.copy_key(shape, r) != key;
  };
  EXPECT_TRUE(changed([](edit::EditRequest& r) { r.copy_prompt = "COPY COPY"; }));
  EXPECT_TRUE(changed([](edit::EditRequest& r) { r.edit.guidance_scale = 2.5; }));
  EXPECT_TRUE(changed([](edit::EditRequest& r) { r.edit.steps = 32; }));
  EXPECT_TRUE(changed([](edit::EditRequest& r) { r.seed = 1; }));
  // Other points (another FPS start) and another model file.
  EXPECT_NE(s.copy_key(s.prepare(in, 1, "chair"), req), key);
  bpc::testing::ScratchDir dir2("copy-key-2");
  synth::tiny_inpaint_e_weights(synth::inpaint_e_config(16, 1, 2, 64), 4).write(dir2 / "inpaint-e-chair.safetensors");
  edit::EditSession s2({.models_dir = dir2.path()});
  EXPECT_NE(s2.copy_key(s2.prepare(in, 0, "chair"), req), key);
}
