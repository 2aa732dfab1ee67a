// The metrics of one edit, for `blendedpc metrics` and every eval row (row_metrics.hpp).
#include "blendedpc/eval/row_metrics.hpp"

#include <chrono>
#include <cmath>
#include <optional>

#include "blendedpc/core/error.hpp"
#include "blendedpc/core/stopwatch.hpp"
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
  static const std::vector<std::string> v = {"clip_sim", "clip_dir", "gd",           "cd",
                                             "fpd",      "lgd",      "gd_changeit3d", "lgd_changeit3d"};
  return v;
}

std::string metric_heading(const std::string& name) {
  if (name == "clip_sim") return "CLIP-Sim";
  if (name == "clip_dir") return "CLIP-Dir";
  if (name == "gd") return "GD";
  if (name == "cd") return "CD";
  if (name == "fpd") return "FPD";
  if (name == "lgd") return "l-GD";
  if (name == "gd_changeit3d") return "GD (ChangeIt3D)";
  if (name == "lgd_changeit3d") return "l-GD (ChangeIt3D)";
  return name;
}

std::string metric_protocol(const std::string& name) {
  const std::string c3d = "ChangeIt3D: evaluate_change_it_3d.py uniform_subsample to 2048 (seed 2022)";
  if (name == "gd_changeit3d") return c3d;
  if (name == "lgd_changeit3d") return c3d + ", all_metrics.py Test-6 with its part predictor and keyword rule";
  if (name == "clip_sim" || name == "clip_dir") return "BlendedPC: renders of the full clouds";
  if (name == "fpd") return "BlendedPC: FPS to 2048; per class over the classifier's fc2 features, overall weighted by class size";
  if (name == "lgd") return "BlendedPC: FPS to 2048, the edited part by BlendedPC's segmenter (or --mask)";
  return "BlendedPC: FPS to 2048";
}

Subsample parse_subsample(const std::string& name) {
  if (name == "fps") return Subsample::fps;
  if (name == "changeit3d") return Subsample::changeit3d;
  if (name == "none") return Subsample::none;
  throw InputError("--subsample " + name, "expected fps, changeit3d or none");
}

ChangeIt3dSubsample changeit3d_subsample(int64_t source_points, int64_t edited_points, int64_t n) {
  ChangeIt3dSubsample s;
  // pc_loader_from_npz(n_samples=n, random_seed=2022) for every source.
  s.source = metrics::uniform_subsample_indices(source_points, n, metrics::kChangeIt3dSeed);
  // "if transformed_shapes.shape[-2] != args.n_sample_points": only then subsampled.
  if (edited_points != n) {
    s.edited = metrics::uniform_subsample_indices(edited_points, n, metrics::kChangeIt3dSeed);
  } else {
    s.edited.resize(size_t(n));
    for (int64_t i = 0; i < n; ++i) s.edited[size_t(i)] = i;
  }
  return s;
}

namespace {

// A model loaded at most once: the loaded value, or why it could not be.
template <typename T>
struct Lazy {
  bool tried = false;
  std::optional<T> value;
  std::string why_not;
};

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

std::vector<int> paper_indices(const io::Coords& c, const RowMetricInputs& in) {
  std::vector<int> idx;
  switch (in.subsample) {
    case Subsample::fps:
      return metrics::fps_downsample_indices(c, in.points, in.seed);
    case Subsample::changeit3d:
      for (int64_t i : metrics::uniform_subsample_indices(c.rows(), in.points)) idx.push_back(int(i));
      return idx;
    case Subsample::none:
      for (int i = 0; i < c.rows(); ++i) idx.push_back(i);
      return idx;
  }
  return idx;
}

template <typename T, typename Int>
std::vector<T> pick(const std::vector<T>& v, const std::vector<Int>& idx) {
  std::vector<T> out(idx.size());
  for (size_t i = 0; i < idx.size(); ++i) out[i] = v[size_t(idx[i])];
  return out;
}

const segment::Category* segmentable(const std::string& name) {
  for (const auto& c : segment::all_categories())
    if (c.name == name && c.has_segmenter) return &c;
  return nullptr;
}

}  // namespace

struct RowMetrics::Models {
  std::map<std::string, Lazy<model::PointNetSeg>> segmenters;            // per category
  std::map<std::string, Lazy<model::PointNetSeg>> changeit3d_predictors;  // per class
  Lazy<model::ShapeClassifier> classifier;
  Lazy<std::shared_ptr<metrics::ClipScorer>> clip;
};

