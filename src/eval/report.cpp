// The Table-1-style report (report.hpp).
#include "blendedpc/eval/report.hpp"

#include <cmath>
#include <cstdio>
#include <map>
#include <set>

#include <algorithm>

#include "blendedpc/core/fileutil.hpp"
#include "blendedpc/render/png.hpp"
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

const Line* find_line(const std::vector<Line>& lines, const std::string& set, const std::string& cls) {
  for (auto& l : lines)
    if (l.set == set && l.cls == cls) return &l;
  return nullptr;
}

std::string md_cell(const Line* l, const std::string& m) {
  if (!l) return "-";
  auto it = l->cells.find(m);
  std::string v = it == l->cells.end() ? "" : fmt(it->second.value, md_format(m));
  return v.empty() ? "-" : v;
}

std::string csv_cell(const Line* l, const std::string& m) {
  if (!l) return "";
  auto it = l->cells.find(m);
  return it == l->cells.end() ? "" : fmt(it->second.value, "%.10g");
}

int cell_n(const Line* l, const std::string& m) {
  if (!l) return 0;
  auto it = l->cells.find(m);
  return it == l->cells.end() ? 0 : it->second.n;
}

const std::vector<std::string>& block_metrics() {
  static const std::vector<std::string> v = {"gd", "cd", "fpd", "lgd", "lgd_changeit3d"};
  return v;
}

double quantile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  const double pos = q * double(v.size() - 1);
  const size_t i = size_t(pos);
  const double f = pos - double(i);
  return i + 1 < v.size() ? v[i] * (1 - f) + v[i + 1] * f : v[i];
}

