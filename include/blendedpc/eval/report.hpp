#pragma once
// The Table-1-style report of merged rows (BlendedPC Table 1; ChangeIt3D's
// per-class and overall averages):
//  * two sets: ShapeTalk (every selected row) and l-ShapeTalk (the rows whose
//    CSV names a part, "l_shapetalk" in the row; shapetalk.hpp csv_part);
//  * per class (alphabetical) and overall; columns: rows, ok, failed, then each
//    metric (row_metrics.hpp metric_names) as the mean over the ok rows that
//    have it. Overall = the mean over all such rows, which is ChangeIt3D's
//    pair-count-weighted average of the class means; FPD is a set metric: per
//    class the Fréchet distance between the fc2 features of the sources and of
//    the edits (metrics::fpd_per_class, classes with fewer than 2 rows have
//    none), overall the class values weighted by class size;
//  * means are summed in the rows' canonical order (index, row_id), so a
//    merged set of shards gives exactly the unsharded run's numbers.
//  * Table 1 as the paper lays it out, per class and overall:
//      l-ShapeTalk: GD, CD, FPD, l-GD, l-GD (ChangeIt3D) | CLIP-Sim, CLIP-Dir |
//      ShapeTalk:   GD, CD, FPD, l-GD, l-GD (ChangeIt3D)
//    (CLIP over the l-ShapeTalk rows, as the paper's main table), each block
//    with its row count; the two l-GD forms side by side as in the
//    supplementary comparison ("ours" = the paper's l-GD on BlendedPC's
//    protocol, "ChangeIt3D script" = all_metrics.py Test-6 on
//    evaluate_change_it_3d.py's protocol), with the rows each one counted;
//  * which protocol each column uses (row_metrics.hpp metric_protocol), the
//    row sample when the run drew one, metrics skipped and rows failed per reason.
// Files: report.md (Markdown tables, GD/l-GD and FPD to 3 decimals, CLIP and CD
// to 4, and the reasons metrics were skipped), report.csv (per set and class,
// full precision, plus each metric's row count), table1.csv (the Table-1
// layout), report.json (all of it), failures.csv (row_id, stage, error),
// lgd-distribution.png (per class one panel: the per-row GD, l-GD and
// ChangeIt3D l-GD values as dots on a common axis from 0 to the largest value,
// with a bar from the 25th to the 75th percentile and a tick at the median).
// Nothing time- or machine-dependent goes into them; timings are in cost.csv.
#include <filesystem>
#include <string>
#include <vector>

#include "blendedpc/eval/results.hpp"
#include "blendedpc/render/image.hpp"

namespace bpc::eval {

struct Report {
  std::string markdown;
  std::string csv;
  std::string failures_csv;
  std::string cost_csv;  // mean seconds per row of each stage (edit, fps, gd, lgd, cd, clip, total)
  std::string table1_csv;
  Json json;
  render::Image plot;    // lgd-distribution.png
};

Report make_report(const std::vector<Json>& rows);

// Writes report.md, report.csv, table1.csv, report.json, failures.csv, cost.csv and
// lgd-distribution.png into dir (atomically each).
void write_report(const std::filesystem::path& dir, const Report& report);

}  // namespace bpc::eval
