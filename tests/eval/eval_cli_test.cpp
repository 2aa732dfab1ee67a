// `blendedpc eval` end to end through the real CLI on tiny generated weights:
// the real ShapeTalk rows of ../shared/realdata/shapetalk_restricted/csv/ with
// the three ShapeTalk shapes of ../shared/fixtures/shapetalk/, a run killed
// with SIGKILL and resumed, and shards merged into the unsharded run's report.
//
// The fixtures hold three ShapeTalk clouds and none of them is a source_uid of
// the real rows, so the tests build a ShapeTalk folder (ShapeTalk's layout)
// in which the uids of chosen rows are symlinks to the fixture cloud of their
// class; every other row's shape is absent and must fail cleanly.
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>
#include <set>
#include <thread>

#include "blendedpc/core/fileutil.hpp"
#include "blendedpc/eval/results.hpp"
#include "blendedpc/eval/shapetalk.hpp"
#include "blendedpc/model/clip_vision.hpp"
#include "blendedpc/model/shape_classifier.hpp"
#include "blendedpc/render/png.hpp"
#include "blendedpc/synth/pointnet.hpp"
#include "blendedpc/synth/tiny_clip.hpp"
#include "testing/testing.hpp"

extern char** environ;

namespace fs = std::filesystem;
using bpc::testing::run_command;
using namespace bpc::eval;
using bpc::testing::shapetalk_csv_dir;

