// The public API (blendedpc/blendedpc.hpp): thin wrappers over edit::EditSession,
// the readers/writers, segment::, model::mesh_from_cloud and metrics::, converting
// between the plain Cloud arrays and io::PointCloud.
#include "blendedpc/blendedpc.hpp"

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdlib>

#include <nlohmann/json.hpp>

#include "blendedpc/core/threads.hpp"
#include "blendedpc/diffusion/noise.hpp"
#include "blendedpc/edit/blended.hpp"
#include "blendedpc/edit/generate.hpp"
#include "blendedpc/edit/outputs.hpp"
#include "blendedpc/edit/prepare.hpp"
#include "blendedpc/edit/session.hpp"
#include "blendedpc/geometry/fps.hpp"
#include "blendedpc/geometry/frames.hpp"
#include "blendedpc/io/read.hpp"
#include "blendedpc/metrics/chamfer.hpp"
#include "blendedpc/metrics/lgd.hpp"
#include "blendedpc/metrics/sampling.hpp"
#include "blendedpc/model/pointe_base.hpp"
#include "blendedpc/model/sdf_mesh.hpp"
#include "blendedpc/model/upsampler.hpp"
#include "blendedpc/nn/kernel_path.hpp"
#include "blendedpc/nn/ops.hpp"
#include "blendedpc/segment/parts.hpp"
#include "blendedpc/segment/segment.hpp"

namespace blendedpc {

namespace fs = std::filesystem;
using Json = nlohmann::ordered_json;
namespace edit = bpc::edit;
namespace io = bpc::io;
namespace geometry = bpc::geometry;

Cancelled::Cancelled(const std::string& stage) : Error(stage, "cancelled") {}

std::string version() { return BLENDEDPC_API_VERSION; }

fs::path default_models_dir() {
  if (const char* e = std::getenv("BLENDEDPC_MODELS"); e && *e) return e;
  std::vector<fs::path> dirs;
  if (const char* x = std::getenv("XDG_DATA_HOME"); x && *x == '/')
    dirs.push_back(fs::path(x) / "blendedpc/models");
  else if (const char* h = std::getenv("HOME"); h && *h)
    dirs.push_back(fs::path(h) / ".local/share/blendedpc/models");
  dirs.push_back(BLENDEDPC_API_INSTALLED_MODELS);
  dirs.push_back(BLENDEDPC_API_SOURCE_MODELS);
  for (const auto& d : dirs) {
    std::error_code ec;
    if (fs::is_directory(d, ec)) return d;
  }
  return dirs.front();
}

void set_threads(int n) { bpc::set_num_threads(n); }

void set_precision(const std::string& p) {
  if (p == "fp32") bpc::nn::set_precision(bpc::nn::Precision::F32);
  else if (p == "bf16") bpc::nn::set_precision(bpc::nn::Precision::BF16);
  else throw InputError("precision", "expected fp32 or bf16, got '" + p + "'");
}

// ------------------------------------------------------------------ clouds

namespace {

io::Coords to_coords(std::span<const float> xyz, const std::string& what) {
  if (xyz.size() % 3 != 0)
    throw InputError(what, "has " + std::to_string(xyz.size()) + " values; expected N x 3 coordinates");
  const Eigen::Index n = Eigen::Index(xyz.size() / 3);
  io::Coords c(n, 3);
  for (Eigen::Index i = 0; i < n; ++i)
    for (int k = 0; k < 3; ++k) c(i, k) = xyz[size_t(i) * 3 + size_t(k)];
  return c;
}

io::PointCloud to_internal(const Cloud& in, const std::string& what) {
  io::PointCloud pc;
  pc.coords = to_coords(in.points, what);
  const int64_t n = pc.size();
  if (!in.rgb.empty()) {
    if (int64_t(in.rgb.size()) != n * 3)
      throw InputError(what, "has " + std::to_string(in.rgb.size() / 3) + " colours for " + std::to_string(n) +
                                 " points; expected one per point (or none)");
    pc.rgb.resize(n, 3);
    for (int64_t i = 0; i < n; ++i)
      for (int k = 0; k < 3; ++k) pc.rgb(i, k) = in.rgb[size_t(i) * 3 + size_t(k)];
  }
  pc.labels = in.labels;
  io::validate(pc, what);
  return pc;
}

Cloud to_public(const io::PointCloud& pc) {
  Cloud c;
  const int64_t n = pc.size();
  c.points.resize(size_t(n) * 3);
  for (int64_t i = 0; i < n; ++i)
    for (int k = 0; k < 3; ++k) c.points[size_t(i) * 3 + size_t(k)] = pc.coords(i, k);
  if (pc.has_rgb()) {
    c.rgb.resize(size_t(n) * 3);
    for (int64_t i = 0; i < n; ++i)
      for (int k = 0; k < 3; ++k) c.rgb[size_t(i) * 3 + size_t(k)] = pc.rgb(i, k);
  }
  c.labels = pc.labels;
  return c;
}

edit::InputFrame to_frame(Frame f) {
  switch (f) {
    case Frame::y_up: return edit::InputFrame::y_up;
    case Frame::z_up: return edit::InputFrame::z_up;
    case Frame::shapetalk: return edit::InputFrame::shapetalk_npz;
  }
  throw InputError("frame", "expected y_up, z_up or shapetalk");
}

edit::EditMode to_mode(Mode m) {
  switch (m) {
    case Mode::blend: return edit::EditMode::blend;
    case Mode::inpaint_only: return edit::EditMode::inpaint_only;
    case Mode::repaint: return edit::EditMode::repaint;
  }
  throw InputError("mode", "expected blend, inpaint-only or repaint");
}

}  // namespace

Cloud read_cloud(const fs::path& path, int obj_samples, uint64_t seed) {
  io::ReadOptions ro;
  ro.obj_samples = obj_samples;
  ro.obj_seed = seed;
  return to_public(io::read_point_cloud(path, ro));
}

void write_cloud(const fs::path& path, const Cloud& cloud, bool ascii) {
  io::WriteOptions wo;
  wo.ply_ascii = ascii;
  io::write_point_cloud(path, to_internal(cloud, path.string()), wo);
}

// ------------------------------------------------------------------ session

struct Session::Impl {
  explicit Impl(edit::SessionOptions o) : session(std::move(o)) {}
  edit::EditSession session;
  std::atomic<uint64_t> cancels{0};
  std::unique_ptr<bpc::model::InpaintE> text_base;      // generate(): Point-E's base40M-textvec
  std::unique_ptr<bpc::model::Upsampler> gen_upsampler;  // generate()'s upsampler

