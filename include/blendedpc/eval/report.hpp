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
// Files: report.md (Markdown table, GD/l-GD and FPD to 3 decimals, CLIP and CD
// to 4, and the reasons metrics were skipped), report.csv (full precision,
// plus each metric's row count), failures.csv (row_id, stage, error).
// Nothing time- or machine-dependent goes into them; timings are in cost.csv.
#include <filesystem>
#include <string>
#include <vector>

#include "blendedpc/eval/results.hpp"

namespace bpc::eval {

struct Report {
  std::string markdown;
  std::string csv;
  std::string failures_csv;
  std::string cost_csv;  // mean seconds per row of each stage (edit, fps, gd, lgd, cd, clip, total)
};

Report make_report(const std::vector<Json>& rows);

// Writes report.md, report.csv, failures.csv, cost.csv into dir (atomically each).
void write_report(const std::filesystem::path& dir, const Report& report);

}  // namespace bpc::eval
