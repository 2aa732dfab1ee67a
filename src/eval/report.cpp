// The Table-1-style report (report.hpp).
#include "blendedpc/eval/report.hpp"

#include <cmath>
#include <cstdio>
#include <map>
#include <set>

#include "blendedpc/core/fileutil.hpp"
#include "blendedpc/eval/row_metrics.hpp"
#include "blendedpc/metrics/fpd.hpp"

namespace bpc::eval {

namespace {

std::string fmt(double v, const char* f) {
  if (!std::isfinite(v)) return "";
  char b[64];
  std::snprintf(b, sizeof b, f, v);
  return b;
}

const char* md_format(const std::string& metric) {
  return (metric == "clip_sim" || metric == "clip_dir" || metric == "cd") ? "%.4f" : "%.3f";
}

std::string csv_quote(const std::string& s) {
  if (s.find_first_of(",\"\n\r") == std::string::npos) return s;
  std::string q = "\"";
  for (char c : s) q += (c == '"') ? std::string("\"\"") : std::string(1, c);
  return q + "\"";
}

struct Cell {
  double value = NAN;
  int n = 0;
};

struct Line {
  std::string set, cls;
  int rows = 0, ok = 0, failed = 0;
  std::map<std::string, Cell> cells;
};

// Per class + overall lines of one set of rows (already in canonical order).
std::vector<Line> lines_for(const std::string& set_name, const std::vector<const Json*>& rows) {
  std::set<std::string> classes;
  for (auto* r : rows) classes.insert(r->value("class", ""));
  std::vector<Line> out;
  std::vector<std::string> groups(classes.begin(), classes.end());
  groups.push_back("overall");
  // FPD of the whole set, per class, from the stored features.
  std::vector<std::string> fpd_classes;
  std::vector<std::vector<float>> fa, fb;
  for (auto* r : rows) {
    if (r->value("status", "") != "ok" || !r->contains("fpd_features")) continue;
    const Json& f = (*r)["fpd_features"];
    fpd_classes.push_back(r->value("class", ""));
    fa.push_back(f["source"].get<std::vector<float>>());
    fb.push_back(f["edited"].get<std::vector<float>>());
  }
  std::map<std::string, Cell> fpd;
  if (!fpd_classes.empty() && !fa[0].empty()) {
    const Eigen::Index d = Eigen::Index(fa[0].size());
    model::RowMatrixF A(Eigen::Index(fa.size()), d), B(Eigen::Index(fb.size()), d);
    bool same = true;
    for (size_t i = 0; i < fa.size(); ++i) {
      if (Eigen::Index(fa[i].size()) != d || Eigen::Index(fb[i].size()) != d) {
        same = false;
        break;
      }
      for (Eigen::Index k = 0; k < d; ++k) {
        A(Eigen::Index(i), k) = fa[i][size_t(k)];
        B(Eigen::Index(i), k) = fb[i][size_t(k)];
      }
    }
    if (same) {
      auto res = metrics::fpd_per_class(fpd_classes, A, B);
      int counted = 0;
      for (size_t k = 0; k < res.classes.size(); ++k) {
        fpd[res.classes[k]] = {res.per_class[k], res.pairs_per_class[k]};
        if (std::isfinite(res.per_class[k])) counted += res.pairs_per_class[k];
      }
      fpd["overall"] = {res.score, counted};
    }
  }
  for (const auto& g : groups) {
    Line l;
    l.set = set_name;
    l.cls = g;
    std::map<std::string, double> sum;
    for (auto* r : rows) {
      if (g != "overall" && r->value("class", "") != g) continue;
      ++l.rows;
      if (r->value("status", "") != "ok") {
        ++l.failed;
        continue;
      }
      ++l.ok;
      if (!r->contains("metrics")) continue;
      for (auto& [k, v] : (*r)["metrics"].items()) {
        if (!v.is_number()) continue;
        sum[k] += v.get<double>();
        ++l.cells[k].n;
      }
    }
    for (auto& [k, c] : l.cells) c.value = sum[k] / c.n;
    if (auto it = fpd.find(g); it != fpd.end()) l.cells["fpd"] = it->second;
    out.push_back(std::move(l));
  }
  return out;
}

}  // namespace

Report make_report(const std::vector<Json>& rows) {
  std::vector<const Json*> all, local;
  for (auto& r : rows) {
    all.push_back(&r);
    if (r.value("l_shapetalk", false)) local.push_back(&r);
  }
  std::vector<Line> lines = lines_for("ShapeTalk", all);
  for (auto& l : lines_for("l-ShapeTalk", local)) lines.push_back(std::move(l));
  const auto& names = metric_names();

  Report rep;
  // Markdown
  std::string& md = rep.markdown;
  md += "# BlendedPC evaluation\n\n";
  md += "Rows: " + std::to_string(all.size()) + " (l-ShapeTalk: " + std::to_string(local.size()) + "). ";
  md += "Means over the rows each metric could be computed on; GD and l-GD x 1000; FPD per class, overall weighted by class size.\n\n";
  md += "| set | class | rows | ok | failed |";
  for (auto& m : names) md += " " + metric_heading(m) + " |";
  md += "\n|---|---|---:|---:|---:|";
  for (size_t i = 0; i < names.size(); ++i) md += "---:|";
  md += "\n";
  for (auto& l : lines) {
    md += "| " + l.set + " | " + l.cls + " | " + std::to_string(l.rows) + " | " + std::to_string(l.ok) + " | " +
          std::to_string(l.failed) + " |";
    for (auto& m : names) {
      auto it = l.cells.find(m);
      std::string v = it == l.cells.end() ? "" : fmt(it->second.value, md_format(m));
      md += " " + (v.empty() ? std::string("-") : v) + " |";
    }
    md += "\n";
  }
  // Why metrics were skipped (reason -> rows), deterministic order.
  std::map<std::string, std::map<std::string, int>> skipped;
  for (auto* r : all)
    if (r->value("status", "") == "ok" && r->contains("skipped"))
      for (auto& [k, v] : (*r)["skipped"].items()) skipped[k][v.is_string() ? v.get<std::string>() : v.dump()]++;
  if (!skipped.empty()) {
    md += "\nSkipped metrics:\n";
    for (auto& m : names)
      if (auto it = skipped.find(m); it != skipped.end())
        for (auto& [why, n] : it->second) md += "- " + metric_heading(m) + " (" + std::to_string(n) + " rows): " + why + "\n";
  }
  int failed = 0;
  for (auto* r : all) failed += r->value("status", "") != "ok";
  if (failed) md += "\n" + std::to_string(failed) + " rows failed; see failures.csv.\n";

  // CSV
  std::string& csv = rep.csv;
  csv += "set,class,rows,ok,failed";
  for (auto& m : names) csv += "," + m + "," + m + "_n";
  csv += "\n";
  for (auto& l : lines) {
    csv += l.set + "," + csv_quote(l.cls) + "," + std::to_string(l.rows) + "," + std::to_string(l.ok) + "," +
           std::to_string(l.failed);
    for (auto& m : names) {
      auto it = l.cells.find(m);
      csv += "," + (it == l.cells.end() ? std::string() : fmt(it->second.value, "%.10g")) + "," +
             std::to_string(it == l.cells.end() ? 0 : it->second.n);
    }
    csv += "\n";
  }

  // Failures
  rep.failures_csv = "row_id,class,source_uid,stage,error\n";
  for (auto* r : all)
    if (r->value("status", "") != "ok")
      rep.failures_csv += csv_quote(r->value("row_id", "")) + "," + csv_quote(r->value("class", "")) + "," +
                          csv_quote(r->value("source_uid", "")) + "," + csv_quote(r->value("stage", "")) + "," +
                          csv_quote(r->value("error", "")) + "\n";

  // Cost: mean seconds per ok row of each recorded stage.
  std::map<std::string, std::pair<double, int>> cost;
  for (auto* r : all) {
    if (r->value("status", "") != "ok" || !r->contains("seconds")) continue;
    for (auto& [k, v] : (*r)["seconds"].items())
      if (v.is_number()) {
        cost[k].first += v.get<double>();
        cost[k].second++;
      }
  }
  rep.cost_csv = "stage,mean_seconds_per_row,rows\n";
  for (auto& [k, v] : cost) rep.cost_csv += k + "," + fmt(v.first / v.second, "%.6f") + "," + std::to_string(v.second) + "\n";
  return rep;
}

void write_report(const std::filesystem::path& dir, const Report& report) {
  std::filesystem::create_directories(dir);
  write_text_atomically(dir / "report.md", report.markdown);
  write_text_atomically(dir / "report.csv", report.csv);
  write_text_atomically(dir / "failures.csv", report.failures_csv);
  write_text_atomically(dir / "cost.csv", report.cost_csv);
}

}  // namespace bpc::eval
