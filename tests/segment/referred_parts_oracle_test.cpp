// Oracle test: ChangeIt3D's referred-parts rule (l-GD step 2) against the rows
// recorded by the real ChangeIt3D code in fixtures/metrics (values.lgd).
#include <gtest/gtest.h>

#include <fstream>
#include <nlohmann/json.hpp>

#include "blendedpc/segment/parts.hpp"
#include "testing/testing.hpp"

namespace {

TEST(ReferredPartsOracle, ChangeIt3dRuleMatchesEveryRecordedSentence) {
  const auto dir = bpc::testing::fixtures_dir() / "metrics";
  BPC_REQUIRE_DIR(dir);
  std::ifstream f(dir / "fixture.json");
  auto j = nlohmann::json::parse(f);
  const auto& lgd = j.at("values").at("lgd");
  const std::string cls = lgd.at("shape_class").get<std::string>();
  const auto& sentences = lgd.at("sentences");
  const auto& ref_idx = lgd.at("referred_part_idx");
  ASSERT_EQ(sentences.size(), ref_idx.size());
  ASSERT_FALSE(sentences.empty());
  for (size_t r = 0; r < sentences.size(); ++r) {
    const std::string s = sentences[r].get<std::string>();
    auto got = bpc::segment::changeit3d_referred_parts(cls, s);
    auto ref = ref_idx[r].get<std::vector<int>>();
    std::sort(ref.begin(), ref.end());
    EXPECT_EQ(got, ref) << "row " << r << ": \"" << s << "\"";
    if (lgd.contains("referred_parts")) {  // names, in ChangeIt3D's table
      auto names = lgd["referred_parts"][r].get<std::vector<std::string>>();
      std::vector<std::string> got_names;
      for (int i : got) got_names.push_back(bpc::segment::changeit3d_part_names(cls).at(i));
      std::sort(names.begin(), names.end());
      std::sort(got_names.begin(), got_names.end());
      EXPECT_EQ(got_names, names) << "row " << r;
    }
  }
  std::printf("[ rows ] %zu %s sentences checked\n", sentences.size(), cls.c_str());
}

}  // namespace
