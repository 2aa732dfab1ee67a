// Descriptive prompts for CLIP-sim / CLIP-dir: the rule-based rewrite of
// ShapeTalk's comparative utterances, and the choice of `utterance_llama3`.
#include <gtest/gtest.h>

#include <set>

#include "blendedpc/metrics/clip_score.hpp"
#include "blendedpc/io/csv.hpp"
#include "testing/testing.hpp"

using bpc::metrics::descriptive_prompt;
using bpc::metrics::descriptive_prompt_for_row;
using bpc::metrics::general_prompt;

TEST(GeneralPrompt, IsArticleAndClass) {
  EXPECT_EQ(general_prompt("chair"), "a chair");
  EXPECT_EQ(general_prompt("airplane"), "an airplane");
  EXPECT_EQ(general_prompt("Lamp"), "a lamp");
}

TEST(DescriptivePrompt, ComparativeBecomesBaseAdjective) {
  EXPECT_EQ(descriptive_prompt("it has shorter legs", "chair"), "a chair with short legs");
  EXPECT_EQ(descriptive_prompt("The target chair has shorter legs.", "chair"), "a chair with short legs");
  // ShapeTalk's spelled form splits the suffix off.
  EXPECT_EQ(descriptive_prompt("the target has short -er legs", "chair"), "a chair with short legs");
  EXPECT_EQ(descriptive_prompt("it has more rounded legs", "chair"), "a chair with rounded legs");
  // Intensifiers before a comparative go; words that merely end in -er stay.
  EXPECT_EQ(descriptive_prompt("the target 's head is far small -er", "lamp"), "a lamp with a small head");
  EXPECT_EQ(descriptive_prompt("it has a rounded corner", "table"), "a table with a rounded corner");
  EXPECT_EQ(descriptive_prompt("the legs are much thicker than the source", "chair"), "a chair with thick legs");
}

TEST(DescriptivePrompt, PartSubjectWithAdjectiveGoesBeforeThePart) {
  EXPECT_EQ(descriptive_prompt("the legs are thick -er", "chair"), "a chair with thick legs");
  EXPECT_EQ(descriptive_prompt("shade is rounded", "lamp"), "a lamp with a rounded shade");
  EXPECT_EQ(descriptive_prompt("the shade is wide -er", "lamp"), "a lamp with a wide shade");
  EXPECT_EQ(descriptive_prompt("the back rest is long -er and high -er", "chair"),
            "a chair with a long and high back rest");
  EXPECT_EQ(descriptive_prompt("legs of the target is thick -er", "table"), "a table with thick legs");
  EXPECT_EQ(descriptive_prompt("its arm is wide -er", "chair"), "a chair with a wide arm");
}

TEST(DescriptivePrompt, PartSubjectWithVerbPhraseBecomesRelativeClause) {
  EXPECT_EQ(descriptive_prompt("the back is flat not curved", "chair"), "a chair with a back that is flat not curved");
  EXPECT_EQ(descriptive_prompt("the legs do not curve at the bottom", "chair"),
            "a chair with legs that do not curve at the bottom");
  EXPECT_EQ(descriptive_prompt("the target 's legs are bend at an angle", "chair"),
            "a chair with legs that are bend at an angle");
  EXPECT_EQ(descriptive_prompt("the backrest comes to a point", "chair"), "a chair with a backrest that comes to a point");
  EXPECT_EQ(descriptive_prompt("the legs meet the table top at the corners", "table"),
            "a table with legs that meet the table top at the corners");
  EXPECT_EQ(descriptive_prompt("the target back is not as wide", "chair"), "a chair with a back that is not as wide");
}

