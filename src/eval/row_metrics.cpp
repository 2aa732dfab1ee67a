// Per-row metrics with whatever models are present (row_metrics.hpp).
#include "blendedpc/eval/row_metrics.hpp"

#include <chrono>
#include <cmath>
#include <optional>

#include "blendedpc/core/error.hpp"
#include "blendedpc/geometry/frames.hpp"
#include "blendedpc/metrics/chamfer.hpp"
#include "blendedpc/metrics/clip_score.hpp"
#include "blendedpc/metrics/lgd.hpp"
#include "blendedpc/metrics/sampling.hpp"
#include "blendedpc/model/shape_classifier.hpp"
#include "blendedpc/segment/parts.hpp"
#include "blendedpc/segment/segment.hpp"

namespace bpc::eval {

namespace fs = std::filesystem;

const std::vector<std::string>& metric_names() {
  static const std::vector<std::string> v = {"clip_sim", "clip_dir", "gd", "cd", "fpd", "lgd", "lgd_changeit3d"};
  return v;
}

std::string metric_heading(const std::string& name) {
  if (name == "clip_sim") return "CLIP-Sim";
  if (name == "clip_dir") return "CLIP-Dir";
  if (name == "gd") return "GD";
  if (name == "cd") return "CD";
  if (name == "fpd") return "FPD";
  if (name == "lgd") return "l-GD";
  if (name == "lgd_changeit3d") return "l-GD (ChangeIt3D)";
  return name;
}

namespace {

double since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// A model loaded at most once: the loaded value, or why it could not be.
template <typename T>
struct Lazy {
  bool tried = false;
  std::optional<T> value;
  std::string why_not;
};

}  // namespace

struct RowMetrics::Models {
  std::map<std::string, Lazy<model::PointNetSeg>> segmenters;            // per category
  std::map<std::string, Lazy<model::PointNetSeg>> changeit3d_predictors;  // per class
  Lazy<model::ShapeClassifier> classifier;
  Lazy<std::shared_ptr<metrics::ClipScorer>> clip;
};

RowMetrics::RowMetrics(fs::path models_dir) : dir_(std::move(models_dir)), m_(std::make_unique<Models>()) {}
RowMetrics::~RowMetrics() = default;

namespace {

template <typename T, typename F>
Lazy<T>& load_once(Lazy<T>& slot, F&& load) {
  if (!slot.tried) {
    slot.tried = true;
    try {
      load(slot);
    } catch (const std::exception& e) {
      slot.value.reset();
      slot.why_not = e.what();
    }
  }
  return slot;
}

}  // namespace

RowMetricValues RowMetrics::compute(const RowMetricInputs& in) {
  if (!in.source || !in.edited) throw Error("RowMetrics", "source and edited clouds are required");
  RowMetricValues r;
  auto t0 = std::chrono::steady_clock::now();
  const io::Coords src = metrics::fps_downsample(*in.source, metrics::kMetricPoints, in.seed);
  const io::Coords out = metrics::fps_downsample(*in.edited, metrics::kMetricPoints, in.seed);
  r.seconds["fps"] = since(t0);

  // GD
  t0 = std::chrono::steady_clock::now();
  r.values["gd"] = double(metrics::chamfer_distance(src, out)) * 1000.0;
  r.seconds["gd"] = since(t0);

  const segment::Category& cat = segment::find_category(in.category);
  std::vector<int> part_labels;
  std::string part_names, unknown;
  for (auto& p : in.parts) {
    part_names += (part_names.empty() ? "'" : ", '") + p + "'";
    if (cat.label_of(p) < 0) unknown = p;
    part_labels.push_back(cat.label_of(p));
  }

  // The paper's l-GD.
  {
    auto& s = load_once(m_->segmenters[cat.name], [&](auto& slot) {
      slot.value.emplace(segment::load_segmenter(dir_, cat.name));
    });
    if (!s.value) {
      r.skipped["lgd"] = "no part segmenter: " + s.why_not;
    } else if (part_labels.empty()) {
      r.skipped["lgd"] = "no edited part";
    } else if (!unknown.empty()) {
      r.skipped["lgd"] = "part '" + unknown + "' is not in the " + cat.name + " table";
    } else {
      t0 = std::chrono::steady_clock::now();
      auto res = metrics::paper_lgd(*s.value, cat.name, part_labels, src, out);
      r.seconds["lgd"] = since(t0);
      if (std::isfinite(res.outside.chamfer))
        r.values["lgd"] = res.outside.chamfer * 1000.0;
      else
        r.skipped["lgd"] = "every point of the source or of the edit was segmented as " + part_names;
    }
  }

  // ChangeIt3D's l-GD (its own part predictors, its keyword rule on utterance_spelled).
  {
    auto& p = load_once(m_->changeit3d_predictors[cat.name], [&](auto& slot) {
      fs::path f = dir_ / ("changeit3d-partseg-" + cat.name + ".safetensors");
      if (!fs::exists(f)) throw InputError(f.string(), "not present (ChangeIt3D's best_seg_model_" + cat.name + ")");
      slot.value.emplace(segment::load_pointnet(f));
    });
    if (!p.value) {
      r.skipped["lgd_changeit3d"] = "no ChangeIt3D part predictor: " + p.why_not;
    } else {
      t0 = std::chrono::steady_clock::now();
      metrics::LgdPair pair;
      pair.a = src;
      pair.b = out;
      pair.parts_a = metrics::changeit3d_predict_parts(*p.value, src);
      pair.parts_b = metrics::changeit3d_predict_parts(*p.value, out);
      pair.sentence = in.sentence;
      auto cls = metrics::changeit3d_lgd_class(cat.name, {pair});
      r.seconds["lgd_changeit3d"] = since(t0);
      const auto& row = cls.rows.at(0);
      if (row.ignored)
        r.skipped["lgd_changeit3d"] = row.no_part_referred ? "ChangeIt3D ignores the row: the sentence refers to no part"
                                      : row.all_points_in_parts ? "ChangeIt3D ignores the row: every point is in the referred parts"
                                                                : "ChangeIt3D ignores the row: the referred parts are predicted in neither cloud";
      else
        r.values["lgd_changeit3d"] = row.masked_cd * 1000.0;
    }
  }

  // CD, and the FPD features.
  {
    auto& c = load_once(m_->classifier, [&](auto& slot) {
      fs::path f = model::shape_classifier_path(dir_);
      if (!fs::exists(f)) throw InputError(f.string(), "not present (ShapeTalk's PointNet shape classifier)");
      slot.value.emplace(model::ShapeClassifier::load(f));
    });
    if (!c.value) {
      r.skipped["cd"] = "no shape classifier: " + c.why_not;
      r.skipped["fpd"] = r.skipped["cd"];
    } else {
      t0 = std::chrono::steady_clock::now();
      auto os = c.value->classify(src);
      auto oe = c.value->classify(out);
      r.seconds["cd"] = since(t0);
      r.fc2_source.assign(os.feat_fc2.data(), os.feat_fc2.data() + os.feat_fc2.size());
      r.fc2_edited.assign(oe.feat_fc2.data(), oe.feat_fc2.data() + oe.feat_fc2.size());
      const int y = c.value->config().class_index(cat.name);
      if (y < 0)
        r.skipped["cd"] = "the classifier was not trained on '" + cat.name + "'";
      else
        r.values["cd"] = std::fabs(double(oe.probs[y]) - double(os.probs[y]));
    }
  }

  // CLIP-sim / CLIP-dir.
  {
    auto& c = load_once(m_->clip, [&](auto& slot) {
      metrics::ClipModelFiles files;
      fs::path both = dir_ / "clip-vit-b32.safetensors";
      fs::path vis = dir_ / "clip-vit-b32-vision.safetensors", txt = dir_ / "clip-vit-b32-text.safetensors";
      if (fs::exists(both)) {
        files.clip = both;
      } else if (fs::exists(vis) && fs::exists(txt)) {
        files.vision = vis;
        files.text = txt;
      } else {
        throw InputError(both.string(), "not present (nor " + vis.filename().string() + " + " + txt.filename().string() + ")");
      }
      slot.value.emplace(std::make_shared<metrics::ClipScorer>(metrics::ClipScorer::load(files)));
    });
    if (!c.value) {
      r.skipped["clip_sim"] = "no CLIP ViT-B/32: " + c.why_not;
      r.skipped["clip_dir"] = r.skipped["clip_sim"];
    } else {
      t0 = std::chrono::steady_clock::now();
      const metrics::ClipScorer& clip = **c.value;
      io::PointCloud pe_out, pe_in;
      pe_out.coords = geometry::shapetalk_to_pointe(*in.edited);
      // The source at the edited cloud's density, so both renders look alike.
      pe_in.coords = geometry::shapetalk_to_pointe(
          metrics::fps_downsample(*in.source, static_cast<int>(in.edited->rows()), in.seed));
      render::Image img_out = clip.render(pe_out), img_in = clip.render(pe_in);
      auto e_out = clip.image_embedding(img_out), e_in = clip.image_embedding(img_in);
      auto t_desc = clip.text_embedding(in.descriptive);
      auto t_gen = clip.text_embedding(metrics::general_prompt(cat.name));
      r.values["clip_sim"] = metrics::clip_sim(e_out, t_desc);
      r.values["clip_dir"] = metrics::clip_dir(e_in, e_out, t_desc, t_gen);
      r.seconds["clip"] = since(t0);
    }
  }
  return r;
}

}  // namespace bpc::eval
