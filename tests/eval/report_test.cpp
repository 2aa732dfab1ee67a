// The Table-1 layout of the report (report.hpp) on hand-made rows: which rows
// enter which block, both l-GD forms with their row counts, the protocol of
// every column, skips and failures per reason, the JSON and the plot.
#include <gtest/gtest.h>

#include <sstream>

#include "blendedpc/eval/report.hpp"
#include "blendedpc/eval/row_metrics.hpp"

using namespace bpc::eval;

namespace {

Json row(const std::string& id, int64_t index, const std::string& cls, bool local, Json metrics) {
  Json j;
  j["row_id"] = id;
  j["index"] = index;
  j["class"] = cls;
  j["l_shapetalk"] = local;
  j["status"] = "ok";
  j["metrics"] = std::move(metrics);
  return j;
}

std::vector<std::string> split(const std::string& line) {
  std::vector<std::string> v;
  std::stringstream ss(line);
  for (std::string c; std::getline(ss, c, ',');) v.push_back(c);
  if (!line.empty() && line.back() == ',') v.push_back("");
  return v;
}

// column name -> value of the table1.csv line starting with `cls,`.
std::map<std::string, std::string> table1_line(const std::string& csv, const std::string& cls) {
  std::stringstream in(csv);
  std::string header, line;
  std::getline(in, header);
  const auto names = split(header);
  while (std::getline(in, line))
    if (line.rfind(cls + ",", 0) == 0) {
      auto cells = split(line);
      std::map<std::string, std::string> m;
      for (size_t i = 0; i < names.size() && i < cells.size(); ++i) m[names[i]] = cells[i];
      return m;
    }
  return {};
}

std::vector<Json> rows() {
  // chair: a (local) gd 1, lgd 0.5, lgd_changeit3d 0.25, clip_sim 0.3;
  //        b (local) gd 3, lgd 1.5, lgd_changeit3d ignored;
  //        c (not local) gd 8, lgd 2.5, lgd_changeit3d 0.75.
  // table: d (local) gd 2, no lgd.
  // e: a failed lamp row (input).
  std::vector<Json> r = {
      row("a", 0, "chair", true, {{"gd", 1.0}, {"lgd", 0.5}, {"lgd_changeit3d", 0.25}, {"clip_sim", 0.3}}),
      row("b", 1, "chair", true, {{"gd", 3.0}, {"lgd", 1.5}}),
      row("c", 2, "chair", false, {{"gd", 8.0}, {"lgd", 2.5}, {"lgd_changeit3d", 0.75}, {"clip_sim", 0.9}}),
      row("d", 3, "table", true, {{"gd", 2.0}})};
  r[1]["skipped"] = {{"lgd_changeit3d", "ChangeIt3D ignores the row: its keyword rule finds no part in the sentence"}};
  r[3]["skipped"] = {{"lgd", "no edited part"}};
  Json e;
  e["row_id"] = "e";
  e["index"] = 4;
  e["class"] = "lamp";
  e["l_shapetalk"] = true;
  e["status"] = "failed";
  e["stage"] = "input";
  e["error"] = "/x/lamp/a.npz: point cloud not found";
  r.push_back(e);
  return r;
}

}  // namespace

