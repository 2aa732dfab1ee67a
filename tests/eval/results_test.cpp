// results.jsonl durability and merging, and the report's arithmetic
// (eval/results.hpp, eval/report.hpp), on hand-made rows.
#include <fstream>

#include "blendedpc/core/error.hpp"
#include "blendedpc/core/fileutil.hpp"
#include "blendedpc/eval/report.hpp"
#include "blendedpc/eval/results.hpp"
#include "testing/errors.hpp"
#include "testing/testing.hpp"

namespace fs = std::filesystem;
using namespace bpc::eval;

namespace {
Json row(const std::string& id, int64_t index, const std::string& cls, bool local, double gd, const std::string& status = "ok") {
  Json j;
  j["row_id"] = id;
  j["index"] = index;
  j["class"] = cls;
  j["l_shapetalk"] = local;
  j["status"] = status;
  if (status == "ok") j["metrics"] = {{"gd", gd}};
  else j["error"] = "boom";
  return j;
}

std::string report_line(const std::string& csv, const std::string& prefix) {
  size_t p = csv.find("\n" + prefix);
  if (p == std::string::npos) return "";
  size_t e = csv.find('\n', p + 1);
  return csv.substr(p + 1, e - p - 1);
}
}  // namespace

TEST(ResultsLog, AppendsLinesThatAReopenedLogSees) {
  bpc::testing::ScratchDir d("eval-log");
  {
    ResultsLog log(d.path());
    EXPECT_TRUE(log.existing().empty());
    log.append(row("a", 0, "chair", true, 1.0));
    log.append(row("b", 1, "chair", true, 2.0));
  }
  ResultsLog log(d.path());
  ASSERT_EQ(log.existing().size(), 2u);
  EXPECT_EQ(log.existing()[1]["row_id"], "b");
}

TEST(ResultsLog, CutsATornLastLineAndAppendsAfterIt) {
  bpc::testing::ScratchDir d("eval-torn");
  {
    ResultsLog log(d.path());
    log.append(row("a", 0, "chair", true, 1.0));
  }
  { std::ofstream(d / "results.jsonl", std::ios::app) << "{\"row_id\":\"b\",\"ind"; }  // killed mid-write
  EXPECT_EQ(read_results(d.path()).size(), 1u);
  {
    ResultsLog log(d.path());
    EXPECT_EQ(log.existing().size(), 1u);
    log.append(row("c", 2, "chair", true, 3.0));
  }
  auto rows = read_results(d.path());
  ASSERT_EQ(rows.size(), 2u);
  EXPECT_EQ(rows[1]["row_id"], "c");
}

TEST(ResultsLog, ASecondWriterOnTheSameFolderIsRefused) {
  bpc::testing::ScratchDir d("eval-lock");
  ResultsLog first(d.path());
  EXPECT_THROW(ResultsLog second(d.path()), bpc::InputError);
}

TEST(ResultsLog, MalformedMiddleLineIsAnInputError) {
  bpc::testing::ScratchDir d("eval-bad");
  std::ofstream(d / "results.jsonl") << "{\"row_id\":\"a\"}\nnot json\n{\"row_id\":\"b\"}\n";
  EXPECT_THROW(read_results(d.path()), bpc::InputError);
}

TEST(MergeResults, UnionByRowIdSortedByIndexOkSupersedesFailed) {
  bpc::testing::ScratchDir d("eval-merge");
  {
    ResultsLog a(d / "s0");
    a.append(row("r2", 2, "chair", true, 2.0));
    a.append(row("r0", 0, "chair", true, 1.0, "failed"));
  }
  {
    ResultsLog b(d / "s1");
    b.append(row("r1", 1, "table", false, 5.0));
    b.append(row("r2", 2, "chair", true, 2.0));  // identical duplicate
    b.append(row("r0", 0, "chair", true, 1.0));  // retried: ok wins
  }
  auto rows = merge_results({d / "s0", d / "s1"});
  ASSERT_EQ(rows.size(), 3u);
  EXPECT_EQ(rows[0]["row_id"], "r0");
  EXPECT_EQ(rows[0]["status"], "ok");
  EXPECT_EQ(rows[1]["row_id"], "r1");
  EXPECT_EQ(rows[2]["row_id"], "r2");
}

