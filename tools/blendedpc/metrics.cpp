// blendedpc metrics --source A --edited B [--mask M] [--category C] [--prompt TEXT] [--part P]
//                   [--frame shapetalk|pointe] [--points 2048] [--subsample fps|changeit3d|none]
//                   [--json] [--models DIR]
// Every metric of one edit that the models present allow, and why the others
// were skipped:
//   GD            always (ChangeIt3D Chamfer, x1000);
//   l-GD (paper)  with --mask, or with <models>/pointnet-seg-<category>.safetensors and a part
//                 (--part, or the prompt's part);
//   l-GD (ChangeIt3D) with the segmenter and a prompt (ChangeIt3D's referred-parts rule and ignore rules);
//   CD            with <models>/pointnet-cls-shapetalk.safetensors (class distortion);
//   FPD           needs sets of shapes (blendedpc eval); one pair only reports the fc2 feature distance;
//   CLIP-sim/dir  with <models>/clip-vit-b32.safetensors and a prompt.
//
// Frames: metrics are computed in the ShapeTalk frame (Y up, unnormalised), as
// ChangeIt3D does. `blendedpc edit` writes its outputs in the input's frame, so the
// default --frame shapetalk fits a ShapeTalk source and its edit. Clouds in
// Point-E's frame (Z up; e.g. upstream BlendedPC's own saved outputs) take
// --frame pointe (or --source-frame / --edited-frame separately); they are mapped
// with (x, y, z) = (P_y, P_z, -P_x).
// Points: both clouds are brought to --points (2048) by FPS as the paper does
// (--subsample fps, FPS start from --seed), or by ChangeIt3D's loader subsample
// (numpy RandomState(2022).choice, --subsample changeit3d), or left as they are.
// --mask FILE: one value per point of the SOURCE file (.npy, or text: whitespace-
// separated numbers), nonzero = in the edited part. The edited cloud's points
// take the mask at the same index when it has as many points as the source
// (BlendedPC keeps point order), else the mask of their nearest source point.
#include <cmath>
#include <cstdio>
#include <fstream>
#include <memory>
#include <sstream>

#include "blendedpc/core/error.hpp"
#include "blendedpc/core/fileutil.hpp"
#include "blendedpc/geometry/frames.hpp"
#include "blendedpc/io/npy.hpp"
#include "blendedpc/io/read.hpp"
#include "blendedpc/metrics/chamfer.hpp"
#include "blendedpc/metrics/class_distortion.hpp"
#include "blendedpc/io/point_values.hpp"
#include "blendedpc/metrics/clip_score.hpp"
#include "blendedpc/metrics/fpd.hpp"
#include "blendedpc/metrics/lgd.hpp"
#include "blendedpc/metrics/sampling.hpp"
#include "blendedpc/model/shape_classifier.hpp"
#include "blendedpc/segment/parts.hpp"
#include "blendedpc/segment/segment.hpp"
#include "cli.hpp"