TEST(Table1, BlocksPerSetWithBothLgdFormsAndRowCounts) {
  const Report rep = make_report(rows());
  const auto chair = table1_line(rep.table1_csv, "chair");
  ASSERT_FALSE(chair.empty()) << rep.table1_csv;
  EXPECT_EQ(chair.at("l_shapetalk_rows"), "2");
  EXPECT_EQ(chair.at("l_shapetalk_gd"), "2");               // (1 + 3) / 2
  EXPECT_EQ(chair.at("l_shapetalk_lgd"), "1");              // (0.5 + 1.5) / 2
  EXPECT_EQ(chair.at("l_shapetalk_lgd_changeit3d"), "0.25");  // b is ignored by ChangeIt3D's rules
  EXPECT_EQ(chair.at("clip_sim"), "0.3");                   // CLIP over the l-ShapeTalk rows
  EXPECT_EQ(chair.at("shapetalk_rows"), "3");
  EXPECT_EQ(chair.at("shapetalk_gd"), "4");                 // (1 + 3 + 8) / 3
  EXPECT_EQ(chair.at("shapetalk_lgd_changeit3d"), "0.5");   // (0.25 + 0.75) / 2
  const auto overall = table1_line(rep.table1_csv, "overall");
  EXPECT_EQ(overall.at("l_shapetalk_rows"), "3");
  EXPECT_EQ(overall.at("l_shapetalk_gd"), "2");             // (1 + 3 + 2) / 3
  EXPECT_EQ(overall.at("shapetalk_rows"), "4");
  EXPECT_EQ(overall.at("shapetalk_gd"), "3.5");
  EXPECT_EQ(table1_line(rep.table1_csv, "table").at("l_shapetalk_lgd"), "");
  // The failed lamp row: in no block's ok count, listed per reason without its file name.
  EXPECT_EQ(table1_line(rep.table1_csv, "lamp").at("shapetalk_rows"), "0");
  EXPECT_NE(rep.markdown.find("- 1 rows, input: <file>: point cloud not found"), std::string::npos) << rep.markdown;
  // The supplementary comparison: ours and ChangeIt3D's with the rows each counted.
  EXPECT_NE(rep.markdown.find("| l-ShapeTalk | chair | 2 | 1.000 | 2 | 0.250 | 1 |"), std::string::npos) << rep.markdown;
  EXPECT_NE(rep.markdown.find("l-GD (ChangeIt3D) (1 rows): ChangeIt3D ignores the row"), std::string::npos) << rep.markdown;
}

TEST(Table1, EveryColumnsProtocolIsInTheReport) {
  const Report rep = make_report(rows());
  for (const auto& m : metric_names()) {
    EXPECT_NE(rep.markdown.find("- " + metric_heading(m) + ": " + metric_protocol(m)), std::string::npos) << m;
    EXPECT_EQ(rep.json["protocol"][m], metric_protocol(m)) << m;
  }
  EXPECT_NE(rep.markdown.find("not the paper's"), std::string::npos);
}

TEST(Table1, JsonHoldsEveryLineAndTheSkips) {
  const Report rep = make_report(rows());
  EXPECT_EQ(rep.json["rows"], 5);
  EXPECT_EQ(rep.json["failed"], 1);
  bool seen = false;
  for (auto& l : rep.json["lines"])
    if (l["set"] == "ShapeTalk" && l["class"] == "chair") {
      seen = true;
      EXPECT_EQ(l["metrics"]["gd"]["mean"], 4.0);
      EXPECT_EQ(l["metrics"]["gd"]["rows"], 3);
      EXPECT_EQ(l["metrics"]["lgd_changeit3d"]["rows"], 2);
    }
  EXPECT_TRUE(seen) << rep.json.dump(2);
  EXPECT_EQ(rep.json["skipped"]["lgd"]["no edited part"], 1);
}

TEST(Table1, PlotHasOnePanelPerClassAndColouredDots) {
  const Report rep = make_report(rows());
  // chair, lamp, table: three panels of 3 lanes (22 px) + 2 x 10 px padding, plus 10 px.
  EXPECT_EQ(rep.plot.width, 640);
  EXPECT_EQ(rep.plot.height, 3 * (3 * 22 + 20) + 10);
  // The largest value (chair GD 8) is the right end of the axis: a GD-blue dot at x = 630 in
  // the first panel's first lane (y = 10 + 10 + 11).
  const uint8_t* p = rep.plot.pixel(630, 31);
  EXPECT_EQ(int(p[0]), 31);
  EXPECT_EQ(int(p[1]), 119);
  EXPECT_EQ(int(p[2]), 180);
}