namespace {

std::string bin() { return bpc::testing::blendedpc_bin().string(); }
fs::path tiny_tool() { return bpc::testing::blendedpc_bin().parent_path().parent_path() / "make-tiny-weights/make-tiny-weights"; }
fs::path fixture_shapes() { return bpc::testing::fixtures_dir() / "shapetalk"; }
fs::path scratch_root() { return bpc::testing::blendedpc_bin().parent_path().parent_path().parent_path() / "test-scratch"; }

std::vector<fs::path> real_csvs() {
  return {shapetalk_csv_dir() / "blendedpc_v0_chair_test_head20.csv", shapetalk_csv_dir() / "blendedpc_v0_table_test_head16.csv",
          shapetalk_csv_dir() / "blendedpc_v0_lamp_test_head16.csv"};
}

// Tiny edit models (make-tiny-weights) plus a tiny ShapeTalk classifier and a
// tiny CLIP ViT-B/32 layout, so that every metric runs; generated once.
const fs::path& tiny_models() {
  static fs::path dir = [] {
    fs::path d = scratch_root() / "eval-tiny-models";
    std::string out;
    int rc = run_command(tiny_tool().string() + " --out " + d.string(), &out);
    if (rc != 0) throw std::runtime_error("make-tiny-weights failed: " + out);
    bpc::synth::tiny_pointnet_cls_weights(11).write(d / bpc::model::kShapeClassifierFile);
    bpc::model::ClipVisionConfig vc;
    vc.width = 32;
    vc.layers = 1;
    vc.heads = 2;
    vc.patch = 32;
    vc.grid = 7;
    vc.resolution = 224;
    vc.embed_dim = 16;
    bpc::synth::tiny_clip_vision_weights(vc, 12).write(d / "clip-vit-b32-vision.safetensors");
    std::string merges = bpc::synth::learn_bpe_merges(bpc::synth::default_prompt_corpus(), 128);
    bpc::synth::tiny_clip_text_weights(32, 1, 2, vc.embed_dim, merges, 13).write(d / "clip-vit-b32-text.safetensors");
    // ChangeIt3D's part predictors in its label orders (ShapeNetParts.n_parts: chair 4, table 3, lamp 4).
    for (auto [cls, k] : {std::pair<const char*, int>{"chair", 4}, {"table", 3}, {"lamp", 4}})
      bpc::synth::tiny_pointnet_seg_weights(k, 14, "").write(d / ("changeit3d-partseg-" + std::string(cls) + ".safetensors"));
    return d;
  }();
  return dir;
}

fs::path fixture_shape(const std::string& cls) {
  for (auto& e : fs::recursive_directory_iterator(fixture_shapes()))
    if (e.path().extension() == ".npz" && e.path().parent_path().parent_path().filename() == cls) return e.path();
  return {};
}

// A ShapeTalk folder where each given uid is the fixture cloud of its class.
void link_shapes(const fs::path& root, const std::vector<ShapeTalkRow>& rows) {
  for (auto& r : rows) {
    fs::path p = root / "point_clouds/scaled_to_align_rendering" / (r.source_uid + ".npz");
    if (fs::exists(p)) continue;
    fs::create_directories(p.parent_path());
    fs::create_symlink(fs::absolute(fixture_shape(r.source_class)), p);
  }
}

std::string eval_cmd(const std::vector<fs::path>& csvs, const fs::path& shapetalk, const fs::path& out,
                     const std::string& extra = "") {
  std::string c = bin() + " eval --quiet --threads 1 --steps 8 --t-r 3 --upsample-steps 4 --models " +
                  tiny_models().string() + " --shapetalk " + shapetalk.string() + " --out " + out.string();
  for (auto& f : csvs) c += " --csv " + f.string();
  return c + " " + extra;
}

std::vector<Json> lines(const fs::path& dir) { return fs::exists(dir / kResultsFile) ? read_results(dir) : std::vector<Json>{}; }

// eval's exit status: 0 when every row of the shard is ok, 1 when any failed
// (after recording every row), so a batch scheduler sees the failure.
int expected_rc(const fs::path& run) {
  std::map<std::string, std::string> last;
  for (auto& j : lines(run)) last[j["row_id"].get<std::string>()] = j["status"].get<std::string>();
  for (auto& [id, st] : last)
    if (st != "ok") return 1;
  return 0;
}

std::string report(const std::vector<fs::path>& dirs, const fs::path& out) {
  std::string cmd = bin() + " eval --report";
  for (auto& d : dirs) cmd += " " + d.string();
  cmd += " --out " + out.string();
  std::string o;
  int rc = run_command(cmd, &o);
  EXPECT_EQ(rc, 0) << o;
  return bpc::read_file_text(out / "report.csv");
}

std::vector<std::vector<std::string>> csv_cells(const std::string& text) {
  std::vector<std::vector<std::string>> t;
  std::stringstream in(text);
  for (std::string line; std::getline(in, line);) {
    t.emplace_back();
    std::stringstream ls(line);
    for (std::string c; std::getline(ls, c, ',');) t.back().push_back(c);
    if (!line.empty() && line.back() == ',') t.back().push_back("");
  }
  return t;
}

// Two report.csv texts: the same lines, labels and counts, and metric values
// within `rel`. Edits are bit-reproducible whatever process, row order or
// thread count runs them, so callers pass a bound that only allows for the
// printed rounding. The merge itself is exact (results_test.cpp).
void expect_reports_close(const std::string& got, const std::string& want, double rel) {
  auto a = csv_cells(got), b = csv_cells(want);
  ASSERT_EQ(a.size(), b.size()) << got << "\nvs\n" << want;
  double worst = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    ASSERT_EQ(a[i].size(), b[i].size()) << "line " << i;
    for (size_t k = 0; k < a[i].size(); ++k) {
      const std::string &x = a[i][k], &y = b[i][k];
      char* e1 = nullptr;
      char* e2 = nullptr;
      double dx = std::strtod(x.c_str(), &e1), dy = std::strtod(y.c_str(), &e2);
      const bool num = !x.empty() && !y.empty() && *e1 == 0 && *e2 == 0;
      const bool count = i == 0 || k < 5 || (b[0][k].size() > 2 && b[0][k].substr(b[0][k].size() - 2) == "_n");
      if (!num || count) {
        EXPECT_EQ(x, y) << "line " << i << " column " << b[0][k];
        continue;
      }
      double d = std::fabs(dx - dy) / std::max(std::fabs(dy), 1e-6);
      worst = std::max(worst, d);
      EXPECT_LE(d, rel) << "line " << i << " column " << b[0][k] << ": " << x << " vs " << y;
    }
  }
  std::printf("[ parity ] report values: max relative difference %.3e (bound %.1e)\n", worst, rel);
}