namespace bpc::cli {

namespace {

constexpr const char* kClipFile = "clip-vit-b32.safetensors";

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

// The ShapeTalk class a path names (segment::category_named_by_path), or "".
std::string category_from_path(const std::filesystem::path& p) {
  return segment::category_named_by_path(p, model::shapetalk_classes());
}

// --mask: 0/1 per source point (io::read_point_values, the reader of edit --mask).
std::vector<int> read_mask(const std::filesystem::path& path, int64_t n) {
  std::vector<int64_t> v = io::read_point_ints(path, "0/1 mask value");
  if (static_cast<int64_t>(v.size()) != n)
    throw InputError(path.string(), "mask has " + std::to_string(v.size()) + " values, expected one per source point (" +
                                        std::to_string(n) + ")");
  std::vector<int> m(v.size());
  for (size_t i = 0; i < v.size(); ++i) {
    if (v[i] != 0 && v[i] != 1)
      throw InputError(path.string(), "value " + std::to_string(v[i]) + " is not 0 or 1 (1 = in the edited part)");
    m[i] = int(v[i]);
  }
  return m;
}

std::vector<int> subsample_indices(const io::Coords& c, const MetricsOptions& o) {
  if (o.subsample == "fps") return metrics::fps_downsample_indices(c, o.points, o.seed);
  std::vector<int> idx;
  if (o.subsample == "changeit3d") {
    // evaluate_change_it_3d.py: sources always go through the loader subsample;
    // an edited cloud only when its count differs (same call, so same rule here).
    for (int64_t i : metrics::uniform_subsample_indices(c.rows(), o.points)) idx.push_back(static_cast<int>(i));
    return idx;
  }
  if (o.subsample == "none") {
    for (int i = 0; i < c.rows(); ++i) idx.push_back(i);
    return idx;
  }
  throw InputError("--subsample " + o.subsample, "expected fps, changeit3d or none");
}

std::vector<int> pick(const std::vector<int>& v, const std::vector<int>& idx) {
  std::vector<int> out(idx.size());
  for (size_t i = 0; i < idx.size(); ++i) out[i] = v[idx[i]];
  return out;
}

int run_metrics(const MetricsOptions& o) {
  namespace fs = std::filesystem;
  const fs::path models = models_dir(o.models);
  const std::string sframe = o.source_frame.empty() ? o.frame : o.source_frame;
  const std::string eframe = o.edited_frame.empty() ? o.frame : o.edited_frame;
  if (o.points < 1) throw InputError("--points", "must be at least 1");

  io::PointCloud src_file = io::read_point_cloud(o.source), edt_file = io::read_point_cloud(o.edited);
  io::Coords src_full = to_shapetalk(src_file.coords, sframe, "--source-frame");
  io::Coords edt_full = to_shapetalk(edt_file.coords, eframe, "--edited-frame");
  std::string category = o.category.empty() ? category_from_path(o.source) : o.category;

  auto idx_s = subsample_indices(src_full, o), idx_e = subsample_indices(edt_full, o);
  io::Coords src = metrics::gather_rows(src_full, idx_s), edt = metrics::gather_rows(edt_full, idx_e);

  nlohmann::ordered_json out;
  out["source"] = o.source;
  out["edited"] = o.edited;
  out["category"] = category;
  out["points"] = {{"source", src.rows()}, {"edited", edt.rows()}, {"subsample", o.subsample}};
  nlohmann::ordered_json skipped = nlohmann::ordered_json::object();
  std::vector<std::string> lines;
  auto line = [&](const std::string& s) { lines.push_back(s); };
  char buf[512];

  // GD
  auto gd = metrics::chamfer(src, edt);
  out["gd"] = {{"score", metrics::round_score(gd.chamfer)}, {"x1000", double(gd.chamfer) * 1000}, {"chamfer", gd.chamfer}};
  std::snprintf(buf, sizeof buf, "GD                 %.3f   (Chamfer x1000 = %.6f)", metrics::round_score(gd.chamfer),
                double(gd.chamfer) * 1000);
  line(buf);

  // Part labels for l-GD: from --mask, or from the category's segmenter.
  bool segmentable = false;
  for (const auto& c : segment::all_categories()) segmentable |= c.name == category && c.has_segmenter;
  const fs::path seg_path = segmentable ? segment::segmenter_path(models, category) : fs::path();
  std::vector<int> labels_s, labels_e, part_labels;
  std::string label_source;
  if (!o.mask.empty()) {
    auto m = read_mask(o.mask, src_full.rows());
    labels_s = pick(m, idx_s);
    std::vector<int> me = edt_full.rows() == src_full.rows() ? m : segment::transfer_labels(src_full, m, edt_full);
    labels_e = pick(me, idx_e);
    part_labels = {1};
    label_source = "--mask";
  } else if (category.empty()) {
    skipped["lgd"] = "no --mask and no --category (none found in the source path)";
  } else if (!segmentable) {
    skipped["lgd"] = "no --mask, and BlendedPC has no part segmenter for '" + category + "'";
  } else if (!fs::exists(seg_path)) {
    skipped["lgd"] = "no --mask and no segmenter " + seg_path.string();
  } else {
    auto seg = segment::load_segmenter(models, category);
    labels_s = segment::segment_pointcloud(seg, category, geometry::shapetalk_to_pointe(src)).labels;
    labels_e = segment::segment_pointcloud(seg, category, geometry::shapetalk_to_pointe(edt)).labels;
    label_source = seg_path.string();
    if (!o.part.empty() || !o.prompt.empty()) {
      auto choice = segment::resolve_part(category, o.prompt, o.part);
      part_labels = {choice.label};
      out["part"] = choice.part;
    } else {
      skipped["lgd"] = "no --part and no --prompt to find the edited part";
    }
  }
  if (!part_labels.empty()) {
    auto lg = metrics::chamfer_outside_parts(src, labels_s, edt, labels_e, part_labels);
    if (std::isnan(lg.chamfer)) {
      skipped["lgd"] = "every point of a cloud is in the edited part";
    } else {
      out["lgd"] = {{"score", metrics::round_score(lg.chamfer)}, {"x1000", lg.chamfer * 1000},
                    {"kept_source", lg.kept_a}, {"kept_edited", lg.kept_b}, {"labels", label_source}};
      std::snprintf(buf, sizeof buf, "l-GD (paper)       %.3f   (outside the part; %d / %d points kept; labels: %s)",
                    metrics::round_score(lg.chamfer), lg.kept_a, lg.kept_b, label_source.c_str());
      line(buf);
    }
  }
  // ChangeIt3D's l-GD needs the sentence and predicted labels in its part order.
  if (o.mask.empty() && !labels_s.empty() && !o.prompt.empty()) {
    metrics::LgdPair p{src, edt, labels_s, labels_e, o.prompt};
    auto c = metrics::changeit3d_lgd_class(category, {p});
    const auto& row = c.rows[0];
    if (row.ignored) {
      skipped["lgd_changeit3d"] = row.no_part_referred ? "ChangeIt3D's keyword rule finds no part in the prompt (exact tokens, e.g. chair has no 'legs')"
                                  : row.all_points_in_parts ? "every point of a cloud is in the referred parts"
                                                            : "the referred parts are predicted in neither cloud";
    } else {
      out["lgd_changeit3d"] = {{"score", c.lgd_score}, {"x1000", c.lgd * 1000}, {"referred", row.referred}};
      std::snprintf(buf, sizeof buf, "l-GD (ChangeIt3D)  %.3f   (masked Chamfer x1000 = %.6f)", c.lgd_score, c.lgd * 1000);
      line(buf);
    }
  } else if (!o.mask.empty()) {
    skipped["lgd_changeit3d"] = "needs predicted part labels (a segmenter), not --mask";
  } else if (!skipped.contains("lgd")) {
    skipped["lgd_changeit3d"] = "needs --prompt (ChangeIt3D's referred-parts rule)";
  } else {
    skipped["lgd_changeit3d"] = skipped["lgd"];
  }

  // CD and the classifier features.
  const fs::path clf_path = model::shape_classifier_path(models);
  if (!fs::exists(clf_path)) {
    skipped["cd"] = "no classifier " + clf_path.string();
    skipped["fpd"] = skipped["cd"];
  } else {
    auto clf = model::ShapeClassifier::load(clf_path);
    auto os = clf.classify(src), oe = clf.classify(edt);
    Eigen::Index ps = 0, pe = 0;
    os.probs.maxCoeff(&ps);
    oe.probs.maxCoeff(&pe);
    out["classifier"] = {{"source_pred", clf.config().class_names.at(ps)}, {"edited_pred", clf.config().class_names.at(pe)}};
    if (category.empty()) {
      skipped["cd"] = "no --category (none found in the source path)";
    } else if (clf.config().class_index(category) < 0) {
      skipped["cd"] = "the classifier was not trained on class '" + category + "'";
    } else {
      auto cd = metrics::class_distortion({category}, {os.probs}, {oe.probs}, clf.config().class_names);
      const int y = clf.config().class_index(category);
      out["cd"] = {{"score", cd.score}, {"p_source", os.probs[y]}, {"p_edited", oe.probs[y]}};
      std::snprintf(buf, sizeof buf, "CD                 %.6f  (p(%s): %.4f -> %.4f)", cd.score, category.c_str(),
                    os.probs[y], oe.probs[y]);
      line(buf);
    }
    const double fc2 = (os.feat_fc2 - oe.feat_fc2).squaredNorm();
    out["fc2_sqdist"] = fc2;
    skipped["fpd"] = "FPD compares sets of shapes (needs >= 2 per set; run blendedpc eval); fc2_sqdist is the single-pair feature distance";
    std::snprintf(buf, sizeof buf, "fc2 sq. distance   %.6f  (FPD's features, one pair)", fc2);
    line(buf);
  }

  // CLIP-sim / CLIP-dir (the other half of the metrics module).
  const fs::path clip_path = models / kClipFile;
  if (!fs::exists(clip_path)) {
    skipped["clip"] = "no CLIP model " + clip_path.string();
  } else if (o.prompt.empty() || category.empty()) {
    skipped["clip"] = "needs --prompt and a category";
  } else {
    metrics::ClipModelFiles files;
    files.clip = clip_path;
    auto scorer = metrics::ClipScorer::load(files);
    io::PointCloud ps, pe;
    ps.coords = geometry::shapetalk_to_pointe(src_full);
    pe.coords = geometry::shapetalk_to_pointe(edt_full);
    auto img_s = scorer.render(ps), img_e = scorer.render(pe);
    const std::string descriptive = metrics::descriptive_prompt(o.prompt, category);
    const std::string general = metrics::general_prompt(category);
    const double sim = scorer.clip_sim(img_e, descriptive);
    const double dir = scorer.clip_dir(img_s, img_e, descriptive, general);
    out["clip"] = {{"sim", sim}, {"dir", dir}, {"descriptive", descriptive}, {"general", general}};
    std::snprintf(buf, sizeof buf, "CLIP-sim           %.6f  (\"%s\")", sim, descriptive.c_str());
    line(buf);
    std::snprintf(buf, sizeof buf, "CLIP-dir           %.6f  (vs \"%s\")", dir, general.c_str());
    line(buf);
  }
  out["skipped"] = skipped;

  if (o.json) {
    std::printf("%s\n", out.dump(2).c_str());
    return 0;
  }
  std::printf("source: %s (%lld points, %s frame)\nedited: %s (%lld points, %s frame)\n", o.source.c_str(),
              (long long)src_full.rows(), sframe.c_str(), o.edited.c_str(), (long long)edt_full.rows(), eframe.c_str());
  std::printf("compared at %lld / %lld points (%s)%s%s\n", (long long)src.rows(), (long long)edt.rows(),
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
  sub->add_option("--mask", o->mask, "Edited-part mask: one 0/1 per source point (.npy or text)");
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
