#pragma once
// `blendedpc eval`: BlendedPC over ShapeTalk rows, resumable and sharded.
//
// For each selected row of this shard (shapetalk.hpp), in selection order:
//   1. the source cloud (shape_path), the part (the CSV's part column when it
//      names one, else the prompt: segment::resolve_part);
//   2. the edit on one edit::EditSession for the whole run (models loaded
//      once; rows of one source shape run one after another and share its copy
//      pass), written to <out>/edits/<row_id>/ only with keep_outputs;
//   3. the metrics (row_metrics.hpp) of the source vs the edited cloud, in memory;
//   4. one JSON line appended to <out>/results.jsonl and fsync'ed (results.hpp).
// A row that fails (missing file, no part found, a model error) is recorded
// with status "failed", the stage and the error, and the run goes on.
//
// Resuming: rows already in results.jsonl are skipped (failed ones too,
// unless retry_failed). <out>/eval-run.json records the options that decide
// the results (CSV files and their sha256, selection, shard, limit, models,
// edit options); a restart with different ones is an InputError, so one
// folder never mixes two configurations. One writer per folder (a lock).
//
// Row order and sharding: the selection of all CSV files (in order), then,
// with sample >= 0, a seeded random sample of that many rows as
// evaluate_change_it_3d.py --sub_sample_dataset takes it (np.random.seed(seed);
// DataFrame.sample(n): RandomState.choice(rows, n, replace=False), in the
// order drawn; all rows when sample exceeds them), then the first `limit` rows
// (limit < 0: all), then row i -> shard i mod N.
#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "blendedpc/edit/session.hpp"
#include "blendedpc/eval/results.hpp"
#include "blendedpc/eval/shapetalk.hpp"

namespace bpc::eval {

// The edit options every row shares.
struct EvalEditOptions {
  std::filesystem::path models_dir;
  std::string copy_prompt = "COPY";
  uint64_t seed = 0;
  bool postprocess = false;
  edit::EditOptions edit;
};

struct EvalOptions {
  std::vector<std::filesystem::path> csv_files;
  std::filesystem::path shapetalk_dir;
  std::filesystem::path out_dir;
  RowSelection selection;
  std::string prompt_column = "utterance_spelled";
  Shard shard;
  int64_t limit = -1;
  int64_t sample = -1;         // < 0: no sampling
  uint32_t sample_seed = 0;
  bool keep_outputs = false;
  bool retry_failed = false;
  EvalEditOptions edit;
};

struct EvalProgress {
  int64_t done = 0;     // rows of this shard finished (this run and before)
  int64_t total = 0;    // rows of this shard
  int64_t failed = 0;   // failed rows among `done`
  int64_t resumed = 0;  // rows found finished at start
  double elapsed = 0;   // seconds of this run
  double eta = -1;      // seconds left (-1 until a row has run)
  std::string row_id;   // the row just finished
  std::string status;   // its status
};
using EvalProgressCallback = std::function<void(const EvalProgress&)>;

struct EvalSummary {
  int64_t selected = 0;  // rows passing the selection (before limit)
  int64_t in_shard = 0;
  int64_t resumed = 0;   // already finished at start
  int64_t ran = 0;       // evaluated by this run
  int64_t ok = 0, failed = 0;  // over the whole shard (results.jsonl)
  int64_t failed_now = 0;      // failed among the rows run now
  edit::SessionCounters session;  // model loads and copy passes of this run
  double seconds = 0;
  std::filesystem::path results;
};

// The options a resumed run must share with the run that started the folder.
Json run_config(const EvalOptions& opt);

EvalSummary run_eval(const EvalOptions& opt, const EvalProgressCallback& progress = {},
                     const std::function<void(const std::string&)>& info = {});

// The rows of this shard, in order (selection, limit, shard), with their
// selection index.
struct PlannedRow {
  int64_t index = 0;
  ShapeTalkRow row;
};
std::vector<PlannedRow> plan_rows(const EvalOptions& opt, int64_t* selected = nullptr);

// The selection positions a sample of n rows out of `rows` keeps, in the order
// drawn (pandas DataFrame.sample with np.random.seed(seed) before it).
std::vector<int64_t> sample_row_positions(int64_t rows, int64_t n, uint32_t seed);

}  // namespace bpc::eval