// The kill/resume and shard tests share one uninterrupted reference run: the
// first kRefRows real chair rows, every uid linked to the fixture chair.
constexpr int kRefRows = 6;
std::string ref_args() { return "--limit " + std::to_string(kRefRows); }
struct Reference {
  fs::path root, shapetalk, run, rep;
  std::vector<fs::path> csvs;
  std::string report_text;
  std::set<std::string> ids;
};
const Reference& reference() {
  static Reference r = [] {
    Reference x;
    x.root = scratch_root() / ("eval-ref-" + std::to_string(::getpid()));
    fs::remove_all(x.root);
    x.shapetalk = x.root / "shapetalk";
    x.csvs = {real_csvs()[0]};
    auto rows = select_rows(x.csvs, RowSelection{});
    link_shapes(x.shapetalk, rows);
    for (size_t i = 0; i < rows.size() && i < size_t(kRefRows); ++i) x.ids.insert(rows[i].row_id);
    x.run = x.root / "ref";
    std::string o;
    int rc = run_command(eval_cmd(x.csvs, x.shapetalk, x.run, ref_args()), &o);
    if (rc != expected_rc(x.run)) throw std::runtime_error("reference eval failed: " + o);
    x.report_text = report({x.run}, x.root / "ref-report");
    static fs::path cleanup = x.root;
    std::atexit([] {
      std::error_code ec;
      fs::remove_all(cleanup, ec);
    });
    return x;
  }();
  return r;
}

}  // namespace

