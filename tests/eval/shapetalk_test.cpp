// ShapeTalk CSV rows (eval/shapetalk.hpp) on the real rows in
// ../shared/realdata/shapetalk_restricted/csv/ (described in the realdata README).
// Expected values were read off the files with Python's csv module.
#include <fstream>
#include <set>

#include "blendedpc/core/error.hpp"
#include "blendedpc/eval/shapetalk.hpp"
#include "testing/errors.hpp"
#include "testing/testing.hpp"

namespace fs = std::filesystem;
using namespace bpc::eval;
using bpc::testing::shapetalk_csv_dir;

namespace {
fs::path chair_csv() { return shapetalk_csv_dir() / "blendedpc_v0_chair_test_head20.csv"; }
fs::path table_csv() { return shapetalk_csv_dir() / "blendedpc_v0_table_test_head16.csv"; }
fs::path lamp_csv() { return shapetalk_csv_dir() / "blendedpc_v0_lamp_test_head16.csv"; }
fs::path kcm_csv() { return shapetalk_csv_dir() / "kcmacauley_shapetalk_preprocessed_filtered_for_shape_removal.csv"; }
}  // namespace

TEST(ShapeTalkCsv, ReadsEveryRealRowByHeaderName) {
  BPC_REQUIRE_DIR(shapetalk_csv_dir());
  EXPECT_EQ(read_shapetalk_csv(chair_csv()).size(), 20u);
  EXPECT_EQ(read_shapetalk_csv(table_csv()).size(), 16u);
  EXPECT_EQ(read_shapetalk_csv(lamp_csv()).size(), 16u);
  auto k = read_shapetalk_csv(kcm_csv());
  ASSERT_EQ(k.size(), 140u);
  // The 25-column ShapeTalk header without BlendedPC's columns.
  EXPECT_EQ(k[0].source_uid, "chair/ShapeNet/ub5d972a1-de16-4d0a-aa40-85cd3a69aa8a");
  EXPECT_EQ(k[0].prompt, "it does not have arms");
  EXPECT_EQ(k[0].utterance, "It does not have arms.");
  EXPECT_EQ(k[0].utterance_llama3, "");
  EXPECT_EQ(k[0].part_keywords, "");
  EXPECT_EQ(k[0].split, "test");
}

TEST(ShapeTalkCsv, BothColumnOrdersGiveTheRightLlamaUtterance) {
  BPC_REQUIRE_DIR(shapetalk_csv_dir());
  // chair: ..., utterance_llama3, source_random_wnlemma; table: ..., source_random_wnlemma, utterance_llama3.
  auto c = read_shapetalk_csv(chair_csv());
  EXPECT_EQ(c[0].utterance_llama3, "a chair with short legs");
  EXPECT_EQ(c[0].part_keywords, "leg");
  EXPECT_EQ(c[0].part_llama3, "a chair with short legs.");
  auto t = read_shapetalk_csv(table_csv());
  EXPECT_EQ(t[0].utterance_llama3, "a table that is square");
  EXPECT_EQ(t[0].part_keywords, "top");
  EXPECT_EQ(t[0].part_llama3, "unknown");
  EXPECT_EQ(t[13].prompt, "the legs meet the table top at the corners");
}

TEST(ShapeTalkCsv, NestedQuotesInListFieldsDoNotShiftColumns) {
  BPC_REQUIRE_DIR(shapetalk_csv_dir());
  // chair row 7: tokens = "['the', 'target', ""'s"", 'legs', ...]" (doubled quotes inside a quoted field).
  auto c = read_shapetalk_csv(chair_csv());
  EXPECT_EQ(c[7].prompt, "the target 's legs are bend at an angle");
  EXPECT_EQ(c[7].utterance_llama3, "a chair with legs that are bend at an angle");
  EXPECT_EQ(c[7].split, "test");
  auto l = read_shapetalk_csv(lamp_csv());
  EXPECT_EQ(l[1].prompt, "the target 's head is far small -er");
  EXPECT_EQ(l[1].part_keywords, "shade");
}

TEST(ShapeTalkCsv, MissingRequiredColumnIsAnInputErrorNamingIt) {
  bpc::testing::ScratchDir d("eval-csv");
  std::ofstream(d / "x.csv") << "source_uid,utterance_spelled\nchair/ShapeNet/a,shorter legs\n";
  {
    const std::string msg = bpc::testing::error_message([&] { read_shapetalk_csv(d / "x.csv"); });
    EXPECT_NE(msg.find("source_object_class"), std::string::npos) << msg;
    EXPECT_NE(msg.find("x.csv"), std::string::npos) << msg;
  }
}

TEST(ShapeTalkSelect, FiltersBySplitAndClassInFileOrder) {
  bpc::testing::ScratchDir d("eval-sel");
  std::ofstream(d / "a.csv") << "utterance_spelled,source_object_class,source_uid,changeit_split\n"
                             << "p0,chair,chair/ShapeNet/a,test\n"
                             << "p1,chair,chair/ShapeNet/b,train\n"
                             << "p2,sofa,sofa/ShapeNet/c,test\n"
                             << "p3,lamp,lamp/ShapeNet/d,test\n";
  RowSelection sel;
  auto rows = select_rows({d / "a.csv"}, sel);
  ASSERT_EQ(rows.size(), 2u);
  EXPECT_EQ(rows[0].csv_row, 0);
  EXPECT_EQ(rows[1].csv_row, 3);
  sel.classes.clear();
  EXPECT_EQ(select_rows({d / "a.csv"}, sel).size(), 3u);
  sel.split = "train";
  EXPECT_EQ(select_rows({d / "a.csv"}, sel).size(), 1u);
  sel.split_column = "no_such_split";
  EXPECT_THROW(select_rows({d / "a.csv"}, sel), bpc::InputError);
}

