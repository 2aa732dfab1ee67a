#include "blendedpc/edit/pipeline.hpp"

#include "blendedpc/nn/ops.hpp"

#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <chrono>
#include <cmath>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <sstream>

#include "blendedpc/core/error.hpp"
#include "blendedpc/core/fileutil.hpp"
#include "blendedpc/edit/prepare.hpp"
#include "blendedpc/io/fps.hpp"
#include "blendedpc/io/frames.hpp"
#include "blendedpc/io/npy.hpp"
#include "blendedpc/io/read.hpp"
#include "blendedpc/io/zip.hpp"
#include "blendedpc/render/png.hpp"
#include "blendedpc/render/render.hpp"
#include "blendedpc/segment/kdtree.hpp"
#include "blendedpc/segment/parts.hpp"
#include "blendedpc/segment/segment.hpp"
#include "blendedpc/text/clip_text.hpp"
#include "blendedpc/text/tokenizer.hpp"

namespace bpc::edit {

namespace fs = std::filesystem;
using diffusion::NoiseRole;

// ------------------------------------------------------------------ noise

diffusion::SeededNoise& StageSeededNoise::stream(const NoiseRole& role) {
  std::string key = role.run + "/" + role.stage;
  for (auto& [k, s] : streams_)
    if (k == key) return *s;
  // FNV-1a of the key mixed into the seed (splitmix64 finaliser).
  uint64_t h = 1469598103934665603ull;
  for (unsigned char c : key) h = (h ^ c) * 1099511628211ull;
  uint64_t z = seed_ + 0x9e3779b97f4a7c15ull * (h | 1);
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
  z ^= z >> 31;
  streams_.emplace_back(key, std::make_unique<diffusion::SeededNoise>(z));
  return *streams_.back().second;
}

void StageSeededNoise::randn(float* out, size_t n, const NoiseRole& role) { stream(role).randn(out, n, role); }
void StageSeededNoise::skip(size_t n, const NoiseRole& role) { stream(role).skip(n, role); }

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
  // ShapeTalk: <root>/<class>/<dataset>/<model>.npz
  std::vector<std::string> parts;
  for (auto& e : p) parts.push_back(e.string());
  for (size_t i = parts.size(); i-- > 0;) {
    std::string w = parts[i];
    std::transform(w.begin(), w.end(), w.begin(), [](unsigned char c) { return char(std::tolower(c)); });
    for (auto& c : segment::all_categories())
      if (c.name == w && i + 2 < parts.size()) return c.name;
  }
  return "";
}