// Per class one panel (rows of dots for gd, lgd, lgd_changeit3d); layout in report.hpp.
render::Image distribution_plot(const std::vector<const Json*>& rows, const std::vector<std::string>& classes) {
  static const std::vector<std::string> ms = {"gd", "lgd", "lgd_changeit3d"};
  static const uint8_t colour[3][3] = {{31, 119, 180}, {255, 127, 14}, {44, 160, 44}};
  const int width = 640, lane = 22, pad = 10, panel = int(ms.size()) * lane + 2 * pad;
  double vmax = 0;
  std::map<std::string, std::map<std::string, std::vector<double>>> vals;
  for (auto* r : rows) {
    if (r->value("status", "") != "ok" || !r->contains("metrics")) continue;
    for (auto& m : ms)
      if ((*r)["metrics"].contains(m) && (*r)["metrics"][m].is_number()) {
        const double v = (*r)["metrics"][m].get<double>();
        if (!std::isfinite(v)) continue;
        vals[r->value("class", "")][m].push_back(v);
        vmax = std::max(vmax, v);
      }
  }
  if (vmax <= 0) vmax = 1;
  const int n_panels = std::max<int>(1, int(classes.size()));
  render::Image img(width, n_panels * panel + pad, 255);
  auto put = [&](int x, int y, const uint8_t* c) {
    if (x < 0 || y < 0 || x >= img.width || y >= img.height) return;
    std::copy(c, c + 3, img.pixel(x, y));
  };
  const uint8_t grey[3] = {200, 200, 200}, dark[3] = {60, 60, 60};
  const int x0 = pad, x1 = width - pad;
  auto xpos = [&](double v) { return x0 + int(std::lround(v / vmax * double(x1 - x0))); };
  for (int p = 0; p < int(classes.size()); ++p) {
    const int top = pad + p * panel;
    for (int x = x0; x <= x1; ++x) put(x, top + panel - pad / 2, grey);  // panel separator / axis
    for (int k = 0; k < int(ms.size()); ++k) {
      const int yc = top + pad + k * lane + lane / 2;
      auto it = vals[classes[size_t(p)]].find(ms[size_t(k)]);
      if (it == vals[classes[size_t(p)]].end() || it->second.empty()) continue;
      const auto& v = it->second;
      const int q1 = xpos(quantile(v, 0.25)), q3 = xpos(quantile(v, 0.75)), med = xpos(quantile(v, 0.5));
      for (int x = q1; x <= q3; ++x)
        for (int dy = -1; dy <= 1; ++dy) put(x, yc + 7 + dy, grey);
      for (int dy = -9; dy <= 9; ++dy) put(med, yc + dy, dark);
      for (double x : v)
        for (int dx = -2; dx <= 2; ++dx)
          for (int dy = -2; dy <= 2; ++dy)
            if (dx * dx + dy * dy <= 5) put(xpos(x) + dx, yc + dy, colour[k]);
    }
  }
  return img;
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

  // Table 1 (BlendedPC's layout).
  std::set<std::string> class_set;
  for (auto* r : all) class_set.insert(r->value("class", ""));
  std::vector<std::string> groups(class_set.begin(), class_set.end());
  groups.push_back("overall");
  const std::vector<std::string>& bm = block_metrics();
  {
    md += "\n## Table 1\n\n";
    md += "l-ShapeTalk: the rows whose CSV names the edited part; ShapeTalk: every evaluated row. "
          "CLIP over the l-ShapeTalk rows. GD, l-GD x 1000. Each column's protocol is listed below.\n\n";
    md += "| class | l-ShapeTalk rows (ok / all) |";
    for (auto& m : bm) md += " " + metric_heading(m) + " |";
    md += " CLIP-Sim | CLIP-Dir | ShapeTalk rows (ok / all) |";
    for (auto& m : bm) md += " " + metric_heading(m) + " |";
    md += "\n|---|---:|";
    for (size_t i = 0; i < 2 * bm.size() + 3; ++i) md += "---:|";
    md += "\n";
    std::string& t = rep.table1_csv;
    t = "class,l_shapetalk_rows";
    for (auto& m : bm) t += ",l_shapetalk_" + m;
    t += ",clip_sim,clip_dir,shapetalk_rows";
    for (auto& m : bm) t += ",shapetalk_" + m;
    t += "\n";
    for (auto& g : groups) {
      const Line* ll = find_line(lines, "l-ShapeTalk", g);
      const Line* la = find_line(lines, "ShapeTalk", g);
      const int nl = ll ? ll->ok : 0, na = la ? la->ok : 0;
      md += "| " + g + " | " + std::to_string(nl) + " / " + std::to_string(ll ? ll->rows : 0) + " |";
      t += csv_quote(g) + "," + std::to_string(nl);
      for (auto& m : bm) {
        md += " " + md_cell(ll, m) + " |";
        t += "," + csv_cell(ll, m);
      }
      md += " " + md_cell(ll, "clip_sim") + " | " + md_cell(ll, "clip_dir") + " | " + std::to_string(na) + " / " +
            std::to_string(la ? la->rows : 0) + " |";
      t += "," + csv_cell(ll, "clip_sim") + "," + csv_cell(ll, "clip_dir") + "," + std::to_string(na);
      for (auto& m : bm) {
        md += " " + md_cell(la, m) + " |";
        t += "," + csv_cell(la, m);
      }
      md += "\n";
      t += "\n";
    }
    // Both l-GD forms with the rows each counted (the supplementary comparison).
    md += "\n## l-GD: ours vs ChangeIt3D's script\n\n";
    md += "| set | class | ok rows | l-GD (ours) | rows | l-GD (ChangeIt3D script) | rows | GD (ChangeIt3D protocol) |\n"
          "|---|---|---:|---:|---:|---:|---:|---:|\n";
    for (auto& set : {std::string("l-ShapeTalk"), std::string("ShapeTalk")})
      for (auto& g : groups) {
        const Line* l = find_line(lines, set, g);
        if (!l) continue;
        md += "| " + set + " | " + g + " | " + std::to_string(l->ok) + " | " + md_cell(l, "lgd") + " | " +
              std::to_string(cell_n(l, "lgd")) + " | " + md_cell(l, "lgd_changeit3d") + " | " +
              std::to_string(cell_n(l, "lgd_changeit3d")) + " | " + md_cell(l, "gd_changeit3d") + " |\n";
      }
    md += "\nChangeIt3D's script averages its l-GD over the rows it does not ignore, per class, and weights "
          "the classes by those rows; the mean over those rows here is the same number before its rounding.\n";
  }
  md += "\n## Protocols\n\n";
  for (auto& m : names) md += "- " + metric_heading(m) + ": " + metric_protocol(m) + "\n";
  if (!all.empty() && all.front()->contains("sample")) {
    const Json& smp = (*all.front())["sample"];
    md += "\nRows: a seeded random sample of " + smp.value("rows", Json()).dump() + " selected rows (seed " +
          smp.value("seed", Json()).dump() + "; ChangeIt3D's --sub_sample_dataset rule).\n";
  }
  md += "\nThese numbers come from the models in the run's models folder; with the bundled demo or tiny models "
        "they are not the paper's.\n";
  {
    std::map<std::string, int> why;
    for (auto* r : all)
      if (r->value("status", "") != "ok") {
        // One reason per kind: paths (words with a '/') vary per row and read as <file>.
        std::string e, word;
        auto flush = [&] {
          if (word.find('/') != std::string::npos) {
            size_t end = word.size();
            while (end > 0 && (word[end - 1] == ':' || word[end - 1] == ')' || word[end - 1] == ',')) --end;
            const size_t begin = word[0] == '(' ? 1 : 0;
            word = word.substr(0, begin) + "<file>" + word.substr(end);
          }
          e += word;
          word.clear();
        };
        for (char ch : r->value("error", "")) {
          if (ch == ' ') {
            flush();
            e += ' ';
          } else {
            word += ch;
          }
        }
        flush();
        why[r->value("stage", "") + ": " + e]++;
      }
    if (!why.empty()) {
      md += "\nFailed rows per reason:\n";
      for (auto& [w, n] : why) md += "- " + std::to_string(n) + " rows, " + w + "\n";
    }
  }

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
  // JSON: every line of both tables, the protocols, the skip and failure counts.
  {
    Json& j = rep.json;
    j["rows"] = all.size();
    j["l_shapetalk_rows"] = local.size();
    if (!all.empty() && all.front()->contains("sample")) j["sample"] = (*all.front())["sample"];
    Json ls = Json::array();
    for (auto& l : lines) {
      Json o;
      o["set"] = l.set;
      o["class"] = l.cls;
      o["rows"] = l.rows;
      o["ok"] = l.ok;
      o["failed"] = l.failed;
      Json m = Json::object();
      for (auto& name : names) {
        auto it = l.cells.find(name);
        if (it == l.cells.end() || !std::isfinite(it->second.value)) continue;
        m[name] = {{"mean", it->second.value}, {"rows", it->second.n}};
      }
      o["metrics"] = m;
      ls.push_back(o);
    }
    j["lines"] = ls;
    Json pr = Json::object();
    for (auto& name : names) pr[name] = metric_protocol(name);
    j["protocol"] = pr;
    Json sk = Json::object();
    for (auto& [m, reasons] : skipped)
      for (auto& [why, n] : reasons) sk[m][why] = n;
    j["skipped"] = sk;
    j["failed"] = failed;
  }
  {
    std::vector<std::string> cls(class_set.begin(), class_set.end());
    rep.plot = distribution_plot(all, cls);
  }
  return rep;
}

void write_report(const std::filesystem::path& dir, const Report& report) {
  std::filesystem::create_directories(dir);
  write_text_atomically(dir / "report.md", report.markdown);
  write_text_atomically(dir / "report.csv", report.csv);
  write_text_atomically(dir / "failures.csv", report.failures_csv);
  write_text_atomically(dir / "cost.csv", report.cost_csv);
  write_text_atomically(dir / "table1.csv", report.table1_csv);
  write_text_atomically(dir / "report.json", report.json.dump(2) + "\n");
  if (!report.plot.empty()) render::write_png(dir / "lgd-distribution.png", report.plot);
}

}  // namespace bpc::eval
