// blendedpc edit --in FILE --prompt TEXT [--prompt TEXT ...] [--category C] [--part P[,Q]] ...
// The main job: BlendedPC's localized text-guided edit on one EditSession
// (edit/session.hpp): the models are loaded once and one copy pass serves every
// prompt and t_r value of the run.
#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "blendedpc/core/error.hpp"
#include "blendedpc/core/fileutil.hpp"
#include "blendedpc/core/json.hpp"
#include "blendedpc/core/progress.hpp"
#include "blendedpc/edit/outputs.hpp"
#include "blendedpc/edit/session.hpp"
#include "blendedpc/io/point_values.hpp"
#include "blendedpc/nn/ops.hpp"
#include "cli.hpp"

namespace bpc::cli {

namespace fs = std::filesystem;

namespace {

struct EditCliOptions {
  fs::path input, out_dir, mask, labels, prompts_file, noise_replay, noise_record, save_copy, reuse_copy;
  std::vector<std::string> prompts;
  std::string category, parts, t_r = "20", mode = "blend", models, up = "y", copy_prompt = "COPY";
  std::string profile = "full";
  int transition_step = -1, obj_samples = 16384, render_size = 740, mesh_grid = 128;
  uint64_t seed = 0;
  bool no_upsample = false, upsample = false, postprocess = false, npz = false, render = false, overwrite = false;
  bool mesh = false, html = false;
  edit::EditOptions edit;
  bool precision_given = false, upsample_steps_given = false;
};

// --profile fast: bf16 products (unless --precision says otherwise) and 32
// upsampler steps (unless --upsample-steps does); the base stage keeps its 64
// steps, so the blending schedule (t_r, tau) is the paper's. Each knob's cost
// and deviation: `blendedpc bench --edit --deviation`.
constexpr int kFastUpsampleSteps = 32;

std::vector<std::string> split_list(const std::string& s) {
  std::vector<std::string> v;
  std::string cur;
  for (char c : s + ",") {
    if (c == ',') {
      while (!cur.empty() && cur.back() == ' ') cur.pop_back();
      size_t b = cur.find_first_not_of(' ');
      if (b != std::string::npos) v.push_back(cur.substr(b));
      cur.clear();
    } else {
      cur += c;
    }
  }
  return v;
}

int parse_int(const std::string& s, const std::string& what) {
  try {
    size_t k = 0;
    long v = std::stol(s, &k);
    if (k != s.size() || v < -1000000 || v > 1000000) throw std::invalid_argument(s);
    return int(v);
  } catch (...) {
    throw InputError(what, "'" + s + "' is not an integer");
  }
}

// One edit of the run: a prompt and its own part / t_r / seed.
struct Job {
  std::string prompt;
  std::vector<std::string> parts;
  int t_r = 20;
  uint64_t seed = 0;
  std::string name;  // output subfolder in a multi-edit run
};

std::vector<Job> plan_jobs(const EditCliOptions& o) {
  std::vector<int> t_rs;
  for (auto& t : split_list(o.t_r)) t_rs.push_back(parse_int(t, "--t-r"));
  if (o.transition_step >= 0) {
    if (t_rs.size() > 1) throw InputError("--transition-step", "give --t-r values or one --transition-step, not both");
    t_rs = {o.edit.steps - o.transition_step};
  }
  if (t_rs.empty()) throw InputError("--t-r", "expected one or more integers, e.g. 20 or 10,20,30");
  struct P {
    std::string prompt;
    std::vector<std::string> parts;
    std::vector<int> t_rs;
    uint64_t seed;
  };
  std::vector<P> ps;
  for (auto& p : o.prompts) ps.push_back({p, split_list(o.parts), t_rs, o.seed});
  if (!o.prompts_file.empty()) {
    const std::string where = o.prompts_file.string();
    std::istringstream in(read_file_text(o.prompts_file));
    std::string line;
    int ln = 0;
    while (std::getline(in, line)) {
      ++ln;
      if (!line.empty() && line.back() == '\r') line.pop_back();
      size_t b = line.find_first_not_of(" \t");
      if (b == std::string::npos || line[b] == '#') continue;
      line = line.substr(b);
      P p{line, split_list(o.parts), t_rs, o.seed};
      if (line[0] == '{') {
        const std::string at = where + ": line " + std::to_string(ln);
        nlohmann::json j;
        try {
          j = parse_json(line, at, "a prompt line");
          p.prompt = j.at("prompt").get<std::string>();
          if (j.contains("part")) {
            p.parts = j["part"].is_array() ? j["part"].get<std::vector<std::string>>()
                                           : split_list(j["part"].get<std::string>());
          }
          if (j.contains("t_r")) {
            p.t_rs.clear();
            if (j["t_r"].is_array())
              for (auto& t : j["t_r"]) p.t_rs.push_back(t.get<int>());
            else
              p.t_rs.push_back(j["t_r"].get<int>());
          }
          if (j.contains("seed")) p.seed = j["seed"].get<uint64_t>();
          for (auto& [k, v] : j.items())
            if (k != "prompt" && k != "part" && k != "t_r" && k != "seed")
              throw InputError(at, "unknown key '" + k + "' (expected prompt, part, t_r, seed)");
        } catch (const nlohmann::json::exception& e) {
          throw InputError(at, std::string("expected a JSON object {\"prompt\": ..., \"part\": ..., \"t_r\": ..., "
                                           "\"seed\": ...}: ") + e.what());
        }
      }
      if (p.prompt.empty()) throw InputError(where, "line " + std::to_string(ln) + ": empty prompt");
      ps.push_back(p);
    }
    if (ps.empty()) throw InputError(where, "holds no prompt (one per line, or JSON lines)");
  }
  if (ps.empty()) throw InputError("--prompt", "an edit prompt is required (e.g. --prompt \"shorter legs\")");
  std::vector<Job> jobs;
  bool several_seeds = false;
  for (auto& p : ps) several_seeds |= p.seed != ps.front().seed;
  for (auto& p : ps)
    for (int t : p.t_rs) {
      Job j{p.prompt, p.parts, t, p.seed, edit::prompt_slug(p.prompt)};
      if (p.t_rs.size() > 1 || t_rs.size() > 1) j.name += "-tr" + std::to_string(t);
      if (several_seeds) j.name += "-s" + std::to_string(p.seed);
      jobs.push_back(j);
    }
  // Unique folder names.
  for (size_t i = 0; i < jobs.size(); ++i) {
    int k = 1;
    for (size_t j = 0; j < i; ++j)
      if (jobs[j].name == jobs[i].name) jobs[i].name = edit::prompt_slug(jobs[i].prompt) + "-" + std::to_string(++k);
  }
  return jobs;
}

int run_edit_cli(EditCliOptions& o, const Context& ctx) {
  if (o.profile == "fast") {
    if (!o.precision_given) nn::set_precision(nn::Precision::BF16);
    if (!o.upsample_steps_given) o.edit.upsample_steps = kFastUpsampleSteps;
  }
  if (o.upsample && o.no_upsample) throw InputError("--upsample", "give --upsample or --no-upsample, not both");
  o.edit.mode = edit::parse_mode(o.mode);
  o.edit.upsample = !o.no_upsample;
  const std::vector<Job> jobs = plan_jobs(o);
  const bool multi = jobs.size() > 1;
  if (multi && !o.noise_record.empty()) throw InputError("--record-noise", "records one edit; give one prompt and one t_r");
  if (multi && !o.save_copy.empty() && jobs.front().seed != jobs.back().seed)
    throw InputError("--save-copy", "saves one copy pass; the prompts use several seeds");

  auto info = [&](const std::string& s) {
    if (!ctx.quiet) std::fprintf(stderr, "%s\n", s.c_str());
  };
  // Output folders: checked before any work.
  fs::path stem_name = o.input.filename().empty() ? o.input.parent_path().filename() : o.input.stem();
  if (fs::is_directory(o.input)) stem_name = o.input.filename().empty() ? o.input.parent_path().filename() : o.input.filename();
  const fs::path parent = o.out_dir.empty() ? fs::path("blendedpc-out") / (multi ? stem_name.string() : "") : o.out_dir;
  auto out_of = [&](const Job& j) {
    if (multi) return parent / j.name;
    return o.out_dir.empty() ? fs::path("blendedpc-out") / (stem_name.string() + "-" + j.name) : o.out_dir;
  };
  for (auto& j : jobs) edit::check_output_dir(out_of(j), o.overwrite);

  edit::SessionOptions so;
  so.models_dir = models_dir(o.models);
  so.require_upsampler = o.upsample;
  edit::EditSession session(so);
  if (o.mesh) session.sdf_model();  // a missing SDF model fails before the diffusion

  edit::InputReadOptions ro;
  ro.up = o.up;
  ro.obj_samples = o.obj_samples;
  ro.seed = o.seed;
  const edit::InputShape input = edit::read_input_shape(o.input, ro);
  std::optional<std::vector<int64_t>> mask, labels;
  if (!o.mask.empty()) {
    const std::vector<uint8_t> m = io::read_point_mask(o.mask);  // the reader of metrics --mask
    mask.emplace(m.begin(), m.end());
  }
  if (!o.labels.empty()) labels = io::read_point_ints(o.labels, "part label");

  ProgressBar bar(ctx.progress());
  std::map<uint64_t, edit::PreparedShape> shapes;  // by FPS seed
  struct Row {
    const Job* job;
    fs::path out;
    std::string status, part, error;
    int edited = 0, points = 0;
    double seconds = 0;
    bool copy_reused = false;
    bool input_error = false;
  };
  std::vector<Row> rows;
  for (const Job& j : jobs) {
    Row row{&j, out_of(j), "", "", ""};
    try {
      auto it = shapes.find(j.seed);
      if (it == shapes.end()) {
        it = shapes.emplace(j.seed, session.prepare(input, j.seed, o.category)).first;
        const edit::PreparedShape& s = it->second;
        info("input: " + s.path.string() + " (" + std::to_string(s.cloud.size()) + " points, " +
             edit::frame_description(s.prep.frame) + ") -> " + std::to_string(s.prep.model_indices.size()) + " points");
        info("category: " + s.category + " (from " + s.category_rule + ")");
      }
      const edit::PreparedShape& shape = it->second;
      edit::EditRequest req;
      req.prompt = j.prompt;
      req.copy_prompt = o.copy_prompt;
      req.parts = j.parts;
      req.mask = mask;
      req.labels = labels;
      req.mask_name = o.mask.string();
      req.labels_name = o.labels.string();
      req.seed = j.seed;
      req.postprocess = o.postprocess;
      req.edit = o.edit;
      req.edit.t_r = j.t_r;
      req.noise_replay = o.noise_replay;
      req.record_noise = !o.noise_record.empty();
      req.reuse_copy = o.reuse_copy;
      if (multi) info("edit: \"" + j.prompt + "\" (t_r " + std::to_string(j.t_r) + ", seed " + std::to_string(j.seed) + ")");
      edit::EditOutcome r = session.run(shape, req, bar.callback(), info);
      if (!o.save_copy.empty() && r.copy) session.save_copy_pass(o.save_copy, shape, req, *r.copy);
      if (r.noise_record) r.noise_record->save(o.noise_record);
      edit::OutputOptions wo;
      wo.npz = o.npz;
      wo.render = o.render;
      wo.render_size = o.render_size;
      wo.overwrite = o.overwrite;
      wo.mesh = o.mesh;
      wo.html = o.html;
      wo.mesh_grid = o.mesh_grid;
      wo.progress = bar.callback();
      auto files = edit::write_edit_outputs(row.out, shape, req, r, session, wo);
      row.status = "ok";
      for (auto& p : r.parts) row.part += (row.part.empty() ? "" : ",") + p;
      row.edited = int(r.part_indices.size());
      row.points = int(r.result.samples.size() / 6);
      row.seconds = r.seconds_total;
      row.copy_reused = r.result.copy_reused;
      if (!multi) {
        std::printf("edited %s: %s (%d of %zu points, part '%s' from %s)\n", shape.category.c_str(), j.prompt.c_str(),
                    row.edited, shape.prep.model_indices.size(), row.part.c_str(), r.part_source.c_str());
        std::printf("outputs in %s (%d points):", row.out.string().c_str(), row.points);
        for (auto& f : files) std::printf(" %s", f.c_str());
        std::printf("\n");
      }
    } catch (const InputError& e) {
      if (!multi) throw;
      row.status = "failed";
      row.error = e.what();
      row.input_error = true;
    } catch (const std::exception& e) {
      if (!multi) throw;
      row.status = "failed";
      row.error = e.what();
    }
    rows.push_back(row);
  }
  if (!multi) return 0;
  // The summary table.
  std::printf("%-4s %-40s %5s %-12s %8s %8s %-6s %s\n", "#", "prompt", "t_r", "part", "edited", "seconds", "copy", "outputs");
  int failed = 0, input_failed = 0;
  for (size_t i = 0; i < rows.size(); ++i) {
    const Row& r = rows[i];
    std::string p = r.job->prompt.size() > 40 ? r.job->prompt.substr(0, 37) + "..." : r.job->prompt;
    if (r.status == "ok") {
      std::printf("%-4zu %-40s %5d %-12s %8d %8.1f %-6s %s\n", i + 1, p.c_str(), r.job->t_r, r.part.c_str(), r.edited,
                  r.seconds, r.copy_reused ? "reused" : "ran", r.out.string().c_str());
    } else {
      ++failed;
      input_failed += r.input_error;
      std::printf("%-4zu %-40s %5d FAILED: %s\n", i + 1, p.c_str(), r.job->t_r, r.error.c_str());
    }
  }
  const auto& c = session.counters();
  std::printf("%zu edits, %d failed; %d model loads, %d copy passes run, %d reused\n", rows.size(), failed,
              c.model_loads, c.copy_passes_run, c.copy_passes_reused);
  if (failed) {
    print_error(std::to_string(failed) + " of " + std::to_string(rows.size()) + " edits failed (see the table)");
    return failed == input_failed ? 2 : 1;
  }
  return 0;
}
}  // namespace

void register_edit(CLI::App& app, Context& ctx) {
  auto o = std::make_shared<EditCliOptions>();
  auto* sub = app.add_subcommand("edit", "Edit the part of a shape that a text prompt names (BlendedPC)");
  auto& e = o->edit;
  sub->add_option("--in", o->input,
                  "Input shape: .ply .pcd .xyz/.txt .npy .npz (ShapeTalk or Point-E) .obj, or an earlier edit's "
                  "output folder (its frame and scale are kept)")
      ->required();
  sub->add_option("--prompt", o->prompts, "The edit, e.g. \"shorter legs\"; repeat for several edits on one copy pass");
  sub->add_option("--prompts", o->prompts_file,
                  "A file of prompts: one per line, or JSON lines {\"prompt\", \"part\", \"t_r\", \"seed\"}");
  sub->add_option("--category", o->category,
                  "Shape category (chair, table, lamp, ...); default: a category word in the path, else the shape "
                  "classifier of the models folder");
  sub->add_option("--part", o->parts, "The part(s) to edit, comma-separated (wins over the prompt's part words)");
  auto* mask = sub->add_option("--mask", o->mask, "0/1 per point (of the input, or of the sampled points): 1 = edit");
  sub->add_option("--labels", o->labels, "Part labels per point (category table order) instead of segmentation")->excludes(mask);
  sub->add_option("--out", o->out_dir,
                  "Output folder (default ./blendedpc-out/<input>-<prompt>); with several edits, the parent of one "
                  "folder per edit (default ./blendedpc-out/<input>/)");
  sub->add_flag("--overwrite", o->overwrite, "Replace an output folder that holds other files than an earlier edit's");
  sub->add_option("--t-r", o->t_r, "Blended (inpainting) steps t_r, or a list (10,20,30) sharing one copy pass; tau = steps - t_r")
      ->capture_default_str();
  sub->add_option("--transition-step", o->transition_step, "Give tau directly (the official CLI's older default is 45)");
  sub->add_option("--steps", e.steps, "Karras-Heun steps of the base stage")->capture_default_str();
  sub->add_option("--upsample-steps", e.upsample_steps, "Karras-Heun steps of the upsampler")->capture_default_str();
  sub->add_option("--guidance", e.guidance_scale, "Classifier-free guidance scale (on x0)")->capture_default_str();
  sub->add_option("--seed", o->seed, "Seed of the FPS starts, mesh sampling and noise")->capture_default_str();
  sub->add_option("--mode", o->mode, "blend | inpaint-only | repaint")
      ->check(CLI::IsMember({"blend", "inpaint-only", "repaint"}))
      ->capture_default_str();
  sub->add_option("--repaint-jump", e.repaint_jump, "repaint: steps per jump back")->capture_default_str();
  sub->add_option("--repaint-resample", e.repaint_resample, "repaint: passes per block (1 = no resampling)")->capture_default_str();
  sub->add_flag("--no-upsample", o->no_upsample,
                "Stop at the base stage's points (continue later with blendedpc upsample --from DIR)");
  sub->add_flag("--upsample", o->upsample, "Require the upsampler (default: used when the models folder has one)");
  sub->add_flag("--save-copy-4096", e.upsample_copy, "Also upsample the copy (reconstruction) pass");
  sub->add_option("--save-copy", o->save_copy, "Save the copy pass (trajectory and draws) to a file for --reuse-copy");
  sub->add_option("--reuse-copy", o->reuse_copy,
                  "Reuse a copy pass saved with --save-copy (refused when the input or options differ)");
  sub->add_flag("--postprocess", o->postprocess,
                "The official run_inference.py post-process: re-segment the output and snap the points outside the "
                "part to their nearest input point");
  sub->add_flag("--npz", o->npz, "Also write Point-E-style .npz files");
  sub->add_flag("--html", o->html,
                "Also write viewer.html: the edit in an interactive before/after viewer (blendedpc view)");
  sub->add_flag("--mesh", o->mesh,
                "Also write output_mesh.ply and output_mesh.obj (Point-E's SDF model, sdf.safetensors, and marching cubes)");
  sub->add_option("--mesh-grid", o->mesh_grid, "SDF samples per side of the mesh grid (upstream: 128)")
      ->check(CLI::Range(2, 512))
      ->capture_default_str();
  sub->add_flag("--render", o->render,
                "Also write PNG renders: input, copy, masked, output and before_after (input | output)");
  sub->add_option("--render-size", o->render_size, "Width and height of each render in pixels")
      ->check(CLI::Range(16, 4096))
      ->capture_default_str();
  sub->add_option("--noise", o->noise_replay, "Replay recorded noise (a noise.safetensors)");
  sub->add_option("--record-noise", o->noise_record, "Save this run's noise draws to a file for --noise");
  sub->add_option("--up", o->up, "Up axis of a non-ShapeTalk input: y or z")
      ->check(CLI::IsMember({"y", "z"}))
      ->capture_default_str();
  sub->add_option("--obj-samples", o->obj_samples, "Points sampled from an OBJ mesh")->capture_default_str();
  sub->add_option("--copy-prompt", o->copy_prompt, "Prompt of the reconstruction pass")->capture_default_str();
  add_models_option(sub, o->models);
  sub->add_option("--profile", o->profile,
                  "full (fp32, 64 + 64 steps: the official numerics) or fast (bf16 products, 32 upsampler steps)")
      ->check(CLI::IsMember({"full", "fast"}))
      ->capture_default_str();
  sub->footer("Examples:\n"
              "  blendedpc edit --in chair.ply --prompt \"shorter legs\"\n"
              "  blendedpc edit --in lamp.npz --prompt \"a round shade\" --profile fast --render\n"
              "  blendedpc edit --in chair.ply --prompt \"shorter legs\" --prompt \"thicker legs\" --t-r 10,20,30\n"
              "  blendedpc edit --in blendedpc-out/chair-shorter-legs --prompt \"a taller back\"   # chain edits\n"
              "  blendedpc edit --in shape.ply --category table --part leg --mask mask.txt --out out/\n");
  add_common_flags(sub, ctx);
  sub->callback([&ctx, o, sub, &app] {
    o->precision_given = sub->count("--precision") + app.count("--precision") > 0;
    o->upsample_steps_given = sub->count("--upsample-steps") > 0;
    ctx.run = [&ctx, o] { return run_edit_cli(*o, ctx); };
  });
}

}  // namespace bpc::cli