namespace {

double since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

fs::path require_model(const fs::path& dir, const std::string& name, const std::string& or_else = "") {
  fs::path p = dir / name;
  if (!fs::exists(p))
    throw InputError(p.string(), "model file not found (convert the released checkpoints with scripts/get-models.sh, "
                                 "or generate tiny test models with tools/make-tiny-weights --out " +
                                     dir.string() + or_else + ")");
  return p;
}

// Whitespace-separated integers, one per point.
std::vector<int64_t> read_int_list(const fs::path& p, const std::string& what) {
  std::string text = read_file_text(p);
  std::istringstream in(text);
  std::vector<int64_t> v;
  std::string tok;
  size_t line = 1;
  for (size_t i = 0; i < text.size();) {
    while (i < text.size() && std::isspace((unsigned char)text[i])) {
      if (text[i] == '\n') ++line;
      ++i;
    }
    if (i >= text.size()) break;
    size_t j = i;
    while (j < text.size() && !std::isspace((unsigned char)text[j])) ++j;
    tok = text.substr(i, j - i);
    char* end = nullptr;
    double d = std::strtod(tok.c_str(), &end);
    if (end != tok.c_str() + tok.size() || !std::isfinite(d) || d != std::floor(d))
      throw InputError(p.string(), "line " + std::to_string(line) + ": '" + tok + "' is not an integer " + what);
    v.push_back(int64_t(d));
    i = j;
  }
  if (v.empty()) throw InputError(p.string(), "no values: expected one " + what + " per point");
  return v;
}

// Values given per point of the input (mapped through the FPS indices) or per model point.
std::vector<int64_t> per_model_point(const std::vector<int64_t>& v, const Prepared& prep, const fs::path& p) {
  const size_t n_in = size_t(prep.source_points), n = prep.model_indices.size();
  if (v.size() == n) return v;
  if (v.size() == n_in) {
    std::vector<int64_t> r(n);
    for (size_t i = 0; i < n; ++i) r[i] = v[size_t(prep.model_indices[i])];
    return r;
  }
  throw InputError(p.string(), "has " + std::to_string(v.size()) + " values; expected one per input point (" +
                                   std::to_string(n_in) + ") or per sampled point (" + std::to_string(n) + ")");
}

io::PointCloud to_cloud(const std::vector<float>& chw, int n, const Prepared& prep, bool with_rgb) {
  io::PointCloud pc = output_to_point_cloud(chw, n, with_rgb);
  pc.coords = prep.to_source(pc.coords);
  return pc;
}

// Point-E-style NPZ: coords [N,3] and the R, G, B channels [N] (float32, 0..1).
void write_pointe_npz(const fs::path& path, const io::PointCloud& pc) {
  const int64_t n = pc.size();
  std::vector<io::ZipMember> m;
  std::vector<float> xyz(size_t(n) * 3);
  for (int64_t i = 0; i < n; ++i)
    for (int c = 0; c < 3; ++c) xyz[size_t(i) * 3 + c] = pc.coords(i, c);
  m.push_back({"coords.npy", io::encode_npy_f32(xyz.data(), {n, 3})});
  if (pc.has_rgb()) {
    const char* names[3] = {"R.npy", "G.npy", "B.npy"};
    for (int c = 0; c < 3; ++c) {
      std::vector<float> ch(static_cast<size_t>(n));
      for (int64_t i = 0; i < n; ++i) ch[size_t(i)] = pc.rgb(i, c);
      m.push_back({names[c], io::encode_npy_f32(ch.data(), {n})});
    }
  }
  auto bytes = io::write_zip_stored(m);
  write_file_atomically(path, bytes.data(), bytes.size());
}

std::string iso_time() {
  std::time_t t = std::time(nullptr);
  char b[32];
  std::strftime(b, sizeof b, "%Y-%m-%dT%H:%M:%SZ", std::gmtime(&t));
  return b;
}

}  // namespace

// ------------------------------------------------------------------ pipeline

