// Part tables, prompt -> part, ChangeIt3D referred parts, and agreement with the
// reference part columns of real l-ShapeTalk rows.
#include "blendedpc/segment/parts.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "blendedpc/core/error.hpp"
#include "blendedpc/io/csv.hpp"
#include "testing/errors.hpp"
#include "testing/testing.hpp"

using namespace bpc::segment;
using bpc::io::CsvTable;
using bpc::io::parse_csv;
using bpc::io::read_csv;
using bpc::testing::error_message;

namespace {

TEST(Parts, TablesFollowBlendedPcLabelOrder) {
  EXPECT_EQ(find_category("chair").parts, (std::vector<std::string>{"back", "seat", "leg", "arm"}));
  EXPECT_EQ(find_category("table").parts, (std::vector<std::string>{"top", "leg", "support"}));
  EXPECT_EQ(find_category("lamp").parts, (std::vector<std::string>{"base", "shade", "bulb", "tube"}));
  EXPECT_EQ(find_category("airplane").parts, (std::vector<std::string>{"body", "wing", "tail", "engine"}));
  EXPECT_EQ(find_category("cap").parts, (std::vector<std::string>{"brim", "crown"}));
  EXPECT_EQ(find_category("guitar").label_of("body"), 2);
  EXPECT_EQ(find_category("Chair").name, "chair");  // case-insensitive
  EXPECT_EQ(all_categories().size(), 12u);
}

TEST(Parts, UnknownCategoryAndSofaAreInputErrorsThatSaySo) {
  EXPECT_NE(error_message([] { find_category("car"); }).find("expected one of chair, table, lamp"), std::string::npos);
  EXPECT_FALSE(find_category("sofa").has_segmenter);
  auto msg = error_message([] { extract_part("sofa", "thicker legs"); });
  EXPECT_NE(msg.find("no part segmenter"), std::string::npos) << msg;
}

TEST(Parts, SingularisesPluralsAndIrregulars) {
  EXPECT_EQ(singular_candidates("legs"), (std::vector<std::string>{"legs", "leg"}));
  auto feet = singular_candidates("feet");
  EXPECT_NE(std::find(feet.begin(), feet.end(), "foot"), feet.end());
  auto bodies = singular_candidates("bodies");
  EXPECT_NE(std::find(bodies.begin(), bodies.end(), "body"), bodies.end());
  auto boxes = singular_candidates("boxes");
  EXPECT_NE(std::find(boxes.begin(), boxes.end(), "box"), boxes.end());
  EXPECT_EQ(singular_candidates("glass"), (std::vector<std::string>{"glass"}));
  EXPECT_EQ(part_for_word(find_category("lamp"), "tubes"), "tube");   // -es: tube, not tub
  EXPECT_EQ(part_for_word(find_category("chair"), "feet"), "leg");
  EXPECT_EQ(part_for_word(find_category("chair"), "armrests"), "arm");
}

TEST(Parts, PromptWordsLowercaseAndSplitOnNonLetters) {
  EXPECT_EQ(prompt_words("Thinner LEGS, round-er back's"),
            (std::vector<std::string>{"thinner", "legs", "round", "er", "back", "s"}));
}

TEST(Parts, SynonymsMapToTheCategoryParts) {
  EXPECT_EQ(extract_part("chair", "thinner legs").part, "leg");
  EXPECT_EQ(extract_part("chair", "taller backrest").part, "back");
  EXPECT_EQ(extract_part("chair", "wider handles").part, "arm");
  EXPECT_EQ(extract_part("chair", "thicker apron").part, "seat");
  EXPECT_EQ(extract_part("chair", "round feet").part, "leg");
  EXPECT_EQ(extract_part("table", "a glass surface").part, "top");
  EXPECT_EQ(extract_part("table", "a thicker skirt").part, "top");
  EXPECT_EQ(extract_part("lamp", "a longer neck").part, "tube");
  EXPECT_EQ(extract_part("lamp", "dome shaped top").part, "shade");
  EXPECT_EQ(extract_part("lamp", "it is a pendant light").part, "bulb");
  EXPECT_EQ(extract_part("airplane", "swept wings").part, "wing");
  EXPECT_EQ(extract_part("guitar", "a longer fretboard").part, "neck");
  EXPECT_EQ(extract_part("chair", "thinner legs").label, 2);
}

TEST(Parts, SeveralPartsChooseTheFirstMentionedAndReportAll) {
  auto c = extract_part("table", "the legs meet the table top at the corners");
  EXPECT_EQ(c.part, "leg");
  EXPECT_EQ(c.word, "legs");
  EXPECT_EQ(c.mentioned, (std::vector<std::string>{"leg", "top"}));
  auto d = extract_part("chair", "the back is tall -er and the seat is thick -er, legs too");
  EXPECT_EQ(d.part, "back");
  EXPECT_EQ(d.mentioned, (std::vector<std::string>{"back", "seat", "leg"}));
}

TEST(Parts, TableOutlineWordsNameTheTopOnlyWhenNoPartIsNamed) {
  EXPECT_EQ(extract_part("table", "the target table is square").part, "top");
  auto c = extract_part("table", "the target does not have a square support under the table");
  EXPECT_EQ(c.part, "support");
  EXPECT_EQ(c.mentioned, (std::vector<std::string>{"support"}));
  EXPECT_THROW(extract_part("chair", "the chair is square"), bpc::InputError);
}

TEST(Parts, NoPartNamedListsThePartsAndSuggestsPartFlag) {
  auto msg = error_message([] { extract_part("chair", "it looks uncomfortable"); });
  EXPECT_NE(msg.find("back, seat, leg, arm"), std::string::npos) << msg;
  EXPECT_NE(msg.find("--part"), std::string::npos) << msg;
}

TEST(Parts, ExplicitPartAlwaysWinsAndIsChecked) {
  auto c = resolve_part("chair", "thinner legs", "back");
  EXPECT_EQ(c.part, "back");
  EXPECT_TRUE(c.explicit_part);
  EXPECT_EQ(resolve_part("chair", "", "legs").part, "leg");  // a synonym/plural of a part is accepted
  EXPECT_EQ(resolve_part("chair", "thinner legs", "").part, "leg");
  auto msg = error_message([] { resolve_part("chair", "thinner legs", "shade"); });
  EXPECT_NE(msg.find("not a part of a chair"), std::string::npos) << msg;
  EXPECT_NE(msg.find("back, seat, leg, arm"), std::string::npos) << msg;
}

TEST(Parts, ChangeIt3dRuleIsExactCaseSensitiveWhitespaceSplit) {
  // changeit3d shape_net_parts.py: the chair leg list lacks "legs"; exact match only.
  EXPECT_TRUE(changeit3d_referred_parts("chair", "the target has thin -er legs").empty());
  EXPECT_EQ(changeit3d_referred_parts("chair", "the leg is short -er"), (std::vector<int>{2}));
  EXPECT_TRUE(changeit3d_referred_parts("chair", "the Leg is short -er").empty());
  EXPECT_TRUE(changeit3d_referred_parts("chair", "the leg, is short").empty());  // "leg," is one token
  EXPECT_EQ(changeit3d_referred_parts("chair", "the wheels are big -er"), (std::vector<int>{2}));
  EXPECT_EQ(changeit3d_referred_parts("chair", "the back , seat\tand leg"), (std::vector<int>{0, 1, 2}));
  EXPECT_EQ(changeit3d_referred_parts("table", "the legs are thin"), (std::vector<int>{1}));
  EXPECT_EQ(changeit3d_referred_parts("lamp", "the pole is thin"), (std::vector<int>{3}));  // body
  EXPECT_EQ(changeit3d_referred_parts("bag", "a longer handle"), (std::vector<int>{0}));
  EXPECT_TRUE(changeit3d_referred_parts("mug", "a longer handle").empty());  // no keyword map
  EXPECT_EQ(changeit3d_part_names("table"), (std::vector<std::string>{"top", "leg", ""}));
}

// --- real ShapeTalk rows -------------------------------------------------------

// bb0d7d2 shapetalk.py: the first of part_keywords, part_llama3 that is not
// unknown/nan/empty; only values that are parts of the category count (the v0
// chair file's part_llama3 holds sentences). "" = no part.
std::string reference_part(const CsvTable& t, size_t r, const Category& cat) {
  for (const char* col : {"part_keywords", "part_llama3"}) {
    if (!t.has_column(col)) continue;
    const std::string v = t.at(r, col);
    if (v.empty() || v == "unknown" || v == "nan") continue;
    if (cat.label_of(v) >= 0) return v;
  }
  return "";
}

TEST(PartsRealData, AgreementWithShapeTalkReferenceColumns) {
  const auto dir = bpc::testing::realdata_dir() / "shapetalk_restricted" / "csv";
  BPC_REQUIRE_DIR(dir);
  int rows = 0, agree = 0, agree_kw = 0;
  for (auto& entry : std::filesystem::directory_iterator(dir)) {
    const std::string name = entry.path().filename().string();
    if (name.rfind("blendedpc_v0_", 0) != 0 || entry.path().extension() != ".csv") continue;
    CsvTable t = read_csv(entry.path());
    for (size_t r = 0; r < t.rows.size(); ++r) {
      const Category& cat = find_category(t.at(r, "source_object_class"));
      const std::string utt = t.at(r, "utterance_spelled");
      std::string got;
      try {
        got = extract_part(cat.name, utt).part;
      } catch (const bpc::InputError&) {
        got = "";
      }
      const std::string ref = reference_part(t, r, cat);
      std::string kw = t.at(r, "part_keywords");
      if (kw == "unknown") kw = "";
      ++rows;
      agree += got == ref;
      agree_kw += got == kw;
      if (got != ref)
        std::printf("[ differ] %-6s \"%s\": ours %s, reference %s (part_keywords %s)\n", cat.name.c_str(), utt.c_str(),
                    got.empty() ? "none" : got.c_str(), ref.empty() ? "none" : ref.c_str(),
                    kw.empty() ? "unknown" : kw.c_str());
    }
  }
  ASSERT_GT(rows, 0);
  const double rate = double(agree) / rows, rate_kw = double(agree_kw) / rows;
  std::printf("[ agree ] prompt -> part: %d / %d rows = %.1f %% (vs part_keywords alone: %d / %d = %.1f %%)\n", agree,
              rows, 100 * rate, agree_kw, rows, 100 * rate_kw);
  // Floor from the measured value (48/52 = 92.3 % on the shipped rows), so a
  // regression in the synonym maps or the choice rule shows.
  EXPECT_GE(rate, 0.92);
}

// --- CSV reader -------------------------------------------------------------------

TEST(Csv, QuotedFieldsWithCommasDoubledQuotesAndLineBreaks) {
  auto t = parse_csv("a,b,c\r\n1,\"x, y\",\"say \"\"hi\"\"\"\n2,\"two\nlines\",\n\n");
  ASSERT_EQ(t.header, (std::vector<std::string>{"a", "b", "c"}));
  ASSERT_EQ(t.rows.size(), 2u);
  EXPECT_EQ(t.rows[0], (std::vector<std::string>{"1", "x, y", "say \"hi\""}));
  EXPECT_EQ(t.rows[1], (std::vector<std::string>{"2", "two\nlines", ""}));
  EXPECT_EQ(t.at(1, "b"), "two\nlines");
}

TEST(Csv, PythonListFieldWithNestedQuotesAsInShapeTalk) {
  auto t = parse_csv("tokens,n\n\"['the', 'target', \"\"'s\"\", 'legs']\",4");
  EXPECT_EQ(t.at(0, "tokens"), "['the', 'target', \"'s\", 'legs']");
}

TEST(Csv, WrongFieldCountUnterminatedQuoteAndMissingColumnAreInputErrors) {
  auto m1 = error_message([] { parse_csv("a,b\n1,2,3\n", "f.csv"); });
  EXPECT_NE(m1.find("f.csv: line 2: 3 fields, expected 2"), std::string::npos) << m1;
  auto m2 = error_message([] { parse_csv("a,b\n1,\"2\n", "f.csv"); });
  EXPECT_NE(m2.find("unterminated"), std::string::npos) << m2;
  auto t = parse_csv("a,b\n1,2\n", "f.csv");
  auto m3 = error_message([&] { t.column("c"); });
  EXPECT_NE(m3.find("no column 'c'"), std::string::npos) << m3;
}

TEST(Csv, ReadsTheRealShapeTalkFilesByHeaderName) {
  const auto dir = bpc::testing::realdata_dir() / "shapetalk_restricted" / "csv";
  BPC_REQUIRE_DIR(dir);
  auto chair = read_csv(dir / "blendedpc_v0_chair_test_head20.csv");
  EXPECT_EQ(chair.header.size(), 30u);
  EXPECT_EQ(chair.rows.size(), 20u);  // the realdata README: 20 rows
  EXPECT_EQ(chair.at(0, "utterance_spelled"), "the target chair has short -er legs");
  auto mac = read_csv(dir / "kcmacauley_shapetalk_preprocessed_filtered_for_shape_removal.csv");
  EXPECT_EQ(mac.header.size(), 25u);
  EXPECT_EQ(mac.rows.size(), 140u);
}

}  // namespace
