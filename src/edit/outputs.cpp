#include "blendedpc/core/stopwatch.hpp"
#include "blendedpc/edit/outputs.hpp"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <ctime>
#include <nlohmann/json.hpp>

#include "blendedpc/core/error.hpp"
#include "blendedpc/core/fileutil.hpp"
#include "blendedpc/core/json.hpp"
#include "blendedpc/geometry/fps.hpp"
#include "blendedpc/io/mesh_write.hpp"
#include "blendedpc/io/npy.hpp"
#include "blendedpc/model/sdf_mesh.hpp"
#include "blendedpc/io/read.hpp"
#include "blendedpc/io/zip.hpp"
#include "blendedpc/nn/ops.hpp"
#include "blendedpc/render/png.hpp"
#include "blendedpc/render/render.hpp"
#include "blendedpc/render/viewer.hpp"
#include "blendedpc/weights/safetensors.hpp"

namespace bpc::edit {

namespace fs = std::filesystem;
using Json = nlohmann::ordered_json;

namespace {

std::string iso_time() {
  std::time_t t = std::time(nullptr);
  char b[32];
  std::strftime(b, sizeof b, "%Y-%m-%dT%H:%M:%SZ", std::gmtime(&t));
  return b;
}

// An earlier blendedpc edit's output folder (its metadata.json says so).
bool is_edit_folder(const fs::path& dir) {
  std::error_code ec;
  const fs::path m = dir / "metadata.json";
  if (!fs::is_regular_file(m, ec)) return false;
  try {
    Json j = parse_ordered_json(read_file_text(m), m.string(), "an edit's metadata");
    return j.is_object() && j.value("tool", "").rfind("blendedpc", 0) == 0;  // an edit's or generate's
  } catch (...) {
    return false;
  }
}

io::PointCloud to_cloud(const std::vector<float>& chw, int n, const Prepared& prep, bool with_rgb) {
  io::PointCloud pc = output_to_point_cloud(chw, n, with_rgb);
  pc.coords = prep.to_source(pc.coords);
  return pc;
}

const char* frame_kind(InputFrame f) {
  switch (f) {
    case InputFrame::shapetalk_npz: return "shapetalk";
    case InputFrame::y_up: return "y_up";
    case InputFrame::z_up: return "z_up";
  }
  return "?";
}

// The edited cloud (model frame, [6, total] unscaled) meshed by the SDF model, in the input's frame.
geometry::Mesh edit_mesh(EditSession& session, const std::vector<float>& chw, int total, const Prepared& prep,
                         const OutputOptions& opt) {
  model::SdfModel& sdf = session.sdf_model();
  const int n_ctx = sdf.config().n_ctx;
  if (total < n_ctx)
    throw InputError("--mesh", "the SDF model's context is " + std::to_string(n_ctx) + " points; the edit has " +
                                   std::to_string(total) + " (an upsampler makes more)");
  io::PointCloud pc = output_to_point_cloud(chw, total, true);
  if (total > n_ctx) pc = io::subsample(pc, geometry::farthest_point_sample(pc.coords, n_ctx, 0));
  std::vector<float> xyz(size_t(3) * n_ctx);
  channels_first(pc.coords, xyz.data());
  const std::vector<float> rgb(pc.rgb.data(), pc.rgb.data() + pc.rgb.size());  // [n_ctx, 3] row-major
  model::SdfGridOptions g;
  g.grid_size = opt.mesh_grid;
  g.progress = opt.progress;
  geometry::Mesh m = model::mesh_from_cloud(sdf, xyz, rgb, g);
  mesh_to_source(m, prep);
  return m;
}

}  // namespace

fs::path staging_folder(const fs::path& out) {
  fs::path name = out.filename();
  if (name.empty()) name = out.parent_path().filename();
  return out.parent_path() / ("." + name.string() + ".partial-" + std::to_string(::getpid()));
}

void check_output_dir(const fs::path& out, bool overwrite) {
  std::error_code ec;
  const std::string where = out.string();
  auto st = fs::symlink_status(out, ec);
  if (fs::is_symlink(st) && !fs::exists(out, ec)) throw InputError(where, "is a dangling symbolic link; expected an output folder");
  if (fs::exists(out, ec)) {
    if (!fs::is_directory(out, ec)) throw InputError(where, "exists and is not a folder; expected an output folder (--out)");
    if (!fs::is_empty(out, ec) && !overwrite && !is_edit_folder(out))
      throw InputError(where, "holds files that are not a blendedpc edit's outputs; pass --overwrite to replace the "
                              "folder as a whole, or choose another --out");
  }
  const fs::path parent = out.parent_path().empty() ? fs::path(".") : out.parent_path();
  fs::create_directories(parent, ec);
  if (ec || !fs::is_directory(parent, ec))
    throw InputError(where, "its parent folder cannot be created (" + (ec ? ec.message() : std::string("not a folder")) + ")");
  const fs::path probe = staging_folder(out);
  fs::remove_all(probe, ec);
  if (!fs::create_directory(probe, ec) || ec)
    throw InputError(where, "cannot write beside it (" + (ec ? ec.message() : std::string("permission denied")) + ")");
  fs::remove_all(probe, ec);
}

void publish_folder(const fs::path& stage, const fs::path& out) {
  std::error_code ec;
  if (fs::exists(out, ec)) {
    fs::path old = stage;
    old += ".old";
    fs::remove_all(old, ec);
    fs::rename(out, old, ec);
    if (ec) throw Error(out.string(), "cannot move the earlier outputs aside: " + ec.message());
    fs::rename(stage, out, ec);
    if (ec) {
      std::error_code ec2;
      fs::rename(old, out, ec2);
      throw Error(out.string(), "cannot publish the new outputs: " + ec.message());
    }
    fs::remove_all(old, ec);
  } else {
    fs::rename(stage, out, ec);
    if (ec) throw Error(out.string(), "cannot publish the outputs: " + ec.message());
  }
}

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

nlohmann::ordered_json edit_metadata(const PreparedShape& shape, const EditRequest& req, const EditOutcome& oc,
                                     EditSession& session) {
  const Prepared& prep = shape.prep;
  const EditResult& r = oc.result;
  const EditOptions& e = req.edit;
  const int n = int(prep.model_indices.size());
  const int total = int(r.samples.size() / 6);
  Json meta;
  meta["tool"] = "blendedpc";
  meta["input"] = shape.path.string();
  meta["input_read"] = {{"up", shape.read.up}, {"obj_samples", shape.read.obj_samples}, {"obj_seed", shape.read.seed}};
  meta["prompt"] = req.prompt;
  meta["copy_prompt"] = req.copy_prompt;
  meta["category"] = shape.category;
  meta["category_rule"] = shape.category_rule;
  meta["part"] = oc.parts.empty() ? std::string() : oc.parts.front();
  meta["parts"] = oc.parts;
  meta["part_source"] = oc.part_source;
  meta["parts_mentioned"] = oc.parts_mentioned;
meta["part_how"] = oc.part_how;
  meta["points"] = n;
  meta["points_output"] = total;
  meta["points_edited"] = int(oc.part_indices.size());
  meta["t_r"] = e.t_r;
  meta["transition_step"] = r.transition_step;
  meta["steps"] = e.steps;
  meta["upsampled"] = oc.upsampled;
  if (!oc.upsample_note.empty()) meta["upsample_note"] = oc.upsample_note;
  meta["upsample_steps"] = oc.upsampled ? e.upsample_steps : 0;
  meta["upsample_steps_requested"] = e.upsample_steps;
  meta["guidance_scale"] = e.guidance_scale;
  meta["precision"] = nn::precision_name(nn::precision());
  meta["mode"] = mode_name(e.mode);
  if (e.mode == EditMode::repaint) meta["repaint"] = {{"jump", e.repaint_jump}, {"resample", e.repaint_resample}};
  meta["seed"] = req.seed;
  meta["noise"] = req.noise_replay.empty() ? "seeded (std::mt19937_64 per run/stage, Box-Muller)"
                                           : "replay " + req.noise_replay.string();
  meta["postprocess"] = req.postprocess;
  meta["frame"] = frame_description(prep.frame);
  meta["frame_kind"] = frame_kind(prep.frame);
  meta["normalization"] = {{"center", {prep.norm.center.x(), prep.norm.center.y(), prep.norm.center.z()}},
                           {"scale", prep.norm.scale}};
  meta["chain"] = shape.chain;
  meta["points_sha256"] = shape.points_hash;
  meta["models"] = session.model_files(shape.category, oc.upsampled, !req.mask && !req.labels);
  if (!oc.copy_key.empty()) meta["copy_pass"] = {{"key", oc.copy_key}, {"reused", r.copy_reused}};
  meta["denoiser_calls"] = {{"base", r.base_calls}, {"upsampler", r.upsampler_calls}};
  meta["seconds"] = {{"copy_pass", r.seconds_copy},
                     {"edit_pass", r.seconds_edit},
                     {"upsample", r.seconds_upsample},
                     {"total", oc.seconds_total}};
  return meta;
}

std::vector<std::string> write_edit_outputs(const fs::path& out, const PreparedShape& shape, const EditRequest& req,
                                            const EditOutcome& oc, EditSession& session, const OutputOptions& opt) {
  const Prepared& prep = shape.prep;
  const EditResult& r = oc.result;
  const int n = int(prep.model_indices.size());
  const int total = int(r.samples.size() / 6);
  const std::vector<int>& part_idx = oc.part_indices;

  check_output_dir(out, opt.overwrite);
  if (opt.html) render::find_three_js();  // libjs-three missing: said before anything is written
  const fs::path stage = staging_folder(out);
  std::error_code ec;
  fs::remove_all(stage, ec);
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
    if (!oc.upsampled) {
      // What `blendedpc upsample --from` continues from: the raw base stage, bit for bit.
      weights::SafeTensorsWriter w;
      w.add_f32("base", {6, n}, r.base.data());
      std::vector<int64_t> part(part_idx.begin(), part_idx.end());
      w.add_i64("part_indices", {int64_t(part.size())}, part.data());
      w.set_metadata("format", "blendedpc");
      w.set_metadata("kind", "base-stage");
      w.write(stage / "base_stage.safetensors");
      files.push_back("base_stage.safetensors");
    }
    if (opt.mesh) {
      files.push_back("output_mesh.ply");
      files.push_back("output_mesh.obj");
      const geometry::Mesh m = edit_mesh(session, r.samples, total, prep, opt);
      io::write_mesh_ply(stage / "output_mesh.ply", m);
      io::write_mesh_obj(stage / "output_mesh.obj", m);
    }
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

    Json meta;
    meta["tool"] = "blendedpc";
    meta["created"] = iso_time();
    meta.update(edit_metadata(shape, req, oc, session));
    files.push_back("metadata.json");
    if (opt.html) files.push_back("viewer.html");
    meta["files"] = files;
    write_text_atomically(stage / "metadata.json", meta.dump(2) + "\n");
    if (opt.html) {
      render::ViewerOptions vo;
      vo.title = "blendedpc: " + req.prompt;
      render::EditView view = render::load_edit_folder(stage);
      view.name = out.filename().empty() ? out.parent_path().filename().string() : out.filename().string();
      render::write_viewer_html(stage / "viewer.html", {view}, vo);
    }
    publish_folder(stage, out);
  } catch (...) {
    fs::remove_all(stage, ec);
    throw;
  }
  return files;
}

}  // namespace bpc::edit