PipelineSummary run_pipeline(const PipelineOptions& opt, const ProgressCallback& progress,
                             const std::function<void(const std::string&)>& info) {
  auto t_start = std::chrono::steady_clock::now();
  auto say = [&](const std::string& s) { if (info) info(s); };
  opt.edit.validate();
  if (opt.prompt.empty()) throw InputError("--prompt", "an edit prompt is required (e.g. \"shorter legs\")");
  if (opt.up != "y" && opt.up != "z") throw InputError("--up", "expected y or z, got '" + opt.up + "'");
  if (!opt.mask.empty() && !opt.labels.empty()) throw InputError("--mask", "give --mask or --labels, not both");

  PipelineSummary sum;
  // Category
  std::string category = opt.category.empty() ? category_from_path(opt.input) : opt.category;
  if (category.empty())
    throw InputError(opt.input.string(), "cannot tell the shape category from the path; pass --category (" +
                                             segment::segmentable_categories_list() + ")");
  const segment::Category& cat = segment::find_category(category);
  sum.category = cat.name;

  // Models
  const fs::path mdir = opt.models_dir;
  model::LoadOptions lo;
  lo.max_batch = 2;
  fs::path base_path = require_model(mdir, "inpaint-e-" + cat.name + ".safetensors");
  fs::path clip_path = require_model(mdir, "clip-vit-l14-text.safetensors");
  fs::path up_path;
  // The bundled demo model (scripts/train) has no upsampler: it runs with --no-upsample.
  if (opt.edit.upsample) up_path = require_model(mdir, "upsampler.safetensors", "; or pass --no-upsample");
  model::InpaintE base = model::InpaintE::load(base_path, lo);
  std::optional<model::Upsampler> up;
  if (opt.edit.upsample) {
    model::LoadOptions ul;
    ul.max_batch = 1;
    up.emplace(model::Upsampler::load(up_path, ul));
    if (up->config().cond_points != base.config().n_points)
      throw InputError(up_path.string(), "the upsampler is conditioned on " + std::to_string(up->config().cond_points) +
                                             " points but the base model makes " + std::to_string(base.config().n_points));
  }
  // The text tower is needed only for the two prompt vectors: it is released
  // (file unmapped) before sampling, so its pages do not add to the peak.
  auto clip_holder = std::make_unique<text::ClipTextEncoder>(weights::SafeTensorsFile::open(clip_path));
  text::ClipTextEncoder& clip = *clip_holder;
  std::string merges = clip.embedded_merges();
  if (merges.empty()) throw InputError(clip_path.string(), "has no embedded tokenizer merges (tensor 'bpe_merges'); re-convert it with scripts/convert.py clip");
  text::Tokenizer tok = text::Tokenizer::from_merges_text(merges, -1, clip_path.string());
  if (clip.config().vocab != tok.vocab_size())
    throw InputError(clip_path.string(), "token_embedding has " + std::to_string(clip.config().vocab) +
                                             " rows but the embedded merges give a vocabulary of " + std::to_string(tok.vocab_size()));
  const int n = base.config().n_points;

  // Input
  io::ReadOptions ro;
  ro.obj_samples = opt.obj_samples;
  ro.obj_seed = opt.seed;
  io::PointCloud cloud = io::read_point_cloud(opt.input, ro);
  InputFrame frame = detect_frame(opt.input, opt.up);
  Prepared prep = prepare_input(cloud, frame, n, io::fps_start_index(cloud.size(), opt.seed),
                                io::fps_start_index(std::min<int64_t>(cloud.size(), kFirstFpsPoints), opt.seed + 1));
  say("input: " + opt.input.string() + " (" + std::to_string(cloud.size()) + " points, " + frame_description(frame) +
      ") -> " + std::to_string(n) + " points");

  // Part and mask
  std::vector<int> part_idx;
  if (!opt.mask.empty()) {
    auto v = per_model_point(read_int_list(opt.mask, "0/1 mask value"), prep, opt.mask);
    for (size_t i = 0; i < v.size(); ++i) {
      if (v[i] != 0 && v[i] != 1)
        throw InputError(opt.mask.string(), "value " + std::to_string(v[i]) + " is not 0 or 1 (for part labels use --labels with --part)");
      if (v[i]) part_idx.push_back(int(i));
    }
    sum.part = opt.part.empty() ? "(mask)" : opt.part;
    sum.part_source = "--mask";
  } else {
    segment::PartChoice choice = segment::resolve_part(cat.name, opt.prompt, opt.part);
    sum.part = choice.part;
    sum.parts_mentioned = choice.mentioned;
    sum.part_source = choice.explicit_part ? "--part" : "prompt";
    std::vector<int> labels;
    if (!opt.labels.empty()) {
      auto v = per_model_point(read_int_list(opt.labels, "part label"), prep, opt.labels);
      for (auto x : v) {
        if (x < 0 || x >= cat.num_parts())
          throw InputError(opt.labels.string(), "label " + std::to_string(x) + " is outside the " + cat.name +
                                                    " table (0.." + std::to_string(cat.num_parts() - 1) + ": " + cat.parts_list() + ")");
        labels.push_back(int(x));
      }
    } else {
      auto seg_model = segment::load_segmenter(mdir, cat.name);
      labels = segment::segment_pointcloud(seg_model, cat.name, prep.model_coords).labels;
    }
    for (int i = 0; i < n; ++i)
      if (labels[size_t(i)] == choice.label) part_idx.push_back(i);
    std::string how = choice.explicit_part ? "from --part" : "from the prompt word '" + choice.word + "'";
    if (choice.mentioned.size() > 1) {
      std::string all;
      for (auto& m : choice.mentioned) all += (all.empty() ? "" : ", ") + m;
      how += "; the prompt names " + all + ": the first named wins";
    }
    say("part: " + choice.part + " (" + how + ")");
    if (part_idx.empty())
      throw InputError(opt.labels.empty() ? "segmentation" : opt.labels.string(),
                       "no point is labelled '" + choice.part + "': nothing to edit (pass --part or --mask)");
  }
  sum.points_masked = int(part_idx.size());
  sum.points_total = n;
  say("mask: " + std::to_string(part_idx.size()) + " of " + std::to_string(n) + " points to edit");

  // Text
  EditInputs in;
  in.full_guidance = prep.full_guidance;
  in.part_indices = part_idx;
  in.copy_text = text::l2_normalized(clip.encode(tok.tokenize(opt.copy_prompt, clip.config().context)));
  in.edit_text = text::l2_normalized(clip.encode(tok.tokenize(opt.prompt, clip.config().context)));
  clip_holder.reset();

  // Noise
  std::unique_ptr<diffusion::NoiseSource> noise;
  std::shared_ptr<diffusion::NoiseRecord> replay_record;
  if (!opt.noise_replay.empty()) {
    replay_record = std::make_shared<diffusion::NoiseRecord>(diffusion::NoiseRecord::load(opt.noise_replay));
    noise = std::make_unique<diffusion::ReplayNoise>(replay_record, diffusion::ReplayOrder::by_role);
  } else {
    noise = std::make_unique<StageSeededNoise>(opt.seed);
  }
  diffusion::NoiseRecord record;
  std::unique_ptr<diffusion::RecordingNoise> recorder;
  diffusion::NoiseSource* src = noise.get();
  if (!opt.noise_record.empty()) {
    recorder = std::make_unique<diffusion::RecordingNoise>(*noise, record);
    src = recorder.get();
  }

  EditResult r = run_edit({&base, up ? &*up : nullptr}, in, opt.edit, *src, progress);
  const int total = int(r.samples.size() / 6);

  // Post-processing (BlendedPC run_inference.py, its postprocess step): kept output points snap to their nearest input point.
  if (opt.postprocess) {
    // Which output points are "kept": base points by index; the upsampled ones
    // take the label of their nearest base point.
    std::vector<char> kept_base(size_t(n), 1);
    for (int i : part_idx) kept_base[size_t(i)] = 0;
    io::Coords out_pts(total, 3), base_pts(n, 3);
    for (int i = 0; i < total; ++i)
      for (int c = 0; c < 3; ++c) out_pts(i, c) = r.samples[size_t(c) * total + i];
    base_pts = out_pts.topRows(n);
    segment::KdTree3 base_tree(base_pts);
    segment::KdTree3 input_tree(prep.fps_coords);
    for (int i = 0; i < total; ++i) {
      const Eigen::Vector3f q = out_pts.row(i).transpose();
      int b = i < n ? i : base_tree.nearest(q);
      if (!kept_base[size_t(b)]) continue;
      int j = input_tree.nearest(q);
      for (int c = 0; c < 3; ++c) r.samples[size_t(c) * total + i] = prep.fps_coords(j, c);
    }
  }

  // Outputs: everything into a staging folder, then renamed into place.
  fs::path out = opt.out_dir.empty() ? fs::path("blendedpc-out") / (opt.input.stem().string() + "-" + prompt_slug(opt.prompt))
                                     : opt.out_dir;
  fs::path stage = out;
  stage += ".partial-" + std::to_string(::getpid());
  fs::remove_all(stage);
  fs::create_directories(stage);
  std::vector<std::string> files;
  auto put = [&](const std::string& name, const io::PointCloud& pc) {
    io::write_point_cloud(stage / (name + ".ply"), pc);
    files.push_back(name + ".ply");
    if (opt.npz) {
      write_pointe_npz(stage / (name + ".npz"), pc);
      files.push_back(name + ".npz");
    }
  };
  try {
    put("output", to_cloud(r.samples, total, prep, true));
    put("output_" + std::to_string(n), to_cloud(r.base, n, prep, true));
    // The copy pass: upsampled with --save-copy-4096, else its base stage (none for inpaint-only).
    const std::vector<float>& copy_chw = r.copy_samples.empty() ? r.copy_base : r.copy_samples;
    const int copy_n = int(copy_chw.size() / 6);
    if (!copy_chw.empty()) put("copy", to_cloud(copy_chw, copy_n, prep, true));
    auto paint_part = [&](io::PointCloud& pc) {  // kept grey, the edited part red
      pc.rgb = io::Colors::Constant(n, 3, 0.6f);
      for (int i : part_idx) pc.rgb.row(i) << 0.9f, 0.1f, 0.1f;
    };
    {
      io::PointCloud masked = to_cloud(prep.full_guidance, n, prep, false);
      paint_part(masked);
      masked.labels.assign(size_t(n), 0);
      for (int i : part_idx) masked.labels[size_t(i)] = 1;
      masked.label_names = {"kept", "edited"};
      put("masked", masked);
    }
    put("input_" + std::to_string(n), to_cloud(prep.full_guidance, n, prep, false));
    if (opt.render) {
      // In the model frame (Point-E's, Z up), which is what the renderer's camera expects.
      render::RenderOptions ro;
      ro.width = ro.height = opt.render_size;
      io::PointCloud input = output_to_point_cloud(prep.full_guidance, n, false);
      const render::Fit fit = render::fit_to_radius(input.coords, 0.4f);
      // rgb false: position colours (the models' RGB output is ~0 on colourless shapes).
      auto draw = [&](io::PointCloud pc, bool rgb) {
        render::apply_fit(pc.coords, fit);
        ro.use_rgb = rgb;
        return render::render_point_cloud(pc, ro);
      };
      auto save = [&](const std::string& name, const render::Image& im) {
        render::write_png(stage / (name + ".png"), im);
        files.push_back(name + ".png");
      };
      const render::Image in_png = draw(input, false);
      const render::Image out_png = draw(output_to_point_cloud(r.samples, total, false), false);
      save("input", in_png);
      if (!copy_chw.empty()) save("copy", draw(output_to_point_cloud(copy_chw, copy_n, false), false));
      io::PointCloud masked = input;
      paint_part(masked);
      save("masked", draw(masked, true));
      save("output", out_png);
      save("before_after", render::tile_images({in_png, out_png}));
    }
    if (!opt.noise_record.empty()) record.save(opt.noise_record);

    nlohmann::ordered_json meta;
    meta["tool"] = "blendedpc";
    meta["created"] = iso_time();
    meta["input"] = opt.input.string();
    meta["prompt"] = opt.prompt;
    meta["copy_prompt"] = opt.copy_prompt;
    meta["category"] = cat.name;
    meta["part"] = sum.part;
    meta["part_source"] = sum.part_source;
    meta["parts_mentioned"] = sum.parts_mentioned;
    meta["points"] = n;
    meta["points_edited"] = sum.points_masked;
    meta["t_r"] = opt.edit.t_r;
    meta["transition_step"] = r.transition_step;
    meta["steps"] = opt.edit.steps;
    meta["upsample_steps"] = opt.edit.upsample ? opt.edit.upsample_steps : 0;
    meta["guidance_scale"] = opt.edit.guidance_scale;
    meta["precision"] = nn::precision_name(nn::precision());
    meta["mode"] = mode_name(opt.edit.mode);
    if (opt.edit.mode == EditMode::repaint)
      meta["repaint"] = {{"jump", opt.edit.repaint_jump}, {"resample", opt.edit.repaint_resample}};
    meta["seed"] = opt.seed;
    meta["noise"] = opt.noise_replay.empty() ? "seeded (std::mt19937_64 per run/stage, Box-Muller)" : "replay " + opt.noise_replay.string();
    meta["postprocess"] = opt.postprocess;
    meta["frame"] = frame_description(frame);
    meta["normalization"] = {{"center", {prep.norm.center.x(), prep.norm.center.y(), prep.norm.center.z()}},
                             {"scale", prep.norm.scale}};
    nlohmann::ordered_json models;
    models["inpaint_e"] = {{"file", base_path.string()}, {"sha256", sha256_file(base_path)}};
    models["clip_text"] = {{"file", clip_path.string()}, {"sha256", sha256_file(clip_path)}};
    if (opt.edit.upsample) models["upsampler"] = {{"file", up_path.string()}, {"sha256", sha256_file(up_path)}};
    if (opt.mask.empty() && opt.labels.empty()) {
      fs::path sp = segment::segmenter_path(mdir, cat.name);
      models["pointnet_seg"] = {{"file", sp.string()}, {"sha256", sha256_file(sp)}};
    }
    meta["models"] = models;
    meta["denoiser_calls"] = {{"base", r.base_calls}, {"upsampler", r.upsampler_calls}};
    meta["seconds"] = {{"copy_pass", r.seconds_copy}, {"edit_pass", r.seconds_edit},
                       {"upsample", r.seconds_upsample}, {"total", since(t_start)}};
    meta["files"] = files;
    write_text_atomically(stage / "metadata.json", meta.dump(2) + "\n");
    files.push_back("metadata.json");
    fs::create_directories(out);
    for (auto& f : files) fs::rename(stage / f, out / f);
    fs::remove_all(stage);
  } catch (...) {
    std::error_code ec;
    fs::remove_all(stage, ec);
    throw;
  }
  sum.out_dir = out;
  sum.files = files;
  sum.seconds_total = since(t_start);
  return sum;
}

}  // namespace bpc::edit