TEST(DescriptivePrompt, ObjectSubjectPredicates) {
  EXPECT_EQ(descriptive_prompt("target chair is long -er and slim -er", "chair"), "a chair that is long and slim");
  EXPECT_EQ(descriptive_prompt("the target table is square", "table"), "a table that is square");
  EXPECT_EQ(descriptive_prompt("it is a pendant light", "lamp"), "a lamp that is a pendant light");
  EXPECT_EQ(descriptive_prompt("it's taller", "lamp"), "a lamp that is tall");
  EXPECT_EQ(descriptive_prompt("the chair has no arms", "chair"), "a chair with no arms");
  EXPECT_EQ(descriptive_prompt("it does not have arms", "chair"), "a chair without arms");
  EXPECT_EQ(descriptive_prompt("it doesn't have drawers", "table"), "a table without drawers");
  EXPECT_EQ(descriptive_prompt("this chair does not have legs", "chair"), "a chair without legs");
  EXPECT_EQ(descriptive_prompt("it looks uncomfortable", "chair"), "a chair that looks uncomfortable");
  EXPECT_EQ(descriptive_prompt("it leans back", "chair"), "a chair that leans back");
}

TEST(DescriptivePrompt, ThereIsAndFallbacks) {
  EXPECT_EQ(descriptive_prompt("there are no armrests", "chair"), "a chair with no armrests");
  EXPECT_EQ(descriptive_prompt("there is a large gap underneath the seat", "chair"),
            "a chair with a large gap underneath the seat");
  EXPECT_EQ(descriptive_prompt("open legs instead of solid ones", "table"), "a table with open legs instead of solid ones");
  EXPECT_EQ(descriptive_prompt("has no armrests", "chair"), "a chair with no armrests");
  EXPECT_EQ(descriptive_prompt("", "chair"), "a chair");
  EXPECT_EQ(descriptive_prompt("  .  ", "chair"), "a chair");
}

TEST(DescriptivePrompt, IsDeterministic) {
  const std::string u = "the seat is thin -er and the back is tall -er";
  EXPECT_EQ(descriptive_prompt(u, "chair"), descriptive_prompt(u, "chair"));
}

TEST(DescriptivePromptForRow, PrefersLlamaRewriteWhenPresent) {
  EXPECT_EQ(descriptive_prompt_for_row("a chair with short legs", "the legs are short -er", "chair"),
            "a chair with short legs");
  EXPECT_EQ(descriptive_prompt_for_row("", "the legs are short -er", "chair"), "a chair with short legs");
  EXPECT_EQ(descriptive_prompt_for_row("nan", "the legs are short -er", "chair"), "a chair with short legs");
  EXPECT_EQ(descriptive_prompt_for_row("  a lamp with a tall shade ", "x", "lamp"), "a lamp with a tall shade");
}

// Every real l-ShapeTalk row: the rewrite is a description of the target
// ("a <class> ..."), with no comparative left; and where BlendedPC's own
// LLaMA rewrite exists the row uses it.
TEST(DescriptivePrompt, RealShapeTalkRowsGiveTargetDescriptions) {
  const auto dir = bpc::testing::realdata_dir() / "shapetalk_restricted" / "csv";
  BPC_REQUIRE_DIR(dir);
  int rows = 0, exact = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir)) {
    if (e.path().extension() != ".csv") continue;
    auto t = bpc::io::read_csv(e.path());
    if (!t.has_column("utterance_spelled") || !t.has_column("source_object_class")) continue;
    for (size_t r = 0; r < t.rows.size(); ++r) {
      const std::string& cls = t.at(r, "source_object_class");
      const std::string p = descriptive_prompt(t.at(r, "utterance_spelled"), cls);
      ++rows;
      EXPECT_EQ(p.rfind(general_prompt(cls), 0), 0u) << p;
      EXPECT_EQ(p.find("-er"), std::string::npos) << p;
      EXPECT_EQ(p.find("  "), std::string::npos) << p;
      if (t.has_column("utterance_llama3")) {
        const std::string& l = t.at(r, "utterance_llama3");
        exact += p == l;
        EXPECT_EQ(descriptive_prompt_for_row(l, t.at(r, "utterance_spelled"), cls), l);
      }
    }
  }
  std::printf("[ prompts ] %d real rows rewritten; %d identical to BlendedPC's LLaMA rewrite\n", rows, exact);
  EXPECT_GT(rows, 0);
}
