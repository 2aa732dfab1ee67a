// blendedpc metrics --source A --edited B [--mask M] [--category C] [--prompt TEXT] [--part P]
//                   [--frame shapetalk|pointe] [--points 2048] [--subsample fps|changeit3d|none]
//                   [--json] [--models DIR]
// Every metric of one edit that the models present allow, and why the others
// were skipped: the same code as each `blendedpc eval` row (eval::RowMetrics,
// eval/row_metrics.hpp, which documents each metric, its model and protocol).
//
// Frames: metrics are computed in the ShapeTalk frame (Y up, unnormalised), as
// ChangeIt3D does. `blendedpc edit` writes its outputs in the input's frame, so the
// default --frame shapetalk fits a ShapeTalk source and its edit. Clouds in
// Point-E's frame (Z up; e.g. upstream BlendedPC's own saved outputs) take
// --frame pointe (or --source-frame / --edited-frame separately); they are mapped
// with (x, y, z) = (P_y, P_z, -P_x).
// Points: the paper-style metrics bring both clouds to --points (2048) by FPS as the
// paper does (--subsample fps, FPS start from --seed), by ChangeIt3D's loader subsample
// (--subsample changeit3d), or leave them as they are; the *_changeit3d metrics always
// follow evaluate_change_it_3d.py.
// --mask FILE: 0/1 per point of the SOURCE file (io::read_point_mask, the reader of
// edit --mask), 1 = in the edited part.
#include <cmath>
#include <cstdio>
#include <memory>

#include "blendedpc/core/error.hpp"
#include "blendedpc/eval/row_metrics.hpp"
#include "blendedpc/geometry/frames.hpp"
#include "blendedpc/io/point_values.hpp"
#include "blendedpc/io/read.hpp"
#include "blendedpc/metrics/chamfer.hpp"
#include "blendedpc/metrics/clip_score.hpp"
#include "blendedpc/metrics/sampling.hpp"
#include "blendedpc/model/shape_classifier.hpp"
#include "blendedpc/segment/parts.hpp"
#include "cli.hpp"