TEST(ShapeTalkSelect, RealBlendedPcRowsAllSelectedWithUniqueStableIds) {
  BPC_REQUIRE_DIR(shapetalk_csv_dir());
  auto rows = select_rows({chair_csv(), table_csv(), lamp_csv()}, RowSelection{});
  EXPECT_EQ(rows.size(), 52u);
  std::set<std::string> ids;
  for (auto& r : rows) ids.insert(r.row_id);
  EXPECT_EQ(ids.size(), rows.size());
  auto again = select_rows({chair_csv(), table_csv(), lamp_csv()}, RowSelection{});
  for (size_t i = 0; i < rows.size(); ++i) EXPECT_EQ(rows[i].row_id, again[i].row_id);
  EXPECT_EQ(rows[0].row_id.rfind("blendedpc_v0_chair_test_head20.0.chair_ShapeNet_4bbd110ccfc81dd336b0f2a1430e993a.", 0), 0u)
      << rows[0].row_id;
  // ChangeIt3D's restriction drops nothing here; the kcmacauley file has chairs and lamps only.
  EXPECT_EQ(select_rows({kcm_csv()}, RowSelection{}).size(), 140u);
}

TEST(ShapeTalkRowId, DependsOnUtteranceAndRow) {
  std::string a = stable_row_id("x.csv", 3, "chair/ShapeNet/abc", "shorter legs");
  EXPECT_EQ(a, stable_row_id("dir/x.csv", 3, "chair/ShapeNet/abc", "shorter legs"));
  EXPECT_NE(a, stable_row_id("x.csv", 3, "chair/ShapeNet/abc", "taller legs"));
  EXPECT_NE(a, stable_row_id("x.csv", 4, "chair/ShapeNet/abc", "shorter legs"));
  EXPECT_EQ(a.find('/'), std::string::npos);
}

TEST(ShapeTalkPart, FirstPartColumnNamingAPartWinsSkippingUnknownAndSentences) {
  BPC_REQUIRE_DIR(shapetalk_csv_dir());
  auto c = read_shapetalk_csv(chair_csv());
  EXPECT_EQ(csv_part(c[0]).part, "leg");
  EXPECT_EQ(csv_part(c[0]).column, "part_keywords");
  // row 12: part_keywords unknown, part_llama3 a sentence -> no CSV part (from the prompt).
  EXPECT_EQ(csv_part(c[12]).part, "");
  auto t = read_shapetalk_csv(table_csv());
  // row 9: part_keywords unknown, part_llama3 "top".
  EXPECT_EQ(csv_part(t[9]).part, "top");
  EXPECT_EQ(csv_part(t[9]).column, "part_llama3");
  auto l = read_shapetalk_csv(lamp_csv());
  EXPECT_EQ(csv_part(l[2]).part, "tube");
  EXPECT_EQ(csv_part(l[3]).part, "bulb");
  int local = 0;
  for (auto* v : {&c, &t, &l})
    for (auto& r : *v) local += !csv_part(r).part.empty();
  EXPECT_EQ(local, 52 - 2);  // chair rows 12 and 18 have no part anywhere
}

TEST(ShapeTalkPath, AcceptsShapeTalkAndFlatLayouts) {
  bpc::testing::ScratchDir d("eval-path");
  fs::create_directories(d / "a/point_clouds/scaled_to_align_rendering/chair/ShapeNet");
  std::ofstream(d / "a/point_clouds/scaled_to_align_rendering/chair/ShapeNet/x.npz") << "x";
  fs::create_directories(d / "b/chair/ShapeNet");
  std::ofstream(d / "b/chair/ShapeNet/x.npz") << "x";
  EXPECT_EQ(shape_path(d / "a", "chair/ShapeNet/x"), d / "a/point_clouds/scaled_to_align_rendering/chair/ShapeNet/x.npz");
  EXPECT_EQ(shape_path(d / "b", "chair/ShapeNet/x"), d / "b/chair/ShapeNet/x.npz");
  EXPECT_THROW(shape_path(d / "b", "chair/ShapeNet/y"), bpc::InputError);
}

TEST(ShapeTalkShard, ParsesKOverNAndPartitionsEveryRowOnce) {
  EXPECT_EQ(parse_shard("2/5").index, 2);
  EXPECT_EQ(parse_shard("2/5").count, 5);
  for (const char* bad : {"5/5", "1", "-1/3", "a/b", "1/0", ""}) EXPECT_THROW(parse_shard(bad), bpc::InputError) << bad;
  const int n = 3;
  for (int64_t i = 0; i < 20; ++i) {
    int owners = 0;
    for (int k = 0; k < n; ++k) owners += in_shard(i, Shard{k, n});
    EXPECT_EQ(owners, 1);
  }
  EXPECT_TRUE(in_shard(4, Shard{1, 3}));
}