namespace bpc::edit {

int upsample_edit_folder(EditSession& session, const fs::path& dir, const UpsampleFolderOptions& opt,
                         const ProgressCallback& progress) {
  const fs::path meta_path = dir / "metadata.json";
  const fs::path base_path = dir / "base_stage.safetensors";
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) throw InputError(dir.string(), "is not an edit's output folder");
  if (!fs::exists(base_path))
    throw InputError(dir.string(), "has no base_stage.safetensors: only an edit run without upsampling (--no-upsample) "
                                   "can be upsampled later");
  Json meta;
  meta = parse_ordered_json(read_file_text(meta_path), meta_path.string(), "an edit's metadata");
  const std::string where = meta_path.string();
  EditRequest req;
  InputShape in;
  std::string category;
  try {
    req.seed = meta.at("seed").get<uint64_t>();
    req.edit.upsample_steps = opt.steps > 0 ? opt.steps : meta.at("upsample_steps_requested").get<int>();
    req.postprocess = meta.at("postprocess").get<bool>();
    req.noise_replay = opt.noise_replay;
    category = meta.at("category").get<std::string>();
    // The input exactly as the edit prepared it (its frame, scale and FPS points).
    InputReadOptions ro;
    if (meta.contains("input_read")) {
      ro.up = meta["input_read"].at("up").get<std::string>();
      ro.obj_samples = meta["input_read"].at("obj_samples").get<int>();
      ro.seed = meta["input_read"].at("obj_seed").get<uint64_t>();
    }
    in = read_input_shape(meta.at("input").get<std::string>(), ro);
  } catch (const nlohmann::json::exception& e) {
    throw InputError(where, std::string("an edit's metadata without the fields upsampling needs: ") + e.what());
  }
  if (meta.value("upsampled", true)) throw InputError(where, "this edit is already upsampled");
  PreparedShape shape = session.prepare(in, req.seed, category);
  if (shape.points_hash != meta.value("points_sha256", ""))
    throw InputError(meta.at("input").get<std::string>(), "no longer gives the points this edit was made from "
                                                         "(the file changed since the edit)");
  auto f = weights::SafeTensorsFile::open(base_path);
  const int n = int(shape.prep.model_indices.size());
  auto b = f->floats("base", {6, n});
  std::vector<float> base(b.data, b.data + size_t(6) * n);
  EditOutcome oc;
  oc.result.base = base;
  int64_t calls = 0;
  const auto t0 = std::chrono::steady_clock::now();
  oc.result.samples = session.upsample(base, req, progress, &calls);
  const double secs = seconds_since(t0);
  oc.part_indices.clear();
  for (int64_t i : f->ints("part_indices")) oc.part_indices.push_back(int(i));
  oc.parts = meta.value("parts", std::vector<std::string>{});
  oc.part_source = meta.value("part_source", "");
  if (req.postprocess) session.postprocess(shape, oc);
  const int total = int(oc.result.samples.size() / 6);