namespace bpc::cli {

namespace {

struct MetricsOptions {
  std::string source, edited, mask, category, prompt, part, models;
  std::string frame = "shapetalk", source_frame, edited_frame;
  std::string subsample = "fps";
  int points = metrics::kMetricPoints;
  uint64_t seed = 0;
  bool json = false;
};

io::Coords to_shapetalk(const io::Coords& c, const std::string& frame, const std::string& what) {
  if (frame == "shapetalk") return c;
  if (frame == "pointe") return geometry::pointe_to_shapetalk(c);
  throw InputError(what, "frame '" + frame + "', expected shapetalk or pointe");
}

bool segmentable(const std::string& category) {
  for (const auto& c : segment::all_categories())
    if (c.name == category && c.has_segmenter) return true;
  return false;
}

int run_metrics(const MetricsOptions& o) {
  namespace fs = std::filesystem;
  const fs::path models = models_dir(o.models);
  const std::string sframe = o.source_frame.empty() ? o.frame : o.source_frame;
  const std::string eframe = o.edited_frame.empty() ? o.frame : o.edited_frame;
  if (o.points < 1) throw InputError("--points", "must be at least 1");

  io::PointCloud src_file = io::read_point_cloud(o.source), edt_file = io::read_point_cloud(o.edited);
  const io::Coords src_full = to_shapetalk(src_file.coords, sframe, "--source-frame");
  const io::Coords edt_full = to_shapetalk(edt_file.coords, eframe, "--edited-frame");
  const std::string category =
      o.category.empty() ? segment::category_named_by_path(o.source, model::shapetalk_classes()) : o.category;
  std::vector<uint8_t> mask;
  if (!o.mask.empty()) mask = io::read_point_mask(o.mask);

  eval::RowMetricInputs in;
  in.category = category;
  in.sentence = o.prompt;
  in.descriptive = o.prompt.empty() || category.empty() ? "" : metrics::descriptive_prompt(o.prompt, category);
  in.source = &src_full;
  in.edited = &edt_full;
  in.seed = o.seed;
  in.subsample = eval::parse_subsample(o.subsample);
  in.points = o.points;
  if (!o.mask.empty()) {
    in.source_mask = &mask;
    in.mask_name = o.mask;
  }
  std::string part_note;
  if (o.mask.empty() && !category.empty() && segmentable(category) && (!o.part.empty() || !o.prompt.empty())) {
    if (!o.part.empty()) {
      in.parts = {segment::resolve_part(category, o.prompt, o.part).part};  // a bad --part is an InputError
    } else {
      try {
        auto c = segment::resolve_part(category, o.prompt, "");
        in.parts = c.mentioned.empty() ? std::vector<std::string>{c.part} : c.mentioned;
      } catch (const InputError& e) {
        part_note = e.what();
      }
    }
  }

  eval::RowMetrics rm(models);
  const eval::RowMetricValues v = rm.compute(in);
  auto skipped_of = [&](const std::string& m) { return v.skipped.count(m) ? v.skipped.at(m) : std::string(); };

  nlohmann::ordered_json out;
  out["source"] = o.source;
  out["edited"] = o.edited;
  out["category"] = category;
  out["points"] = {{"source", v.points_source}, {"edited", v.points_edited}, {"subsample", o.subsample}};
  std::string parts;
  for (auto& p : in.parts) parts += (parts.empty() ? "" : ",") + p;
  if (!parts.empty()) out["part"] = parts;
  std::vector<std::string> lines;
  char buf[512];
  const double gd = v.values.at("gd");
  out["gd"] = {{"score", metrics::round_score(gd / 1000)}, {"x1000", gd}, {"chamfer", v.details.at("gd_chamfer")}};
  std::snprintf(buf, sizeof buf, "GD                 %.3f   (Chamfer x1000 = %.6f)", metrics::round_score(gd / 1000), gd);
  lines.push_back(buf);
  if (v.values.count("lgd")) {
    const double x = v.values.at("lgd");
    const int ka = int(v.details.at("lgd_kept_source")), kb = int(v.details.at("lgd_kept_edited"));
    out["lgd"] = {{"score", metrics::round_score(x / 1000)}, {"x1000", x}, {"kept_source", ka}, {"kept_edited", kb},
                  {"labels", v.lgd_labels}};
    std::snprintf(buf, sizeof buf, "l-GD (paper)       %.3f   (outside the part; %d / %d points kept; labels: %s)",
                  metrics::round_score(x / 1000), ka, kb, v.lgd_labels.c_str());
    lines.push_back(buf);
  }
  {
    const double x = v.values.at("gd_changeit3d");
    out["gd_changeit3d"] = {{"score", metrics::round_score(x / 1000)}, {"x1000", x}};
    std::snprintf(buf, sizeof buf, "GD (ChangeIt3D)    %.3f   (uniform_subsample %d, seed %u)", metrics::round_score(x / 1000),
                  o.points, unsigned(metrics::kChangeIt3dSeed));
    lines.push_back(buf);
  }
  if (v.values.count("lgd_changeit3d")) {
    const double x = v.values.at("lgd_changeit3d");
    out["lgd_changeit3d"] = {{"score", metrics::round_score(x / 1000)}, {"x1000", x}, {"referred", v.referred_changeit3d}};
    std::snprintf(buf, sizeof buf, "l-GD (ChangeIt3D)  %.3f   (masked Chamfer x1000 = %.6f)", metrics::round_score(x / 1000), x);
    lines.push_back(buf);
  }
  if (v.values.count("cd")) {
    out["cd"] = {{"score", v.values.at("cd")}, {"p_source", v.details.at("cd_p_source")}, {"p_edited", v.details.at("cd_p_edited")}};
    std::snprintf(buf, sizeof buf, "CD                 %.6f  (p(%s): %.4f -> %.4f)", v.values.at("cd"), category.c_str(),
                  v.details.at("cd_p_source"), v.details.at("cd_p_edited"));
    lines.push_back(buf);
  }
  if (v.details.count("fc2_sqdist")) {
    out["fc2_sqdist"] = v.details.at("fc2_sqdist");
    std::snprintf(buf, sizeof buf, "fc2 sq. distance   %.6f  (FPD's features, one pair)", v.details.at("fc2_sqdist"));
    lines.push_back(buf);
  }
  if (v.values.count("clip_sim")) {
    out["clip"] = {{"sim", v.values.at("clip_sim")}, {"dir", v.values.at("clip_dir")}, {"descriptive", in.descriptive},
                   {"general", metrics::general_prompt(category)}};
    std::snprintf(buf, sizeof buf, "CLIP-sim           %.6f  (\"%s\")", v.values.at("clip_sim"), in.descriptive.c_str());
    lines.push_back(buf);
    std::snprintf(buf, sizeof buf, "CLIP-dir           %.6f  (vs \"%s\")", v.values.at("clip_dir"),
                  metrics::general_prompt(category).c_str());
    lines.push_back(buf);
  }
  nlohmann::ordered_json skipped = nlohmann::ordered_json::object();
  for (const auto& m : eval::metric_names()) {
    std::string why = skipped_of(m);
    if (m == "fpd" && why.empty()) why = "FPD compares sets of shapes (run blendedpc eval); fc2_sqdist is the single-pair feature distance";
    if (m == "lgd" && !part_note.empty() && v.skipped.count("lgd")) why = part_note;
    if (!why.empty()) skipped[m] = why;
  }
  out["skipped"] = skipped;
  nlohmann::ordered_json protocol = nlohmann::ordered_json::object();
  for (const auto& m : eval::metric_names()) protocol[m] = eval::metric_protocol(m);
  out["protocol"] = protocol;

  if (o.json) {
    std::printf("%s\n", out.dump(2).c_str());
    return 0;
  }
  std::printf("source: %s (%lld points, %s frame)\nedited: %s (%lld points, %s frame)\n", o.source.c_str(),
              (long long)src_full.rows(), sframe.c_str(), o.edited.c_str(), (long long)edt_full.rows(), eframe.c_str());
  std::printf("compared at %lld / %lld points (%s)%s%s\n", (long long)v.points_source, (long long)v.points_edited,
              o.subsample.c_str(), category.empty() ? "" : ", category ", category.c_str());
  for (const auto& l : lines) std::printf("  %s\n", l.c_str());
  for (auto it = skipped.begin(); it != skipped.end(); ++it)
    std::printf("  skipped %-15s %s\n", it.key().c_str(), it.value().get<std::string>().c_str());
  return 0;
}

}  // namespace

void register_metrics(CLI::App& app, Context& ctx) {
  auto o = std::make_shared<MetricsOptions>();
  auto* sub = app.add_subcommand("metrics", "GD, l-GD, CD, FPD, CLIP-sim, CLIP-dir of an edit");
  sub->add_option("--source", o->source, "The input shape (any point-cloud file)")->required();
  sub->add_option("--edited", o->edited, "The edited shape")->required();
  sub->add_option("--mask", o->mask, "Edited-part mask: one 0/1 per source point, 1 = edited (.npy or text)");
  sub->add_option("--category", o->category, "Shape class (default: a class named in the source path)");
  sub->add_option("--prompt", o->prompt, "The edit's utterance (part, ChangeIt3D l-GD, CLIP prompts)");
  sub->add_option("--part", o->part, "The edited part (wins over the prompt)");
  sub->add_option("--frame", o->frame, "Frame of both clouds: shapetalk (Y up, as blendedpc edit writes) or pointe (Z up)")
      ->check(CLI::IsMember({"shapetalk", "pointe"}))
      ->capture_default_str();
  sub->add_option("--source-frame", o->source_frame, "Frame of the source (overrides --frame)")
      ->check(CLI::IsMember({"shapetalk", "pointe"}));
  sub->add_option("--edited-frame", o->edited_frame, "Frame of the edited cloud (overrides --frame)")
      ->check(CLI::IsMember({"shapetalk", "pointe"}));
  sub->add_option("--points", o->points, "Points compared per cloud")->capture_default_str();
  sub->add_option("--subsample", o->subsample, "fps (the paper), changeit3d (numpy choice, seed 2022) or none")
      ->check(CLI::IsMember({"fps", "changeit3d", "none"}))
      ->capture_default_str();
  sub->add_option("--seed", o->seed, "FPS start-point seed")->capture_default_str();
  sub->add_flag("--json", o->json, "Print JSON");
  add_models_option(sub, o->models);
  sub->footer("Examples:\n"
              "  blendedpc metrics --source chair.ply --edited out/edited.ply --category chair --prompt \"shorter legs\"\n"
              "  blendedpc metrics --source a.npz --edited b.ply --mask mask.npy --json\n");
  add_common_flags(sub, ctx);
  sub->callback([&ctx, o] { ctx.run = [o] { return run_metrics(*o); }; });
}

}  // namespace bpc::cli