TEST(MergeResults, ConflictingDuplicatesAreAnInputErrorNamingTheRow) {
  bpc::testing::ScratchDir d("eval-conflict");
  { ResultsLog(d / "s0").append(row("r0", 0, "chair", true, 1.0)); }
  { ResultsLog(d / "s1").append(row("r0", 0, "chair", true, 1.5)); }
  {
    const std::string msg = bpc::testing::error_message([&] { merge_results({d / "s0", d / "s1"}); });
    EXPECT_NE(msg.find("r0"), std::string::npos) << msg;
  }
}

TEST(Report, MeansPerClassAndOverallForBothSets) {
  // chair: gd 1, 2 (local), 4 (not local); table: 10 (local); one failed chair.
  std::vector<Json> rows = {row("a", 0, "chair", true, 1.0), row("b", 1, "chair", true, 2.0),
                            row("c", 2, "chair", false, 4.0), row("d", 3, "table", true, 10.0),
                            row("e", 4, "chair", true, 0.0, "failed")};
  rows[0]["skipped"] = {{"cd", "no shape classifier"}};
  Report r = make_report(rows);
  // set,class,rows,ok,failed, then (metric, n) pairs: clip_sim clip_dir gd ...
  EXPECT_EQ(report_line(r.csv, "ShapeTalk,chair,").rfind("ShapeTalk,chair,4,3,1,,0,,0,2.333333333,3", 0), 0u)
      << report_line(r.csv, "ShapeTalk,chair,");
  EXPECT_EQ(report_line(r.csv, "ShapeTalk,overall,").rfind("ShapeTalk,overall,5,4,1,,0,,0,4.25,4", 0), 0u)
      << report_line(r.csv, "ShapeTalk,overall,");
  EXPECT_EQ(report_line(r.csv, "l-ShapeTalk,chair,").rfind("l-ShapeTalk,chair,3,2,1,,0,,0,1.5,2", 0), 0u)
      << report_line(r.csv, "l-ShapeTalk,chair,");
  EXPECT_EQ(report_line(r.csv, "l-ShapeTalk,overall,").rfind("l-ShapeTalk,overall,4,3,1,,0,,0,4.333333333,3", 0), 0u)
      << report_line(r.csv, "l-ShapeTalk,overall,");
  EXPECT_NE(r.markdown.find("| ShapeTalk | overall | 5 | 4 | 1 | - | - | 4.250 |"), std::string::npos) << r.markdown;
  EXPECT_NE(r.markdown.find("CD (1 rows): no shape classifier"), std::string::npos) << r.markdown;
  EXPECT_NE(r.failures_csv.find("e,chair,,,boom"), std::string::npos) << r.failures_csv;
}

TEST(Report, FpdFromStoredFeaturesPerClass) {
  // Two rows per class with 2-d features: FPD of identical sets is 0; a shift
  // of the edited set by (1, 0) adds |mu1 - mu2|^2 = 1 with equal covariances.
  std::vector<Json> rows;
  std::vector<std::vector<float>> src = {{0, 0}, {1, 2}};
  for (int i = 0; i < 2; ++i) {
    Json a = row("c" + std::to_string(i), i, "chair", true, 1.0);
    a["fpd_features"] = {{"source", src[size_t(i)]}, {"edited", src[size_t(i)]}};
    rows.push_back(a);
    Json b = row("t" + std::to_string(i), 2 + i, "table", true, 1.0);
    b["fpd_features"] = {{"source", src[size_t(i)]}, {"edited", {src[size_t(i)][0] + 1, src[size_t(i)][1]}}};
    rows.push_back(b);
  }
  Report r = make_report(rows);
  // fpd is the 4th metric: columns 5..: clip_sim,n,clip_dir,n,gd,n,cd,n,fpd,n
  auto field = [](const std::string& line, int k) {
    size_t p = 0;
    for (int i = 0; i < k; ++i) p = line.find(',', p) + 1;
    return line.substr(p, line.find(',', p) - p);
  };
  EXPECT_NEAR(std::stod(field(report_line(r.csv, "ShapeTalk,chair,"), 13)), 0.0, 1e-6);
  EXPECT_NEAR(std::stod(field(report_line(r.csv, "ShapeTalk,table,"), 13)), 1.0, 1e-6);
  EXPECT_NEAR(std::stod(field(report_line(r.csv, "ShapeTalk,overall,"), 13)), 0.5, 1e-6);
}
