#include "blendedpc/core/stopwatch.hpp"
#include "blendedpc/edit/session.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <list>
#include <sstream>

#include "blendedpc/core/error.hpp"
#include "blendedpc/core/fileutil.hpp"
#include "blendedpc/core/json.hpp"
#include "blendedpc/edit/postprocess.hpp"
#include "blendedpc/geometry/fps.hpp"
#include "blendedpc/geometry/frames.hpp"
#include "blendedpc/io/point_values.hpp"
#include "blendedpc/io/read.hpp"
#include "blendedpc/model/shape_classifier.hpp"
#include "blendedpc/nn/ops.hpp"
#include "blendedpc/segment/parts.hpp"
#include "blendedpc/segment/segment.hpp"
#include "blendedpc/model/clip_text.hpp"
#include "blendedpc/text/tokenizer.hpp"
#include "blendedpc/weights/safetensors.hpp"

namespace bpc::edit {

namespace fs = std::filesystem;
using Json = nlohmann::ordered_json;

namespace {

fs::path require_model(const fs::path& dir, const std::string& name, const std::string& or_else = "") {
  fs::path p = dir / name;
  if (!fs::exists(p))
    throw InputError(p.string(), "model file not found (convert the released checkpoints with scripts/get-models.sh, "
                                 "or generate tiny test models with tools/make-tiny-weights --out " +
                                     dir.string() + or_else + ")");
  return p;
}

// Shape classifiers a models folder may hold, in the order they are tried.
const char* const kClassifierFiles[] = {model::kShapeClassifierFile, "pointnet-cls-furniture.safetensors"};

}  // namespace

// ------------------------------------------------------------------ helpers

std::string prompt_slug(const std::string& prompt) {
  std::string s;
  for (unsigned char c : prompt) {
    if (std::isalnum(c)) s += char(std::tolower(c));
    else if (!s.empty() && s.back() != '-') s += '-';
    if (s.size() >= 48) break;
  }
  while (!s.empty() && s.back() == '-') s.pop_back();
  return s.empty() ? "edit" : s;
}

std::string category_from_path(const fs::path& p) {
  std::vector<std::string> names;
  for (auto& c : segment::all_categories()) names.push_back(c.name);
  return segment::category_named_by_path(p, names);
}

InputShape read_input_shape(const fs::path& path, const InputReadOptions& opt) {
  if (opt.up != "y" && opt.up != "z") throw InputError("--up", "expected y or z, got '" + opt.up + "'");
  InputShape in;
  fs::path file = path;
  fs::path meta_path;
  std::error_code ec;
  if (fs::is_directory(path, ec)) {
    meta_path = path / "metadata.json";
    file = path / "output.ply";
    if (!fs::exists(meta_path) || !fs::exists(file))
      throw InputError(path.string(), "is a directory, not an edit's output folder (expected metadata.json and output.ply in it)");
  } else if (fs::exists(path.parent_path() / "metadata.json", ec)) {
    meta_path = path.parent_path() / "metadata.json";
  }
  Json meta;
  if (!meta_path.empty()) {
    try {
      meta = parse_ordered_json(read_file_text(meta_path), meta_path.string(), "an edit's metadata");
    } catch (const InputError&) {
      meta = Json();  // not ours: the file beside it is read as a plain input
    }
    bool ours = meta.is_object() && meta.value("tool", "") == "blendedpc" && meta.contains("files");
    bool listed = false;
    if (ours)
      for (auto& f : meta["files"])
        if (f.is_string() && f.get<std::string>() == file.filename().string()) listed = true;
    if (!ours || !listed) {
      if (fs::is_directory(path, ec)) throw InputError(meta_path.string(), "is not a blendedpc edit's metadata");
      meta = Json();
    }
  }
  io::ReadOptions ro;
  ro.obj_samples = opt.obj_samples;
  ro.obj_seed = opt.seed;
  in.path = file;
  in.read = opt;
  in.cloud = io::read_point_cloud(file, ro);
  if (meta.is_object()) {
    // An earlier edit's output: its frame and scale, its category, its chain.
    const std::string where = meta_path.string();
    try {
      const std::string kind = meta.at("frame_kind").get<std::string>();
      if (kind == "shapetalk") in.frame = InputFrame::shapetalk_npz;
      else if (kind == "y_up") in.frame = InputFrame::y_up;
      else if (kind == "z_up") in.frame = InputFrame::z_up;
      else throw InputError(where, "frame_kind '" + kind + "' is not shapetalk, y_up or z_up");
      if (in.frame != InputFrame::shapetalk_npz) {
        geometry::Normalization n;
        auto c = meta.at("normalization").at("center");
        for (int k = 0; k < 3; ++k) n.center[k] = c.at(size_t(k)).get<float>();
        n.scale = meta.at("normalization").at("scale").get<float>();
        if (!std::isfinite(n.scale) || n.scale <= 0) throw InputError(where, "normalization.scale must be positive");
        in.fixed_normalization = n;
      }
      in.chained_category = meta.at("category").get<std::string>();
      if (meta.contains("chain") && meta["chain"].is_array()) in.chain = meta["chain"];
      in.chain.push_back({{"input", meta.value("input", "")},
                          {"prompt", meta.value("prompt", "")},
                          {"output", file.string()}});
    } catch (const nlohmann::json::exception& e) {
      throw InputError(where, std::string("an edit's metadata without its frame (frame_kind, normalization, "
                                          "category): ") + e.what());
    }
  } else {
    in.frame = detect_frame(file, opt.up);
  }
  return in;
}

io::PointCloud EditOutcome::output(const PreparedShape& s) const {
  const int total = int(result.samples.size() / 6);
  io::PointCloud pc = output_to_point_cloud(result.samples, total, true);
  pc.coords = s.prep.to_source(pc.coords);
  return pc;
}

// ------------------------------------------------------------------ session

struct EditSession::Impl {
  SessionOptions opt;
  SessionCounters counters;
  std::map<std::string, std::unique_ptr<model::InpaintE>> inpaint;  // by category
  std::unique_ptr<model::Upsampler> upsampler;
  bool upsampler_looked = false;
  std::unique_ptr<model::ClipTextEncoder> clip;
  std::unique_ptr<text::Tokenizer> tokenizer;
  fs::path clip_path;
  std::map<std::string, std::unique_ptr<model::PointNetSeg>> segmenters;
  std::unique_ptr<model::ShapeClassifier> classifier;
  fs::path classifier_path;
  bool classifier_looked = false;
  std::unique_ptr<model::SdfModel> sdf;
  std::map<std::string, std::string> hashes;  // path -> sha256
  std::map<std::string, std::vector<float>> prompts;
  std::list<std::pair<std::string, std::shared_ptr<const CopyPass>>> copies;  // most recent first
  int n_points = 0;