  // The folder anew: its files, with output.ply (+ .npz) and metadata.json rewritten.
  const fs::path stage = staging_folder(dir);
  fs::remove_all(stage, ec);
  fs::create_directories(stage);
  try {
    std::vector<std::string> files;
    const bool npz = opt.npz || fs::exists(dir / "output.npz");
    for (auto& e : fs::directory_iterator(dir)) {
      const std::string name = e.path().filename().string();
      if (name == "output.ply" || name == "output.npz" || name == "metadata.json" || name == "base_stage.safetensors")
        continue;
      fs::copy_file(e.path(), stage / name);
    }
    io::PointCloud pc = output_to_point_cloud(oc.result.samples, total, true);
    pc.coords = shape.prep.to_source(pc.coords);
    io::write_point_cloud(stage / "output.ply", pc);
    if (npz) write_pointe_npz(stage / "output.npz", pc);
    for (auto& fname : meta.value("files", std::vector<std::string>{}))
      if (fname != "base_stage.safetensors" && fname != "metadata.json") files.push_back(fname);
    if (npz && std::find(files.begin(), files.end(), "output.npz") == files.end()) files.push_back("output.npz");
    files.push_back("metadata.json");
    meta["upsampled"] = true;
    meta.erase("upsample_note");
    meta["upsample_steps"] = req.edit.upsample_steps;
    meta["points_output"] = total;
    meta["upsampled_later"] = {{"created", iso_time()}, {"seconds", secs}};
    meta["models"]["upsampler"] = session.model_files(category, true, false)["upsampler"];
    meta["denoiser_calls"]["upsampler"] = calls;
    meta["seconds"]["upsample"] = secs;
    meta["files"] = files;
    write_text_atomically(stage / "metadata.json", meta.dump(2) + "\n");
    publish_folder(stage, dir);
  } catch (...) {
    fs::remove_all(stage, ec);
    throw;
  }
  return total;
}

}  // namespace bpc::edit
