// The batch evaluation loop (eval.hpp).
#include "blendedpc/eval/eval.hpp"

#include <chrono>
#include <map>
#include <optional>
#include <set>
#include <algorithm>

#include "blendedpc/core/error.hpp"
#include "blendedpc/core/fileutil.hpp"
#include "blendedpc/core/json.hpp"
#include "blendedpc/core/stopwatch.hpp"
#include "blendedpc/edit/outputs.hpp"
#include "blendedpc/eval/row_metrics.hpp"
#include "blendedpc/io/read.hpp"
#include "blendedpc/metrics/clip_score.hpp"
#include "blendedpc/metrics/sampling.hpp"
#include "blendedpc/segment/parts.hpp"

namespace bpc::eval {

namespace fs = std::filesystem;

namespace {

std::string absolute_str(const fs::path& p) {
  std::error_code ec;
  fs::path a = fs::absolute(p, ec);
  return (ec ? p : a.lexically_normal()).string();
}

Json to_json(const RowMetricValues& v, Json& row) {
  Json m = Json::object(), s = Json::object();
  for (auto& [k, x] : v.values) m[k] = x;
  for (auto& [k, x] : v.skipped) s[k] = x;
  row["metrics"] = m;
  if (!s.empty()) row["skipped"] = s;
  if (!v.fc2_source.empty()) row["fpd_features"] = {{"source", v.fc2_source}, {"edited", v.fc2_edited}};
  return m;
}

}  // namespace

Json run_config(const EvalOptions& opt) {
  Json c;
  Json csv = Json::array();
  for (auto& f : opt.csv_files) csv.push_back({{"file", absolute_str(f)}, {"sha256", sha256_file(f)}});
  c["csv"] = csv;
  c["shapetalk"] = absolute_str(opt.shapetalk_dir);
  c["split"] = opt.selection.split;
  c["split_column"] = opt.selection.split_column;
  c["classes"] = opt.selection.classes;
  c["prompt_column"] = opt.prompt_column;
  c["shard"] = opt.shard.str();
  c["limit"] = opt.limit;
  if (opt.sample >= 0) c["sample"] = {{"rows", opt.sample}, {"seed", opt.sample_seed}};
  c["models"] = absolute_str(opt.edit.models_dir);
  const auto& e = opt.edit.edit;
  c["edit"] = {{"steps", e.steps},
               {"t_r", e.t_r},
               {"guidance_scale", e.guidance_scale},
               {"mode", edit::mode_name(e.mode)},
               {"upsample", e.upsample},
               {"upsample_steps", e.upsample_steps},
               {"repaint_jump", e.repaint_jump},
               {"repaint_resample", e.repaint_resample},
               {"copy_prompt", opt.edit.copy_prompt},
               {"seed", opt.edit.seed},
               {"postprocess", opt.edit.postprocess}};
  return c;
}

std::vector<PlannedRow> plan_rows(const EvalOptions& opt, int64_t* selected) {
  if (opt.csv_files.empty()) throw InputError("--csv", "give at least one ShapeTalk CSV");
  std::vector<ShapeTalkRow> rows = select_rows(opt.csv_files, opt.selection, opt.prompt_column);
  if (selected) *selected = int64_t(rows.size());
  if (opt.sample >= 0) {
    std::vector<ShapeTalkRow> picked;
    for (int64_t i : sample_row_positions(int64_t(rows.size()), opt.sample, opt.sample_seed))
      picked.push_back(rows[size_t(i)]);
    rows = std::move(picked);
  }
  if (opt.limit >= 0 && int64_t(rows.size()) > opt.limit) rows.resize(size_t(opt.limit));
  std::vector<PlannedRow> out;
  std::set<std::string> ids;
  for (size_t i = 0; i < rows.size(); ++i) {
    if (!ids.insert(rows[i].row_id).second)
      throw InputError(rows[i].csv, "row " + std::to_string(rows[i].csv_row) + " has the id of an earlier row (" +
                                        rows[i].row_id + "): is a CSV given twice?");
    if (in_shard(int64_t(i), opt.shard)) out.push_back({int64_t(i), std::move(rows[i])});
  }
  return out;
}

std::vector<int64_t> sample_row_positions(int64_t rows, int64_t n, uint32_t seed) {
  if (n < 0) throw InputError("--sample", "must be at least 0");
  if (rows == 0) return {};
  // pandas sample(n) draws random_state.choice(len, size=n, replace=False); asking for
  // more rows than there are is an error there, all rows (shuffled) here.
  metrics::NumpyRandomState rs(seed);
  return rs.choice(rows, std::min(n, rows), false);
}

EvalSummary run_eval(const EvalOptions& opt, const EvalProgressCallback& progress,
                     const std::function<void(const std::string&)>& info) {
  auto say = [&](const std::string& s) { if (info) info(s); };
  const auto t_start = std::chrono::steady_clock::now();
  if (opt.out_dir.empty()) throw InputError("--out", "an output folder is required");
  if (opt.shapetalk_dir.empty()) throw InputError("--shapetalk", "the ShapeTalk folder is required");
  opt.edit.edit.validate();

  EvalSummary sum;
  std::vector<PlannedRow> plan = plan_rows(opt, &sum.selected);
  sum.in_shard = int64_t(plan.size());

  ResultsLog log(opt.out_dir);  // creates and locks the folder
  sum.results = log.path();
  const Json config = run_config(opt);
  const fs::path config_path = opt.out_dir / "eval-run.json";
  if (fs::exists(config_path)) {
    const std::string old_text = read_file_text(config_path);
    check_json_depth(old_text, config_path.string(), "run configuration");
    Json old;
    try {
      old = Json::parse(old_text);
    } catch (const nlohmann::json::exception& e) {
      throw InputError(config_path.string(), "run configuration is not valid JSON (" + json_error_text(e) + ")");
    }
    if (old != config) {
      std::string diff;
      for (auto& [k, v] : config.items())
        if (!old.contains(k) || old[k] != v) diff += (diff.empty() ? "" : ", ") + k;
      throw InputError(config_path.string(), "this folder holds a run with other options (" + diff +
                                                 "); resume with the same arguments or use another --out");
    }
  } else {
    write_text_atomically(config_path, config.dump(2) + "\n");
  }

  // Finished rows (the last line of a row wins: a retried row supersedes).
  std::map<std::string, std::string> status;
  for (auto& j : log.existing()) status[j["row_id"].get<std::string>()] = j.value("status", "");
  // Leftovers of a killed run: the staging folders of edits/ (".<row>.partial-<pid>", ours only).
  std::error_code ec;
  if (fs::is_directory(opt.out_dir / "edits"))
    for (auto& e : fs::directory_iterator(opt.out_dir / "edits")) {
      const std::string name = e.path().filename().string();
      if (name.size() > 1 && name[0] == '.' && name.find(".partial-") != std::string::npos) fs::remove_all(e.path(), ec);
    }

  EvalProgress prog;
  prog.total = sum.in_shard;
  std::vector<const PlannedRow*> todo;
  for (auto& p : plan) {
    auto it = status.find(p.row.row_id);
    bool finished = it != status.end() && (it->second == "ok" || !opt.retry_failed);
    if (finished) {
      ++prog.done;
      ++prog.resumed;
      if (it->second != "ok") ++prog.failed;
    } else {
      todo.push_back(&p);
    }
  }
  sum.resumed = prog.resumed;
  say("eval: " + std::to_string(sum.selected) + " rows selected, " + std::to_string(sum.in_shard) + " in shard " +
      opt.shard.str() + ", " + std::to_string(prog.resumed) + " already done, " + std::to_string(todo.size()) + " to run");
  if (progress) progress(prog);

  // Rows of one source shape run one after another, so they share its copy pass.
  std::stable_sort(todo.begin(), todo.end(),
                   [](const PlannedRow* a, const PlannedRow* b) { return a->row.source_uid < b->row.source_uid; });
  edit::SessionOptions so;
  so.models_dir = opt.edit.models_dir;
  edit::EditSession session(so);
  RowMetrics metrics(opt.edit.models_dir);
  const auto t_loop = std::chrono::steady_clock::now();
  int64_t ran = 0;
  std::string shape_uid;
  std::optional<edit::PreparedShape> shape;
  for (const PlannedRow* p : todo) {
    const ShapeTalkRow& row = p->row;
    const auto t_row = std::chrono::steady_clock::now();
    Json j;
    j["row_id"] = row.row_id;
    j["index"] = p->index;
    j["csv"] = row.csv;
    j["csv_row"] = row.csv_row;
    j["source_uid"] = row.source_uid;
    j["class"] = row.source_class;
    j["utterance"] = row.utterance;
    j["prompt"] = row.prompt;
    const CsvPart cp = csv_part(row);
    j["l_shapetalk"] = !cp.part.empty();
    j["csv_part"] = cp.part;
    j["csv_part_column"] = cp.column;
    j["shard"] = opt.shard.str();
    if (opt.sample >= 0) j["sample"] = {{"rows", opt.sample}, {"seed", opt.sample_seed}};
    std::string stage = "input";
    Json seconds;
    try {
      const fs::path shape_file = shape_path(opt.shapetalk_dir, row.source_uid);
      j["source_file"] = shape_file.string();
      auto t0 = std::chrono::steady_clock::now();
      if (!shape || shape_uid != row.source_uid || shape->category != segment::find_category(row.source_class).name) {
        shape.reset();
        shape_uid = row.source_uid;
        shape.emplace(session.prepare(edit::read_input_shape(shape_file, {}), opt.edit.seed, row.source_class));
      }
      seconds["read"] = seconds_since(t0);
      stage = "part";
      const std::string sentence = row.utterance_spelled.empty() ? row.prompt : row.utterance_spelled;
      const std::string descriptive = metrics::descriptive_prompt_for_row(row.utterance_llama3, sentence, row.source_class);
      j["descriptive_prompt"] = descriptive;

      stage = "edit";
      edit::EditRequest req;
      req.prompt = row.prompt;
      req.copy_prompt = opt.edit.copy_prompt;
      if (!cp.part.empty()) req.parts = {cp.part};
      req.seed = opt.edit.seed;
      req.postprocess = opt.edit.postprocess;
      req.edit = opt.edit.edit;
      t0 = std::chrono::steady_clock::now();
      edit::EditOutcome r = session.run(*shape, req);
      seconds["edit"] = seconds_since(t0);
      std::string parts;
      for (auto& x : r.parts) parts += (parts.empty() ? "" : ",") + x;
      j["part"] = parts;
      j["part_source"] = cp.part.empty() ? "prompt" : cp.column;
      j["points_edited"] = int64_t(r.part_indices.size());
      j["points"] = int64_t(shape->prep.model_indices.size());
      j["points_output"] = int64_t(r.result.samples.size() / 6);
      j["copy_pass"] = r.result.copy_reused ? "reused" : "ran";
      if (!r.upsample_note.empty()) j["upsample_note"] = r.upsample_note;
      if (opt.keep_outputs) {
        const fs::path edit_dir = opt.out_dir / "edits" / row.row_id;
        edit::OutputOptions wo;
        wo.overwrite = true;  // a retried row replaces its own earlier folder
        edit::write_edit_outputs(edit_dir, *shape, req, r, session, wo);
        j["outputs"] = edit_dir.string();
      }

      stage = "metrics";
      const io::PointCloud edited = r.output(*shape);
      RowMetricInputs mi;
      mi.category = row.source_class;
      mi.parts = r.parts;
      mi.sentence = sentence;
      mi.descriptive = descriptive;
      mi.source = &shape->cloud.coords;
      mi.edited = &edited.coords;
      mi.seed = opt.edit.seed;
      RowMetricValues mv = metrics.compute(mi);
      for (auto& [k, s] : mv.seconds) seconds[k] = s;
      to_json(mv, j);
      j["status"] = "ok";
    } catch (const std::exception& e) {
      j["status"] = "failed";
      j["stage"] = stage;
      j["error"] = e.what();
      if (stage == "input") shape.reset();
    }
    seconds["total"] = seconds_since(t_row);
    j["seconds"] = seconds;
    log.append(j);  // durable before the next row starts

    ++ran;
    ++prog.done;
    if (j["status"] != "ok") {
      ++prog.failed;
      ++sum.failed_now;
    }
    prog.elapsed = seconds_since(t_start);
    prog.eta = seconds_since(t_loop) / double(ran) * double(int64_t(todo.size()) - ran);
    prog.row_id = row.row_id;
    prog.status = j["status"].get<std::string>();
    if (progress) progress(prog);
  }
  sum.session = session.counters();
  write_text_atomically(opt.out_dir / "last-run.json",
                        Json{{"rows_run", ran}, {"failed", sum.failed_now}, {"seconds", seconds_since(t_start)},
                             {"model_loads", sum.session.model_loads}, {"copy_passes_run", sum.session.copy_passes_run},
                             {"copy_passes_reused", sum.session.copy_passes_reused}}
                                .dump(2) + "\n");
  say("eval: " + std::to_string(sum.session.model_loads) + " model loads, " +
      std::to_string(sum.session.copy_passes_run) + " copy passes run, " +
      std::to_string(sum.session.copy_passes_reused) + " reused");

  sum.ran = ran;
  sum.failed = prog.failed;
  sum.ok = prog.done - prog.failed;
  sum.seconds = seconds_since(t_start);
  return sum;
}

}  // namespace bpc::eval