TEST(EvalCli, RealRowsWithTheThreeFixtureShapesGiveAReportAndAbsentShapesFailCleanly) {
  BPC_REQUIRE_DIR(shapetalk_csv_dir());
  BPC_REQUIRE_DIR(fixture_shapes());
  bpc::testing::ScratchDir d("eval-real");
  auto rows = select_rows(real_csvs(), RowSelection{});
  ASSERT_EQ(rows.size(), 52u);
  // The first two rows of each file get their class's fixture shape.
  std::vector<ShapeTalkRow> linked;
  std::map<std::string, int> per_file;
  for (auto& r : rows)
    if (per_file[r.csv]++ < 2) linked.push_back(r);
  link_shapes(d / "shapetalk", linked);
  std::string out;
  auto t0 = std::chrono::steady_clock::now();
  int rc = run_command(eval_cmd(real_csvs(), d / "shapetalk", d / "run", "--keep-outputs"), &out);
  double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  ASSERT_EQ(rc, 1) << out;  // the rows whose shapes are absent failed
  EXPECT_NE(out.find("rows failed"), std::string::npos) << out;
  auto res = lines(d / "run");
  ASSERT_EQ(res.size(), rows.size());
  std::set<std::string> linked_uids;  // rows of other utterances may share a linked shape
  for (auto& r : linked) linked_uids.insert(r.source_uid);
  int ok = 0;
  for (auto& j : res) {
    const std::string id = j["row_id"];
    if (!linked_uids.count(j["source_uid"].get<std::string>())) {
      EXPECT_EQ(j["status"], "failed") << id;
      EXPECT_EQ(j["stage"], "input") << id;
      EXPECT_NE(j["error"].get<std::string>().find("point cloud not found"), std::string::npos) << j.dump();
      continue;
    }
    // A linked row either edits or fails later with a recorded reason (random
    // tiny segmenters may label no point with the part).
    if (j["status"] != "ok") {
      EXPECT_TRUE(j.contains("error")) << j.dump();
      EXPECT_NE(j["stage"], "input") << j.dump();
      continue;
    }
    ++ok;
    EXPECT_TRUE(fs::exists(d / "run/edits" / id / "output.ply")) << id;
    for (const char* m : {"gd", "lgd", "cd", "clip_sim", "clip_dir"}) EXPECT_TRUE(j["metrics"].contains(m)) << m << " " << j.dump();
    // ChangeIt3D's l-GD: a value, or one of its ignore rules (v0 chair prompts say "legs", not in its list).
    EXPECT_TRUE(j["metrics"].contains("lgd_changeit3d") ||
                j["skipped"].value("lgd_changeit3d", "").rfind("ChangeIt3D ignores the row", 0) == 0)
        << j.dump();
    EXPECT_TRUE(j["metrics"].contains("gd_changeit3d")) << j.dump();
    EXPECT_EQ(j["fpd_features"]["source"].size(), 256u);
    EXPECT_GE(j["metrics"]["gd"].get<double>(), 0.0);
    EXPECT_GE(j["metrics"]["lgd"].get<double>(), 0.0);
    EXPECT_TRUE(j["l_shapetalk"].get<bool>());
  }
  EXPECT_GE(ok, 3) << "at least one edit per class expected";
  std::printf("[ cost   ] 52 real rows, %d edited: %.2f s\n", ok, secs);
  // One session for the run: each model file loaded once, one copy pass per distinct prepared shape.
  auto stats = nlohmann::json::parse(bpc::read_file_text(d / "run" / "last-run.json"));
  std::set<std::string> files;
  for (auto& j : res)
    if (j["status"] == "ok" || j["stage"] != "input") files.insert(fs::canonical(j["source_file"].get<std::string>()).string());
  EXPECT_LE(stats["copy_passes_run"].get<int>(), int(files.size())) << stats.dump();
  EXPECT_LE(stats["model_loads"].get<int>(), 12) << stats.dump();
  for (auto& j : res)
    if (j["status"] != "ok" && j["stage"] != "input") std::printf("[ failed ] %s: %s\n", j["row_id"].get<std::string>().c_str(), j["error"].get<std::string>().c_str());
  std::string rep = report({d / "run"}, d / "report");
  rep += bpc::read_file_text(d / "report/report.md");
  EXPECT_NE(rep.find("| ShapeTalk | overall | 52 | " + std::to_string(ok) + " | " + std::to_string(52 - ok) + " |"),
            std::string::npos)
      << rep;
  EXPECT_NE(rep.find("| l-ShapeTalk | overall | 50 |"), std::string::npos) << rep;
  // Table 1: one line per class and overall, the l-ShapeTalk and ShapeTalk blocks with ok-row counts.
  const std::string t1 = bpc::read_file_text(d / "report/table1.csv");
  EXPECT_EQ(t1.substr(0, t1.find('\n')),
            "class,l_shapetalk_rows,l_shapetalk_gd,l_shapetalk_cd,l_shapetalk_fpd,l_shapetalk_lgd,"
            "l_shapetalk_lgd_changeit3d,clip_sim,clip_dir,shapetalk_rows,shapetalk_gd,shapetalk_cd,shapetalk_fpd,"
            "shapetalk_lgd,shapetalk_lgd_changeit3d");
  auto t1_cells = csv_cells(t1);
  ASSERT_EQ(t1_cells.size(), 5u) << t1;  // header, chair, lamp, table, overall
  EXPECT_EQ(t1_cells[4][0], "overall");
  EXPECT_EQ(t1_cells[4][9], std::to_string(ok)) << t1;
  EXPECT_FALSE(t1_cells[4][2].empty()) << "overall l-ShapeTalk GD";
  const auto rj = nlohmann::json::parse(bpc::read_file_text(d / "report/report.json"));
  EXPECT_EQ(rj["rows"], 52);
  EXPECT_EQ(rj["protocol"]["lgd_changeit3d"].get<std::string>().rfind("ChangeIt3D", 0), 0u);
  const bpc::render::Image plot = bpc::render::read_png(d / "report/lgd-distribution.png");
  EXPECT_EQ(plot.width, 640);
  EXPECT_EQ(plot.height, 3 * 86 + 10);
  std::printf("%s\n", bpc::read_file_text(d / "report/report.md").c_str());
  std::printf("%s\n", bpc::read_file_text(d / "report/cost.csv").c_str());
}