  // The library's progress callback for one call: reports, then stops the call
  // (Cancelled) when cancel() ran since the call began or the caller's poll says so.
  bpc::ProgressCallback progress_for(const RunOptions& run, uint64_t epoch) {
    return [this, &run, epoch](const bpc::ProgressEvent& ev) {
      if (cancels.load() != epoch || (run.cancelled && run.cancelled())) throw Cancelled(ev.stage);
      if (run.progress) run.progress(Progress{ev.stage, ev.step, ev.total});
    };
  }
  void check_cancel(const RunOptions& run, uint64_t epoch, const char* stage) {
    if (cancels.load() != epoch || (run.cancelled && run.cancelled())) throw Cancelled(stage);
  }

  edit::EditRequest request(const EditRequest& r) {
    edit::EditRequest q;
    q.prompt = r.prompt;
    q.copy_prompt = r.copy_prompt;
    q.parts = r.parts;
    if (!r.mask.empty()) q.mask = std::vector<int64_t>(r.mask.begin(), r.mask.end());
    if (!r.labels.empty()) q.labels = std::vector<int64_t>(r.labels.begin(), r.labels.end());
    q.mask_name = "mask";
    q.labels_name = "labels";
    q.seed = r.seed;
    q.postprocess = r.postprocess;
    q.edit.steps = r.steps;
    q.edit.t_r = r.t_r;
    q.edit.guidance_scale = r.guidance;
    q.edit.mode = to_mode(r.mode);
    q.edit.upsample = r.upsample;
    q.edit.upsample_steps = r.upsample_steps;
    q.edit.repaint_jump = r.repaint_jump;
    q.edit.repaint_resample = r.repaint_resample;
    return q;
  }