  fs::path inpaint_path(const std::string& category) const {
    return opt.models_dir / ("inpaint-e-" + category + ".safetensors");
  }
  model::InpaintE& inpaint_e(const std::string& category) {
    auto it = inpaint.find(category);
    if (it != inpaint.end()) return *it->second;
    model::LoadOptions lo;
    lo.max_batch = 2;
    auto m = std::make_unique<model::InpaintE>(
        model::InpaintE::load(require_model(opt.models_dir, "inpaint-e-" + category + ".safetensors"), lo));
    ++counters.model_loads;
    if (n_points == 0) n_points = m->config().n_points;
    return *inpaint.emplace(category, std::move(m)).first->second;
  }
  model::Upsampler* upsampler_model() {
    if (!upsampler_looked) {
      upsampler_looked = true;
      fs::path p = opt.models_dir / "upsampler.safetensors";
      if (fs::exists(p)) {
        model::LoadOptions ul;
        ul.max_batch = 1;
        upsampler = std::make_unique<model::Upsampler>(model::Upsampler::load(p, ul));
        ++counters.model_loads;
      } else if (opt.require_upsampler) {
        require_model(opt.models_dir, "upsampler.safetensors", "; or leave out --upsample");
      }
    }
    return upsampler.get();
  }
  void load_text() {
    if (clip) return;
    clip_path = require_model(opt.models_dir, "clip-vit-l14-text.safetensors");
    clip = std::make_unique<model::ClipTextEncoder>(weights::SafeTensorsFile::open(clip_path));
    ++counters.model_loads;
    std::string merges = clip->embedded_merges();
    if (merges.empty())
      throw InputError(clip_path.string(), "has no embedded tokenizer merges (tensor 'bpe_merges'); re-convert it with scripts/convert.py clip");
    tokenizer = std::make_unique<text::Tokenizer>(text::Tokenizer::from_merges_text(merges, -1, clip_path.string()));
    if (clip->config().vocab != tokenizer->vocab_size())
      throw InputError(clip_path.string(), "token_embedding has " + std::to_string(clip->config().vocab) +
                                               " rows but the embedded merges give a vocabulary of " +
                                               std::to_string(tokenizer->vocab_size()));
  }
  model::PointNetSeg& segmenter(const std::string& category) {
    auto it = segmenters.find(category);
    if (it != segmenters.end()) return *it->second;
    auto m = std::make_unique<model::PointNetSeg>(segment::load_segmenter(opt.models_dir, category));
    ++counters.model_loads;
    return *segmenters.emplace(category, std::move(m)).first->second;
  }
  model::ShapeClassifier* shape_classifier() {
    if (!classifier_looked) {
      classifier_looked = true;
      for (const char* name : kClassifierFiles) {
        fs::path p = opt.models_dir / name;
        if (fs::exists(p)) {
          classifier = std::make_unique<model::ShapeClassifier>(model::ShapeClassifier::load(p));
          classifier_path = p;
          ++counters.model_loads;
          break;
        }
      }
    }
    return classifier.get();
  }
  const std::string& hash(const fs::path& p) {
    auto it = hashes.find(p.string());
    if (it != hashes.end()) return it->second;
    return hashes.emplace(p.string(), sha256_file(p)).first->second;
  }
};

EditSession::EditSession(SessionOptions opt) : m_(std::make_unique<Impl>()) {
  m_->opt = std::move(opt);
  // A missing folder is reported by the first model file needed (require_model names it and how to get it).
  if (m_->opt.require_upsampler) m_->upsampler_model();
}

EditSession::~EditSession() = default;

const fs::path& EditSession::models_dir() const { return m_->opt.models_dir; }
int EditSession::model_points() const { return m_->n_points; }
bool EditSession::has_upsampler() const { return m_->upsampler_model() != nullptr; }
const SessionCounters& EditSession::counters() const { return m_->counters; }

PreparedShape EditSession::prepare(const InputShape& in, uint64_t seed, const std::string& explicit_category) {
  PreparedShape s;
  s.path = in.path;
  s.cloud = in.cloud;
  s.seed = seed;
  s.chain = in.chain;
  s.read = in.read;
  const std::string where = in.path.empty() ? std::string("input") : in.path.string();
  // Category
  if (!explicit_category.empty()) {
    s.category = segment::find_category(explicit_category).name;
    s.category_rule = "--category";
  } else if (!in.chained_category.empty()) {
    s.category = segment::find_category(in.chained_category).name;
    s.category_rule = "the earlier edit's metadata";
  } else if (std::string c = category_from_path(in.path); !c.empty()) {
    s.category = c;
    s.category_rule = "the path '" + in.path.string() + "'";
  } else if (model::ShapeClassifier* clf = m_->shape_classifier()) {
    // The classifier sees a ShapeTalk-frame cloud (it normalises it itself), FPS'd to 2048 points.
    io::Coords st = in.frame == InputFrame::z_up ? geometry::pointe_to_shapetalk(in.cloud.coords) : in.cloud.coords;
    const int k = int(std::min<int64_t>(st.rows(), 2048));
    auto idx = geometry::farthest_point_sample(st, k, geometry::fps_start_index(st.rows(), seed));
    io::Coords sub(k, 3);
    for (int i = 0; i < k; ++i) sub.row(i) = st.row(idx[size_t(i)]);
    auto out = clf->classify(sub);
    const auto& names = clf->config().class_names;
    // The most probable class BlendedPC can edit.
    int best = -1;
    for (int i = 0; i < int(out.probs.size()); ++i) {
      if (i >= int(names.size())) break;
      bool editable = false;
      for (auto& c : segment::all_categories()) editable |= c.name == names[size_t(i)] && c.has_segmenter;
      if (editable && (best < 0 || out.probs[i] > out.probs[best])) best = i;
    }
    if (best < 0)
      throw InputError(m_->classifier_path.string(), "names no category BlendedPC can edit; pass --category (" +
                                                         segment::segmentable_categories_list() + ")");
    s.category = names[size_t(best)];
    char buf[64];
    std::snprintf(buf, sizeof buf, " (p = %.2f)", double(out.probs[best]));
    s.category_rule = "the shape classifier " + m_->classifier_path.filename().string() + buf;
  } else {
    throw InputError(where, "cannot tell the shape category: the path names none and " + m_->opt.models_dir.string() +
                                " has no shape classifier (pointnet-cls-*.safetensors); pass --category (" +
                                segment::segmentable_categories_list() + ")");
  }
  segment::segmentable_category(s.category);
  // Frame and points
  const int n = m_->inpaint_e(s.category).config().n_points;
  s.prep = prepare_input(in.cloud, in.frame, n, geometry::fps_start_index(in.cloud.size(), seed),
                         geometry::fps_start_index(std::min<int64_t>(in.cloud.size(), kFirstFpsPoints), seed + 1),
                         in.fixed_normalization ? &*in.fixed_normalization : nullptr);
  s.points_hash = sha256_bytes(s.prep.full_guidance.data(), s.prep.full_guidance.size() * sizeof(float));
  return s;
}

const std::vector<int>& EditSession::segment(const PreparedShape& shape) {
  auto it = shape.segmentation.find(shape.category);
  if (it != shape.segmentation.end()) return it->second;
  auto& seg = m_->segmenter(shape.category);
  return shape.segmentation.emplace(shape.category, segment::segment_pointcloud(seg, shape.category, shape.prep.model_coords).labels)
      .first->second;
}

namespace {
// Values given per point of the input (mapped through the FPS indices) or per model point.
std::vector<int64_t> per_model_point(const std::vector<int64_t>& v, const Prepared& prep, const std::string& name) {
  const size_t n_in = size_t(prep.source_points), n = prep.model_indices.size();
  if (v.size() == n) return v;
  if (v.size() == n_in) {
    std::vector<int64_t> r(n);
    for (size_t i = 0; i < n; ++i) r[i] = v[size_t(prep.model_indices[i])];
    return r;
  }
  throw InputError(name, "has " + std::to_string(v.size()) + " values; expected one per input point (" +
                             std::to_string(n_in) + ") or per sampled point (" + std::to_string(n) + ")");
}
}  // namespace

EditSession::PartMask EditSession::resolve_part_mask(const PreparedShape& shape, const EditRequest& req) {
  const segment::Category& cat = segment::segmentable_category(shape.category);
  const int n = int(shape.prep.model_indices.size());
  PartMask pm;
  if (req.mask) {
    auto v = per_model_point(*req.mask, shape.prep, req.mask_name);
    for (size_t i = 0; i < v.size(); ++i) {
      if (v[i] != 0 && v[i] != 1)
        throw InputError(req.mask_name, "value " + std::to_string(v[i]) + " is not 0 or 1 (for part labels use --labels with --part)");
      if (v[i]) pm.indices.push_back(int(i));
    }
    pm.parts = req.parts.empty() ? std::vector<std::string>{"(mask)"} : req.parts;
    pm.source = "--mask";
    pm.how = "from " + req.mask_name;
  } else {
    std::vector<int> labels_wanted;
    if (!req.parts.empty()) {
      for (auto& p : req.parts) {
        segment::PartChoice c = segment::resolve_part(cat.name, req.prompt, p);
        if (std::find(pm.parts.begin(), pm.parts.end(), c.part) == pm.parts.end()) {
          pm.parts.push_back(c.part);
          labels_wanted.push_back(c.label);
        }
      }
      pm.source = "--part";
      pm.how = "from --part";
    } else {
      segment::PartChoice c = segment::resolve_part(cat.name, req.prompt, "");  // InputError when none is named
      pm.mentioned = c.mentioned;
      for (auto& p : c.mentioned) {
        pm.parts.push_back(p);
        labels_wanted.push_back(cat.label_of(p));
      }
      pm.source = "prompt";
      pm.how = "from the prompt word '" + c.word + "'";
      if (c.mentioned.size() > 1) pm.how = "the prompt names " + std::to_string(c.mentioned.size()) + " parts: all are masked";
    }
    std::vector<int> labels;
    if (req.labels) {
      auto v = per_model_point(*req.labels, shape.prep, req.labels_name);
      for (auto x : v) {
        if (x < 0 || x >= cat.num_parts())
          throw InputError(req.labels_name, "label " + std::to_string(x) + " is outside the " + cat.name + " table (0.." +
                                                std::to_string(cat.num_parts() - 1) + ": " + cat.parts_list() + ")");
        labels.push_back(int(x));
      }
      pm.how += "; labels from " + req.labels_name;
    } else {
      labels = segment(shape);
    }
    for (int i = 0; i < n; ++i)
      if (std::find(labels_wanted.begin(), labels_wanted.end(), labels[size_t(i)]) != labels_wanted.end())
        pm.indices.push_back(i);
    if (pm.indices.empty()) {
      std::string names;
      for (auto& p : pm.parts) names += (names.empty() ? "'" : ", '") + p + "'";
      throw InputError(req.labels ? req.labels_name : std::string("segmentation"),
                       "no point is labelled " + names + ": nothing to edit (pass --part or --mask)");
    }
  }
  if (pm.indices.empty()) throw InputError(req.mask_name, "the mask selects no point: nothing to edit");
  return pm;
}

const std::vector<float>& EditSession::encode_prompt(const std::string& text) {
  auto it = m_->prompts.find(text);
  if (it != m_->prompts.end()) return it->second;
  m_->load_text();
  auto v = model::l2_normalized(m_->clip->encode(m_->tokenizer->tokenize(text, m_->clip->config().context)));
  return m_->prompts.emplace(text, std::move(v)).first->second;
}

std::string EditSession::copy_key_json(const PreparedShape& shape, const EditRequest& req) {
  Json k;
  k["model"] = m_->hash(m_->inpaint_path(shape.category));
  k["points"] = shape.points_hash;
  k["copy_prompt"] = req.copy_prompt;
  k["guidance_scale"] = req.edit.guidance_scale;
  k["steps"] = req.edit.steps;
  k["noise"] = req.noise_replay.empty() ? "seed " + std::to_string(req.seed) : "replay " + m_->hash(req.noise_replay);
  k["precision"] = nn::precision_name(nn::precision());
  return k.dump();
}

std::string EditSession::copy_key(const PreparedShape& shape, const EditRequest& req) {
  const std::string j = copy_key_json(shape, req);
  return sha256_bytes(j.data(), j.size());
}

namespace {
std::unique_ptr<diffusion::NoiseSource> noise_for(const EditRequest& req) {
  if (!req.noise_replay.empty()) {
    auto rec = std::make_shared<diffusion::NoiseRecord>(diffusion::NoiseRecord::load(req.noise_replay));
    return std::make_unique<diffusion::ReplayNoise>(rec, diffusion::ReplayOrder::by_role);
  }
  return std::make_unique<diffusion::StageSeededNoise>(req.seed);
}
}  // namespace

std::shared_ptr<const CopyPass> EditSession::copy_pass(const PreparedShape& shape, const EditRequest& req,
                                                       const ProgressCallback& progress) {
  const std::string key = copy_key(shape, req);
  for (auto it = m_->copies.begin(); it != m_->copies.end(); ++it)
    if (it->first == key) {
      m_->copies.splice(m_->copies.begin(), m_->copies, it);
      ++m_->counters.copy_passes_reused;
      return it->second;
    }
  auto noise = noise_for(req);
  auto cp = std::make_shared<CopyPass>(run_copy_pass(m_->inpaint_e(shape.category), shape.prep.full_guidance,
                                                     encode_prompt(req.copy_prompt), req.edit, *noise, progress));
  ++m_->counters.copy_passes_run;
  m_->copies.emplace_front(key, cp);
  while (int(m_->copies.size()) > std::max(1, m_->opt.copy_cache_entries)) m_->copies.pop_back();
  return cp;
}

std::vector<float> EditSession::upsample(std::span<const float> base, const EditRequest& req,
                                         const ProgressCallback& progress, int64_t* calls) {
  model::Upsampler* up = m_->upsampler_model();
  if (!up) require_model(m_->opt.models_dir, "upsampler.safetensors");
  auto noise = noise_for(req);
  return edit::upsample(*up, base, "edit", *noise, req.edit.upsample_steps, progress, calls);
}

EditOutcome EditSession::run(const PreparedShape& shape, const EditRequest& req, const ProgressCallback& progress,
                             const std::function<void(const std::string&)>& info) {
  const auto t0 = std::chrono::steady_clock::now();
  auto say = [&](const std::string& s) { if (info) info(s); };
  req.edit.validate();
  if (req.prompt.empty()) throw InputError("--prompt", "an edit prompt is required (e.g. \"shorter legs\")");
  if (req.mask && req.labels) throw InputError("--mask", "give --mask or --labels, not both");

  EditOutcome out;
  PartMask pm = resolve_part_mask(shape, req);
  out.part_indices = pm.indices;
  out.parts = pm.parts;
  out.parts_mentioned = pm.mentioned;
  out.part_source = pm.source;
  out.part_how = pm.how;
  std::string names;
  for (auto& p : pm.parts) names += (names.empty() ? "" : ", ") + p;
  say("part: " + names + " (" + pm.how + "); " + std::to_string(pm.indices.size()) + " of " +
      std::to_string(shape.prep.model_indices.size()) + " points to edit");

  EditOptions eo = req.edit;
  if (eo.upsample && !m_->upsampler_model()) {
    eo.upsample = false;
    eo.upsample_copy = false;
    out.upsample_note = "no upsampler.safetensors in " + m_->opt.models_dir.string() + ": the edit stays at the base stage's " +
                        std::to_string(shape.prep.model_indices.size()) + " points";
    say(out.upsample_note);
  }
  out.upsampled = eo.upsample;

  EditInputs in;
  in.full_guidance = shape.prep.full_guidance;
  in.part_indices = pm.indices;
  in.copy_text = encode_prompt(req.copy_prompt);
  in.edit_text = encode_prompt(req.prompt);

  model::InpaintE& base = m_->inpaint_e(shape.category);
  bool copy_reused = false;
  if (eo.mode != EditMode::inpaint_only) {
    out.copy_key = copy_key(shape, req);
    const int ran_before = m_->counters.copy_passes_run;
    out.copy = req.reuse_copy.empty() ? copy_pass(shape, req, progress) : load_copy_pass(req.reuse_copy, shape, req);
    copy_reused = m_->counters.copy_passes_run == ran_before;
  }
  auto noise = noise_for(req);
  diffusion::NoiseRecord record;
  std::unique_ptr<diffusion::RecordingNoise> recorder;
  diffusion::NoiseSource* src = noise.get();
  if (req.record_noise) {
    if (out.copy) record.draws = out.copy->noise->draws;  // the copy pass draws first, as in one run
    recorder = std::make_unique<diffusion::RecordingNoise>(*noise, record);
    src = recorder.get();
  }
  out.result = run_edit({&base, m_->upsampler_model()}, in, eo, *src, progress, out.copy.get());
  out.result.copy_reused = copy_reused;
  if (req.postprocess) postprocess(shape, out);
  if (req.record_noise) out.noise_record = std::move(record);
  out.seconds_total = seconds_since(t0);
  return out;
}

void EditSession::postprocess(const PreparedShape& shape, EditOutcome& out) {
  const int total = int(out.result.samples.size() / 6), n = int(shape.prep.model_indices.size());
  io::Coords pts(total, 3);
  for (int i = 0; i < total; ++i)
    for (int c = 0; c < 3; ++c) pts(i, c) = out.result.samples[size_t(c) * total + i];
  std::vector<char> kept(size_t(total), 0);
  if (out.part_source == "--mask") {
    // No part names to segment for: base points by the mask, upsampled ones by their nearest base point.
    kept = kept_by_base_mask(pts, n, out.part_indices);
  } else {
    // run_inference.py postprocess_blending: segment the output, keep the points outside the part.
    const segment::Category& cat = segment::segmentable_category(shape.category);
    std::vector<int> labels = segment::segment_pointcloud(m_->segmenter(shape.category), cat.name, pts).labels;
    std::vector<int> part_labels;
    for (auto& p : out.parts) part_labels.push_back(cat.label_of(p));
    for (int i = 0; i < total; ++i)
      kept[size_t(i)] = std::find(part_labels.begin(), part_labels.end(), labels[size_t(i)]) == part_labels.end();
  }
  snap_to_nearest(pts, kept, shape.prep.fps_coords);
  for (int i = 0; i < total; ++i)
    for (int c = 0; c < 3; ++c) out.result.samples[size_t(c) * total + i] = pts(i, c);
}

model::SdfModel& EditSession::sdf_model() {
  if (!m_->sdf) {
    fs::path p = m_->opt.models_dir / "sdf.safetensors";
    if (!fs::exists(p))
      throw InputError(p.string(), "SDF model not found, needed for --mesh (scripts/get-models.sh converts Point-E's sdf.pt)");
    m_->sdf = std::make_unique<model::SdfModel>(model::SdfModel::load(p));
    ++m_->counters.model_loads;
  }
  return *m_->sdf;
}

Json EditSession::model_files(const std::string& category, bool upsampled, bool segmented) {
  Json models;
  auto add = [&](const char* name, const fs::path& p) { models[name] = {{"file", p.string()}, {"sha256", m_->hash(p)}}; };
  add("inpaint_e", m_->inpaint_path(category));
  if (m_->clip) add("clip_text", m_->clip_path);
  if (upsampled) add("upsampler", m_->opt.models_dir / "upsampler.safetensors");
  if (segmented) add("pointnet_seg", segment::segmenter_path(m_->opt.models_dir, category));
  if (m_->classifier) add("pointnet_cls", m_->classifier_path);
  if (m_->sdf) add("sdf", m_->opt.models_dir / "sdf.safetensors");
  return models;
}

// ------------------------------------------------------------------ copy-pass files

void EditSession::save_copy_pass(const fs::path& file, const PreparedShape& shape, const EditRequest& req,
                                 const CopyPass& cp) {
  weights::SafeTensorsWriter w;
  std::vector<float> traj;
  traj.reserve(size_t(cp.steps) * 6 * cp.points);
  for (auto& t : cp.trajectory) traj.insert(traj.end(), t.begin(), t.end());
  w.add_f32("trajectory", {cp.steps, 6, cp.points}, traj.data());
  w.add_f32("base", {6, cp.points}, cp.base.data());
  nlohmann::json draws = cp.noise->add_tensors(w, file.string());
  w.set_metadata("format", "blendedpc");
  w.set_metadata("kind", "copy-pass");
  w.set_metadata("key", copy_key_json(shape, req));
  w.set_metadata("draws", draws.dump());
  w.set_metadata("calls", std::to_string(cp.calls));
  w.write(file);
}

std::shared_ptr<const CopyPass> EditSession::load_copy_pass(const fs::path& file, const PreparedShape& shape,
                                                            const EditRequest& req) {
  auto f = weights::SafeTensorsFile::open(file);
  if (f->kind() != "copy-pass")
    throw InputError(file.string(), "is not a copy-pass file (kind '" + f->kind() + "'; write one with --save-copy)");
  auto it = f->metadata().find("key");
  if (it == f->metadata().end()) throw InputError(file.string(), "has no copy-pass key");
  const Json want = Json::parse(copy_key_json(shape, req));
  Json have;
  have = parse_ordered_json(it->second, file.string(), "the copy-pass key");
  if (have != want) {
    std::string diff;
    for (auto& [k, v] : want.items())
      if (!have.contains(k) || have[k] != v) diff += (diff.empty() ? "" : ", ") + k;
    throw InputError(file.string(), "was saved for another copy pass (it differs in: " + diff +
                                        "); rerun without --reuse-copy, or with the input and options it was saved with");
  }
  auto cp = std::make_shared<CopyPass>();
  cp->steps = req.edit.steps;
  cp->points = int(shape.prep.model_indices.size());
  auto traj = f->floats("trajectory", {cp->steps, 6, cp->points});
  cp->trajectory.resize(size_t(cp->steps));
  const size_t sz = size_t(6) * cp->points;
  for (int i = 0; i < cp->steps; ++i) cp->trajectory[size_t(i)].assign(traj.data + i * sz, traj.data + (i + 1) * sz);
  auto b = f->floats("base", {6, cp->points});
  cp->base.assign(b.data, b.data + sz);
  cp->noise = std::make_shared<diffusion::NoiseRecord>(diffusion::NoiseRecord::load(file));
  auto c = f->metadata().find("calls");
  if (c != f->metadata().end()) cp->calls = std::atoll(c->second.c_str());
  ++m_->counters.copy_passes_reused;
  return cp;
}

}  // namespace bpc::edit