TEST(EvalCli, KilledRunResumesWithoutLosingOrDuplicatingRows) {
  BPC_REQUIRE_DIR(shapetalk_csv_dir());
  BPC_REQUIRE_DIR(fixture_shapes());
  const Reference& ref = reference();
  const fs::path run = ref.root / "killed";
  fs::remove_all(run);
  std::string cmd = "exec " + eval_cmd(ref.csvs, ref.shapetalk, run, ref_args());
  const char* argv[] = {"/bin/sh", "-c", cmd.c_str(), nullptr};
  pid_t pid = 0;
  ASSERT_EQ(posix_spawn(&pid, "/bin/sh", nullptr, nullptr, const_cast<char**>(argv), environ), 0);
  // Kill it as soon as one row is durable.
  auto t0 = std::chrono::steady_clock::now();
  size_t seen = 0;
  while (std::chrono::steady_clock::now() - t0 < std::chrono::seconds(300)) {
    seen = lines(run).size();
    if (seen >= 1) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  ASSERT_EQ(::kill(pid, SIGKILL), 0);
  int st = 0;
  ::waitpid(pid, &st, 0);
  ASSERT_TRUE(WIFSIGNALED(st) && WTERMSIG(st) == SIGKILL) << "the run ended before it was killed";
  const size_t before = lines(run).size();
  ASSERT_GE(before, 1u);
  ASSERT_LT(before, ref.ids.size()) << "the run finished before the kill: nothing to resume";
  std::printf("[ resume ] killed after %zu of %zu rows\n", before, ref.ids.size());

  std::string out;
  ASSERT_EQ(run_command(eval_cmd(ref.csvs, ref.shapetalk, run, ref_args()), &out), expected_rc(run)) << out;
  EXPECT_NE(out.find("(" + std::to_string(before) + " resumed"), std::string::npos) << out;
  auto res = lines(run);
  std::set<std::string> ids;
  for (auto& j : res) EXPECT_TRUE(ids.insert(j["row_id"].get<std::string>()).second) << "duplicate " << j["row_id"];
  EXPECT_EQ(ids, ref.ids);
  // Same numbers as the uninterrupted run.
  expect_reports_close(report({run}, ref.root / "killed-report"), ref.report_text, 1e-9);  // runs are bit-reproducible: only the report's printed rounding remains

  // A third start has nothing left to do.
  ASSERT_EQ(run_command(eval_cmd(ref.csvs, ref.shapetalk, run, ref_args()), &out), expected_rc(run)) << out;
  EXPECT_NE(out.find(", 0 run now)"), std::string::npos) << out;
  EXPECT_EQ(lines(run).size(), ref.ids.size());
}

TEST(EvalCli, ShardsMergeIntoTheUnshardedReport) {
  BPC_REQUIRE_DIR(shapetalk_csv_dir());
  BPC_REQUIRE_DIR(fixture_shapes());
  const Reference& ref = reference();
  std::vector<fs::path> dirs;
  size_t total = 0;
  for (int k = 0; k < 3; ++k) {
    fs::path run = ref.root / ("shard-" + std::to_string(k));
    fs::remove_all(run);
    std::string out;
    const fs::path shard_run = run;
    int rc = run_command(eval_cmd(ref.csvs, ref.shapetalk, run, ref_args() + " --shard " + std::to_string(k) + "/3"), &out);
    ASSERT_EQ(rc, expected_rc(shard_run)) << out;
    auto res = lines(run);
    for (auto& j : res) EXPECT_EQ(j["index"].get<int64_t>() % 3, k);
    total += res.size();
    dirs.push_back(run);
  }
  EXPECT_EQ(total, ref.ids.size());
  expect_reports_close(report(dirs, ref.root / "merged-report"), ref.report_text, 1e-9);  // runs are bit-reproducible: only the report's printed rounding remains
  // Merging is exact: the merged shards' report equals the report of their
  // results concatenated into one log.
  fs::path cat = ref.root / "concatenated";
  fs::create_directories(cat);
  {
    std::ofstream all(cat / kResultsFile);
    for (auto& d : dirs) all << bpc::read_file_text(d / kResultsFile);
  }
  EXPECT_EQ(report({cat}, ref.root / "concatenated-report"), report(dirs, ref.root / "merged-report-2"));
}

TEST(EvalCli, ResumingWithOtherOptionsIsRefused) {
  BPC_REQUIRE_DIR(shapetalk_csv_dir());
  BPC_REQUIRE_DIR(fixture_shapes());
  // A run of its own, one row: the refusal depends on the recorded options only.
  bpc::testing::ScratchDir d("eval-other-options");
  const std::vector<fs::path> csvs = {real_csvs()[0]};
  link_shapes(d / "shapetalk", select_rows(csvs, RowSelection{}));
  std::string out;
  int first = run_command(eval_cmd(csvs, d / "shapetalk", d / "run", "--limit 1"), &out);
  ASSERT_EQ(first, expected_rc(d / "run")) << out;
  ASSERT_EQ(lines(d / "run").size(), 1u) << out;
  int rc = run_command(eval_cmd(csvs, d / "shapetalk", d / "run", "--limit 1 --seed 5"), &out);
  EXPECT_EQ(rc, 2) << out;
  EXPECT_NE(out.find("other options (edit)"), std::string::npos) << out;
  EXPECT_EQ(lines(d / "run").size(), 1u) << "a refused resume must not touch the results";
}

// --sample N: ChangeIt3D's --sub_sample_dataset rule (np.random.seed(S); DataFrame.sample(N)),
// recorded in every row and in the run's configuration; no shape is present, so every
// row fails at its input quickly and only the choice of rows is tested.
TEST(EvalCli, SampleTakesTheSeededRowsInTheOrderDrawn) {
  BPC_REQUIRE_DIR(shapetalk_csv_dir());
  bpc::testing::ScratchDir d("eval-sample");
  fs::create_directories(d / "empty");
  std::string out;
  const int rc = run_command(eval_cmd(real_csvs(), d / "empty", d / "run", "--sample 3 --sample-seed 2022"), &out);
  EXPECT_EQ(rc, 1) << out;
  const auto selected = select_rows(real_csvs(), RowSelection{});
  ASSERT_EQ(selected.size(), 52u);
  const auto res = lines(d / "run");
  ASSERT_EQ(res.size(), 3u) << out;
  // numpy: np.random.seed(2022); np.random.choice(52, 3, replace=False) -> [51, 38, 43].
  const std::vector<size_t> want = {51, 38, 43};
  std::set<std::string> got_ids, want_ids;
  for (auto& j : res) {
    got_ids.insert(j["row_id"].get<std::string>());
    EXPECT_EQ(j["sample"]["seed"], 2022) << j.dump();
  }
  for (size_t i : want) want_ids.insert(selected[i].row_id);
  EXPECT_EQ(got_ids, want_ids);
  const auto cfg = nlohmann::json::parse(bpc::read_file_text(d / "run/eval-run.json"));
  EXPECT_EQ(cfg["sample"]["rows"], 3);
  // Another seed is another folder's run: refused here.
  EXPECT_EQ(run_command(eval_cmd(real_csvs(), d / "empty", d / "run", "--sample 3 --sample-seed 7"), &out), 2) << out;
}