  EditResult run(const edit::InputShape& in, const EditRequest& r, const RunOptions& run) {
    const uint64_t epoch = cancels.load();
    check_cancel(run, epoch, "edit");
    if (r.prompt.empty()) throw InputError("prompt", "an edit prompt is required (e.g. \"shorter legs\")");
    const edit::EditRequest q = request(r);
    q.edit.validate();
    edit::PreparedShape shape = session.prepare(in, r.seed, r.category);
    check_cancel(run, epoch, "edit");
    edit::EditOutcome oc = session.run(shape, q, progress_for(run, epoch));
    return result(shape, q, oc);
  }

  EditResult result(const edit::PreparedShape& shape, const edit::EditRequest& q, const edit::EditOutcome& oc) {
    const edit::Prepared& prep = shape.prep;
    const edit::EditResult& r = oc.result;
    const int n = int(prep.model_indices.size());
    auto cloud_of = [&](const std::vector<float>& chw, bool rgb) {
      io::PointCloud pc = edit::output_to_point_cloud(chw, int(chw.size() / 6), rgb);
      pc.coords = prep.to_source(pc.coords);
      return to_public(pc);
    };
    EditResult out;
    out.output = cloud_of(r.samples, true);
    out.base = cloud_of(r.base, true);
    if (!r.copy_base.empty()) out.copy = cloud_of(r.copy_base, true);
    out.sampled = cloud_of(prep.full_guidance, false);
    out.mask.assign(size_t(n), 0);
    for (int i : oc.part_indices) out.mask[size_t(i)] = 1;
    out.sample_indices.assign(prep.model_indices.begin(), prep.model_indices.end());
    out.category = shape.category;
    out.category_rule = shape.category_rule;
    out.parts = oc.parts;
    out.part_source = oc.part_source;
    out.upsampled = oc.upsampled;
    out.upsample_note = oc.upsample_note;
    out.seconds = oc.seconds_total;

    // What write_edit_outputs records in metadata.json, less the files and the date.
    Json meta;
    meta["tool"] = "blendedpc";
    meta["version"] = version();
    meta.update(edit::edit_metadata(shape, q, oc, session));
    out.metadata_json = meta.dump();
    return out;
  }
};

namespace {
edit::SessionOptions internal_options(const SessionOptions& o) {
  bpc::nn::kernel_path();  // BLENDEDPC_KERNEL: an unknown path, or one this CPU lacks, is refused here
  // The thread setup the CLI makes at start-up (all cores unless set_threads ran;
  // OpenBLAS single-threaded inside our own decomposition), before any product runs.
  bpc::num_threads();
  edit::SessionOptions so;
  so.models_dir = o.models_dir.empty() ? default_models_dir() : o.models_dir;
  so.require_upsampler = o.require_upsampler;
  so.copy_cache_entries = o.copy_cache_entries;
  return so;
}
}  // namespace

Session::Session(SessionOptions options) : m_(std::make_unique<Impl>(internal_options(options))) {}
Session::Session(const fs::path& models_dir) : Session(SessionOptions{models_dir}) {}
Session::~Session() = default;
Session::Session(Session&&) noexcept = default;
Session& Session::operator=(Session&&) noexcept = default;

const fs::path& Session::models_dir() const { return m_->session.models_dir(); }
bool Session::has_upsampler() const { return m_->session.has_upsampler(); }
void Session::cancel() { m_->cancels.fetch_add(1); }

EditResult Session::edit(const Cloud& input, const EditRequest& req, const RunOptions& run) {
  edit::InputShape in;
  in.cloud = to_internal(input, "input");
  in.frame = to_frame(req.frame);
  in.read.up = req.frame == Frame::z_up ? "z" : "y";
  return m_->run(in, req, run);
}

EditResult Session::edit_file(const fs::path& input, const EditRequest& req, const RunOptions& run) {
  if (req.frame == Frame::shapetalk)
    throw InputError("frame", "a file's frame comes from its format (a ShapeTalk .npz); give y_up or z_up");
  edit::InputReadOptions ro;
  ro.up = req.frame == Frame::z_up ? "z" : "y";
  ro.seed = req.seed;
  return m_->run(edit::read_input_shape(input, ro), req, run);
}

std::vector<std::string> Session::part_names(const std::string& category) {
  return bpc::segment::segmentable_category(category).parts;
}

std::vector<int32_t> Session::segment(const Cloud& input, const std::string& category, Frame frame, uint64_t seed) {
  namespace seg = bpc::segment;
  constexpr int kSegmentPoints = 4096;  // as `blendedpc segment` (segment_pointcloud's num_points)
  const seg::Category& cat = seg::segmentable_category(category);
  if (frame == Frame::shapetalk) frame = Frame::y_up;  // the same axes; segmentation normalises the scale itself
  io::PointCloud cloud = to_internal(input, "input");
  seg::check_points(cloud.coords, "input");
  seg::Points pointe = frame == Frame::y_up ? geometry::shapetalk_to_pointe(cloud.coords) : cloud.coords;
  seg::Points to_segment = pointe;
  const bool subsampled = pointe.rows() > kSegmentPoints;
  if (subsampled) {
    auto idx = geometry::farthest_point_sample(pointe, kSegmentPoints, geometry::fps_start_index(pointe.rows(), seed));
    to_segment.resize(kSegmentPoints, 3);
    for (int i = 0; i < kSegmentPoints; ++i) to_segment.row(i) = pointe.row(idx[size_t(i)]);
  }
  auto model = seg::load_segmenter(models_dir(), cat.name);
  auto s = seg::segment_pointcloud(model, cat.name, to_segment);
  std::vector<int> labels = subsampled ? seg::transfer_labels(to_segment, s.labels, pointe) : s.labels;
  return {labels.begin(), labels.end()};
}

Mesh Session::mesh(const Cloud& input, Frame frame, int grid, const RunOptions& run) {
  const uint64_t epoch = m_->cancels.load();
  if (grid < 2 || grid > 512) throw InputError("grid", "expected 2..512 samples a side, got " + std::to_string(grid));
  io::PointCloud cloud = to_internal(input, "input");
  bpc::model::SdfModel& sdf = m_->session.sdf_model();
  // As `blendedpc mesh`: the edit's input preparation, FPS to the model's context.
  const edit::SdfContext sc = edit::sdf_context(cloud, to_frame(frame), sdf.config().n_ctx, "input");
  bpc::model::SdfGridOptions g;
  g.grid_size = grid;
  g.progress = m_->progress_for(run, epoch);
  bpc::geometry::Mesh m = bpc::model::mesh_from_cloud(sdf, sc.xyz, sc.rgb, g);
  edit::mesh_to_source(m, sc.prep);
  Mesh out;
  out.vertices = std::move(m.verts);
  out.faces = std::move(m.faces);
  out.rgb = std::move(m.rgb);
  return out;
}

Cloud Session::generate(const GenerateRequest& req, const RunOptions& run) {
  const uint64_t epoch = m_->cancels.load();
  // run_generate's checks and loading, with the models kept (edit/generate.cpp).
  if (req.prompt.empty()) throw InputError("prompt", "a text prompt is required (e.g. \"a red motorcycle\")");
  if (req.steps < 1 || req.upsample_steps < 1) throw InputError("steps", "expected at least 1 step");
  auto require = [&](const std::string& name, const std::string& how) {
    const fs::path p = models_dir() / name;
    if (!fs::exists(p)) throw InputError(p.string(), "model file not found" + how);
    return p;
  };
  if (!m_->text_base) {
    bpc::model::LoadOptions lo;
    lo.max_batch = 2;
    m_->text_base = std::make_unique<bpc::model::InpaintE>(bpc::model::load_pointe_base(
        require("pointe-base40m-textvec.safetensors", " (scripts/get-models.sh converts Point-E's base_40m_textvec.pt)"),
        lo));
  }
  if (req.upsample && !m_->gen_upsampler) {
    bpc::model::LoadOptions ul;
    ul.max_batch = 1;
    m_->gen_upsampler = std::make_unique<bpc::model::Upsampler>(
        bpc::model::Upsampler::load(require("upsampler.safetensors", "; or set upsample = false"), ul));
  }
  const std::vector<float>& text = m_->session.encode_prompt(req.prompt);
  if (int(text.size()) != m_->text_base->config().clip_dim)
    throw InputError("clip-vit-l14-text.safetensors", "embeds to " + std::to_string(text.size()) +
                                                          " values; the base model expects " +
                                                          std::to_string(m_->text_base->config().clip_dim));
  edit::TextToCloudOptions so;
  so.guidance_scale = req.guidance;
  so.steps = req.steps;
  so.upsample_steps = req.upsample_steps;
  bpc::diffusion::StageSeededNoise noise(req.seed);
  edit::TextToCloud r = edit::sample_text_to_cloud(*m_->text_base, req.upsample ? m_->gen_upsampler.get() : nullptr,
                                                   text, noise, so, m_->progress_for(run, epoch));
  // Point-E frame (Z up) -> ShapeTalk axes (Y up), same scale, as generate's output.ply.
  io::PointCloud pc = edit::output_to_point_cloud(r.samples, int(r.samples.size() / 6), true);
  pc.coords = geometry::pointe_to_shapetalk(pc.coords);
  return to_public(pc);
}

// ------------------------------------------------------------------ metrics

namespace {
std::vector<int> sample(const io::Coords& c, const MetricOptions& o) {
  if (o.points < 0) throw InputError("points", "must be at least 1 (or 0 for all points)");
  if (o.points == 0) {
    std::vector<int> all(size_t(c.rows()));
    for (size_t i = 0; i < all.size(); ++i) all[i] = int(i);
    return all;
  }
  return bpc::metrics::fps_downsample_indices(c, o.points, o.seed);
}

io::Coords metric_cloud(std::span<const float> xyz, const std::string& what) {
  io::PointCloud pc;
  pc.coords = to_coords(xyz, what);
  io::validate(pc, what);
  return pc.coords;
}
}  // namespace

float chamfer(std::span<const float> a, std::span<const float> b) {
  return bpc::metrics::chamfer_distance(metric_cloud(a, "a"), metric_cloud(b, "b"));
}

double gd(std::span<const float> source, std::span<const float> edited, const MetricOptions& o) {
  io::Coords s = metric_cloud(source, "source"), e = metric_cloud(edited, "edited");
  s = bpc::metrics::gather_rows(s, sample(s, o));
  e = bpc::metrics::gather_rows(e, sample(e, o));
  return double(bpc::metrics::chamfer_distance(s, e)) * 1000;
}

double lgd(std::span<const float> source, std::span<const float> edited, std::span<const int32_t> source_mask,
           const MetricOptions& o) {
  const io::Coords s_full = metric_cloud(source, "source"), e_full = metric_cloud(edited, "edited");
  if (int64_t(source_mask.size()) != s_full.rows())
    throw InputError("mask", "has " + std::to_string(source_mask.size()) + " values, expected one per source point (" +
                                 std::to_string(s_full.rows()) + ")");
  std::vector<int> m(source_mask.begin(), source_mask.end());
  for (int v : m)
    if (v != 0 && v != 1) throw InputError("mask", "value " + std::to_string(v) + " is not 0 or 1 (1 = in the edited part)");
  std::vector<int> me = e_full.rows() == s_full.rows() ? m : bpc::segment::transfer_labels(s_full, m, e_full);
  const auto is = sample(s_full, o), ie = sample(e_full, o);
  std::vector<int> ls(is.size()), le(ie.size());
  for (size_t i = 0; i < is.size(); ++i) ls[i] = m[size_t(is[i])];
  for (size_t i = 0; i < ie.size(); ++i) le[i] = me[size_t(ie[i])];
  auto r = bpc::metrics::chamfer_outside_parts(bpc::metrics::gather_rows(s_full, is), ls,
                                               bpc::metrics::gather_rows(e_full, ie), le, {1});
  if (std::isnan(r.chamfer)) throw InputError("mask", "every point of a cloud is in the edited part: no l-GD");
  return r.chamfer * 1000;
}

}  // namespace blendedpc