RowMetrics::RowMetrics(fs::path models_dir) : dir_(std::move(models_dir)), m_(std::make_unique<Models>()) {}
RowMetrics::~RowMetrics() = default;

RowMetricValues RowMetrics::compute(const RowMetricInputs& in) {
  if (!in.source || !in.edited) throw Error("RowMetrics", "source and edited clouds are required");
  if (in.source->rows() < 1 || in.edited->rows() < 1) throw InputError("metrics", "a cloud has no points");
  if (in.points < 1) throw InputError("--points", "must be at least 1");
  RowMetricValues r;
  const std::string& category = in.category;
  const std::string no_class = "no shape class (give --category, or a path that names one)";

  // BlendedPC's protocol.
  auto t0 = std::chrono::steady_clock::now();
  const std::vector<int> idx_s = paper_indices(*in.source, in), idx_e = paper_indices(*in.edited, in);
  const io::Coords src = metrics::gather_rows(*in.source, idx_s), out = metrics::gather_rows(*in.edited, idx_e);
  r.points_source = src.rows();
  r.points_edited = out.rows();
  r.seconds["fps"] = seconds_since(t0);

  // GD
  t0 = std::chrono::steady_clock::now();
  const double gd = double(metrics::chamfer_distance(src, out));
  r.values["gd"] = gd * 1000.0;
  r.details["gd_chamfer"] = gd;
  r.seconds["gd"] = seconds_since(t0);

  // The paper's l-GD: labels from the mask, or from BlendedPC's segmenter.
  {
    std::vector<int> labels_s, labels_e, part_labels;
    if (in.source_mask) {
      const auto& m = *in.source_mask;
      if (int64_t(m.size()) != in.source->rows())
        throw InputError(in.mask_name, "has " + std::to_string(m.size()) + " values; expected one per source point (" +
                                           std::to_string(in.source->rows()) + ")");
      std::vector<int> mi(m.begin(), m.end());
      labels_s = pick(mi, idx_s);
      const std::vector<int> me =
          in.edited->rows() == in.source->rows() ? mi : segment::transfer_labels(*in.source, mi, *in.edited);
      labels_e = pick(me, idx_e);
      part_labels = {1};
      r.lgd_labels = in.mask_name;
    } else if (category.empty()) {
      r.skipped["lgd"] = no_class;
    } else if (const segment::Category* cat = segmentable(category); !cat) {
      r.skipped["lgd"] = "BlendedPC has no part segmenter for '" + category + "' (give a mask)";
    } else if (in.parts.empty()) {
      r.skipped["lgd"] = "no edited part (give the part, or a prompt that names one)";
    } else {
      std::string unknown;
      for (auto& p : in.parts) {
        if (cat->label_of(p) < 0) unknown = p;
        part_labels.push_back(cat->label_of(p));
      }
      auto& s = load_once(m_->segmenters[cat->name], [&](auto& slot) {
        slot.value.emplace(segment::load_segmenter(dir_, cat->name));
      });
      if (!unknown.empty()) {
        r.skipped["lgd"] = "part '" + unknown + "' is not in the " + cat->name + " table";
        part_labels.clear();
      } else if (!s.value) {
        r.skipped["lgd"] = "no part segmenter: " + s.why_not;
        part_labels.clear();
      } else {
        t0 = std::chrono::steady_clock::now();
        labels_s = segment::segment_pointcloud(*s.value, cat->name, geometry::shapetalk_to_pointe(src)).labels;
        labels_e = segment::segment_pointcloud(*s.value, cat->name, geometry::shapetalk_to_pointe(out)).labels;
        r.seconds["lgd"] = seconds_since(t0);
        r.lgd_labels = segment::segmenter_path(dir_, cat->name).filename().string();
      }
    }
    if (!part_labels.empty()) {
      auto lg = metrics::chamfer_outside_parts(src, labels_s, out, labels_e, part_labels);
      r.details["lgd_kept_source"] = lg.kept_a;
      r.details["lgd_kept_edited"] = lg.kept_b;
      if (std::isfinite(lg.chamfer))
        r.values["lgd"] = lg.chamfer * 1000.0;
      else
        r.skipped["lgd"] = "every point of the source or of the edit is in the edited part";
    }
  }

  // ChangeIt3D's protocol: GD and its l-GD.
  {
    t0 = std::chrono::steady_clock::now();
    const ChangeIt3dSubsample cs = changeit3d_subsample(in.source->rows(), in.edited->rows(), in.points);
    const io::Coords a = metrics::gather_rows(*in.source, cs.source), b = metrics::gather_rows(*in.edited, cs.edited);
    r.values["gd_changeit3d"] = double(metrics::chamfer_distance(a, b)) * 1000.0;
    r.seconds["gd_changeit3d"] = seconds_since(t0);
    if (category.empty()) {
      r.skipped["lgd_changeit3d"] = no_class;
    } else if (segment::changeit3d_part_names(category).empty()) {
      r.skipped["lgd_changeit3d"] = "ChangeIt3D has no part predictor for '" + category + "'";
    } else if (in.sentence.empty()) {
      r.skipped["lgd_changeit3d"] = "no sentence (ChangeIt3D finds the referred parts in the utterance)";
    } else {
      auto& p = load_once(m_->changeit3d_predictors[category], [&](auto& slot) {
        fs::path f = dir_ / ("changeit3d-partseg-" + category + ".safetensors");
        if (!fs::exists(f))
          throw InputError(f.string(), "not present (scripts/convert.py changeit3d-partseg best_seg_model_" + category +
                                           ".pth)");
        slot.value.emplace(segment::load_pointnet(f));
        if (slot.value->k() != int(segment::changeit3d_part_names(category).size()))
          throw InputError(f.string(), "has " + std::to_string(slot.value->k()) + " part labels; ChangeIt3D's " +
                                           category + " predictor has " +
                                           std::to_string(segment::changeit3d_part_names(category).size()));
      });
      if (!p.value) {
        r.skipped["lgd_changeit3d"] = "no ChangeIt3D part predictor: " + p.why_not;
      } else {
        t0 = std::chrono::steady_clock::now();
        metrics::LgdPair pair;
        pair.a = a;
        pair.b = b;
        pair.parts_a = metrics::changeit3d_predict_parts(*p.value, a);
        pair.parts_b = metrics::changeit3d_predict_parts(*p.value, b);
        pair.sentence = in.sentence;
        auto cls = metrics::changeit3d_lgd_class(category, {pair});
        r.seconds["lgd_changeit3d"] = seconds_since(t0);
        const auto& row = cls.rows.at(0);
        r.referred_changeit3d = row.referred;
        if (row.ignored)
          r.skipped["lgd_changeit3d"] =
              row.no_part_referred      ? "ChangeIt3D ignores the row: its keyword rule finds no part in the sentence"
              : row.all_points_in_parts ? "ChangeIt3D ignores the row: every point is in the referred parts"
                                        : "ChangeIt3D ignores the row: the referred parts are predicted in neither cloud";
        else
          r.values["lgd_changeit3d"] = row.masked_cd * 1000.0;
      }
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
      r.seconds["cd"] = seconds_since(t0);
      r.fc2_source.assign(os.feat_fc2.data(), os.feat_fc2.data() + os.feat_fc2.size());
      r.fc2_edited.assign(oe.feat_fc2.data(), oe.feat_fc2.data() + oe.feat_fc2.size());
      r.details["fc2_sqdist"] = (os.feat_fc2 - oe.feat_fc2).squaredNorm();
      const int y = category.empty() ? -1 : c.value->config().class_index(category);
      if (category.empty()) {
        r.skipped["cd"] = no_class;
      } else if (y < 0) {
        r.skipped["cd"] = "the classifier was not trained on '" + category + "'";
      } else {
        r.values["cd"] = std::fabs(double(oe.probs[y]) - double(os.probs[y]));
        r.details["cd_p_source"] = os.probs[y];
        r.details["cd_p_edited"] = oe.probs[y];
      }
    }
  }

  // CLIP-sim / CLIP-dir.
  if (in.descriptive.empty() || category.empty()) {
    r.skipped["clip_sim"] = "no prompt and class for the CLIP texts";
    r.skipped["clip_dir"] = r.skipped["clip_sim"];
  } else {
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
      auto t_gen = clip.text_embedding(metrics::general_prompt(category));
      r.values["clip_sim"] = metrics::clip_sim(e_out, t_desc);
      r.values["clip_dir"] = metrics::clip_dir(e_in, e_out, t_desc, t_gen);
      r.seconds["clip"] = seconds_since(t0);
    }
  }
  return r;
}

}  // namespace bpc::eval
