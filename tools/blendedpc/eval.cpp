// blendedpc eval --csv FILE... --shapetalk DIR --out DIR [--shard K/N] [--limit N] ...
// blendedpc eval --report DIR... [--out DIR]
// Batch evaluation over ShapeTalk rows (eval/eval.hpp) and the merged
// Table-1-style report (eval/report.hpp).
#include <cstdio>
#include <sstream>

#include "blendedpc/core/error.hpp"
#include "blendedpc/core/progress.hpp"
#include "blendedpc/eval/eval.hpp"
#include "blendedpc/eval/report.hpp"
#include "cli.hpp"

namespace bpc::cli {

namespace {

struct EvalCliOptions {
  eval::EvalOptions e;
  std::vector<std::string> csv;
  std::vector<std::string> report;
  std::string out;
  std::string shapetalk;
  std::string classes = "chair,table,lamp";
  std::string shard = "0/1";
  std::string models;
  std::string mode = "blend";
  int transition_step = -1;
  int64_t sample_seed = -1;
  bool no_upsample = false;
};


int run_report(const EvalCliOptions& o) {
  std::vector<std::filesystem::path> dirs(o.report.begin(), o.report.end());
  auto rows = eval::merge_results(dirs);
  auto rep = eval::make_report(rows);
  std::filesystem::path out = o.out.empty() ? std::filesystem::path("eval-report") : std::filesystem::path(o.out);
  eval::write_report(out, rep);
  std::fputs(rep.markdown.c_str(), stdout);
  std::printf("\nmean seconds per row:\n%s", rep.cost_csv.c_str());
  std::printf("report: %s (report.md, table1.csv, report.csv, report.json, lgd-distribution.png, failures.csv, cost.csv) from %zu rows\n", out.string().c_str(),
              rows.size());
  return 0;
}

int run_eval_cli(EvalCliOptions& o, const Context& ctx) {
  if (!o.report.empty()) return run_report(o);
  if (o.csv.empty()) throw InputError("--csv", "give the ShapeTalk CSV(s) to evaluate (or --report DIR... to merge results)");
  if (o.shapetalk.empty()) throw InputError("--shapetalk", "give the ShapeTalk folder (point_clouds/scaled_to_align_rendering/...)");
  if (o.out.empty()) throw InputError("--out", "give the run's output folder");
  auto& e = o.e;
  for (auto& c : o.csv) e.csv_files.emplace_back(c);
  e.shapetalk_dir = o.shapetalk;
  e.out_dir = o.out;
  e.selection.classes.clear();
  if (o.classes != "all") {
    std::stringstream ss(o.classes);
    for (std::string c; std::getline(ss, c, ',');)
      if (!c.empty()) e.selection.classes.push_back(c);
  }
  e.shard = eval::parse_shard(o.shard);
  if (o.sample_seed > 0xffffffffll) throw InputError("--sample-seed", "must be below 2^32 (numpy's legacy seed)");
  e.sample_seed = uint32_t(o.sample_seed >= 0 ? uint64_t(o.sample_seed) : (e.edit.seed & 0xffffffffull));
  e.edit.models_dir = models_dir(o.models);
  e.edit.edit.mode = edit::parse_mode(o.mode);
  if (o.transition_step >= 0) e.edit.edit.t_r = e.edit.edit.steps - o.transition_step;
  e.edit.edit.upsample = !o.no_upsample;

  const bool show = ctx.progress();
  auto info = [&](const std::string& s) {
    if (!ctx.quiet) std::fprintf(stderr, "%s\n", s.c_str());
  };
  auto progress = [&](const eval::EvalProgress& p) {
    if (!show) return;
    const int width = 30;
    int fill = p.total > 0 ? int(p.done * width / p.total) : width;
    std::string bar(size_t(fill), '#');
    bar.resize(width, ' ');
    std::fprintf(stderr, "\rrows [%s] %lld/%lld  failed %lld  elapsed %s  eta %s ", bar.c_str(), (long long)p.done,
                 (long long)p.total, (long long)p.failed, format_duration(p.elapsed).c_str(), format_duration(p.eta).c_str());
    if (p.done >= p.total) std::fputc('\n', stderr);
    std::fflush(stderr);
  };
  eval::EvalSummary s = eval::run_eval(e, progress, info);
  std::printf("eval: shard %s: %lld rows (%lld resumed, %lld run now): %lld ok, %lld failed, %.1f s\n",
              e.shard.str().c_str(), (long long)s.in_shard, (long long)s.resumed, (long long)s.ran, (long long)s.ok,
              (long long)s.failed, s.seconds);
  std::printf("eval: %d model loads, %d copy passes run, %d reused\n", s.session.model_loads,
              s.session.copy_passes_run, s.session.copy_passes_reused);
  std::printf("results: %s\n", s.results.string().c_str());
  if (s.failed > 0) {
    print_error(std::to_string(s.failed) + " of " + std::to_string(s.in_shard) +
                " rows failed (status \"failed\" in results.jsonl; --retry-failed runs them again)");
    return 1;
  }
  return 0;
}

}  // namespace

void register_eval(CLI::App& app, Context& ctx) {
  auto o = std::make_shared<EvalCliOptions>();
  auto* sub = app.add_subcommand("eval", "Batch evaluation over ShapeTalk CSV rows (resumable, sharded), or --report");
  auto& e = o->e;
  auto& p = e.edit;
  sub->add_option("--csv", o->csv, "ShapeTalk / l-ShapeTalk CSV file(s), read in the order given")->expected(1, -1);
  sub->add_option("--shapetalk", o->shapetalk,
                  "ShapeTalk folder: <dir>/point_clouds/scaled_to_align_rendering/<uid>.npz, or flat <dir>/<uid>.npz");
  sub->add_option("--out", o->out, "Run folder (results.jsonl, edits/); with --report: the report folder (default ./eval-report)");
  sub->add_option("--report", o->report, "Merge the results of these run folders (or results.jsonl files) into a report")
      ->expected(1, -1);
  sub->add_option("--split", e.selection.split, "Keep rows whose split column has this value (\"\" = all)")->capture_default_str();
  sub->add_option("--split-column", e.selection.split_column, "The split column")->capture_default_str();
  sub->add_option("--classes", o->classes, "target_object_class (ChangeIt3D's rule; else source_object_class) values to keep, comma separated, or 'all'")->capture_default_str();
  sub->add_option("--prompt-column", e.prompt_column, "Column holding the edit prompt")->capture_default_str();
  sub->add_option("--shard", o->shard, "Run shard K of N (0-based): selected row i goes to shard i mod N")->capture_default_str();
  sub->add_option("--limit", e.limit, "Only the first N selected rows (before sharding; -1 = all)")->capture_default_str();
  sub->add_option("--sample", e.sample,
                  "A seeded random sample of N selected rows (ChangeIt3D's --sub_sample_dataset rule; before --limit)");
  sub->add_option("--sample-seed", o->sample_seed, "Seed of --sample (default: --seed; ChangeIt3D uses 2022)");
  sub->add_flag("--keep-outputs", e.keep_outputs, "Keep each edit's outputs in <out>/edits/<row-id>/");
  sub->add_flag("--retry-failed", e.retry_failed, "Run again the rows recorded as failed");
  add_models_option(sub, o->models);
  sub->add_option("--steps", p.edit.steps, "Karras-Heun steps of the base stage")->capture_default_str();
  sub->add_option("--t-r", p.edit.t_r, "Blended steps t_r (tau = steps - t_r)")->capture_default_str();
  sub->add_option("--transition-step", o->transition_step, "Give tau directly");
  sub->add_option("--upsample-steps", p.edit.upsample_steps, "Karras-Heun steps of the upsampler")->capture_default_str();
  sub->add_flag("--no-upsample", o->no_upsample, "Evaluate the base stage's points");
  sub->add_option("--guidance", p.edit.guidance_scale, "Classifier-free guidance scale")->capture_default_str();
  sub->add_option("--seed", p.seed, "Seed of the FPS starts and the noise (every row)")->capture_default_str();
  sub->add_option("--mode", o->mode, "blend | inpaint-only | repaint")
      ->check(CLI::IsMember({"blend", "inpaint-only", "repaint"}))
      ->capture_default_str();
  sub->add_flag("--postprocess", p.postprocess,
                "The official run_inference.py post-process (re-segment the output, snap the points outside the part "
                "to their nearest input point)");
  sub->add_option("--copy-prompt", p.copy_prompt, "Prompt of the reconstruction pass")->capture_default_str();
  sub->footer("Examples:\n"
              "  blendedpc eval --csv shapetalk.csv --shapetalk ShapeTalk/ --classes chair --out run1\n"
              "  blendedpc eval --csv shapetalk.csv --shapetalk ShapeTalk/ --shard 0/4 --out run1\n"
              "  blendedpc eval --csv shapetalk.csv --shapetalk ShapeTalk/ --sample 100 --seed 2022 --out run2\n"
              "  blendedpc eval --report run1 run2 --out report\n");
  add_common_flags(sub, ctx);
  sub->callback([&ctx, o] { ctx.run = [&ctx, o] { return run_eval_cli(*o, ctx); }; });
}

}  // namespace bpc::cli
