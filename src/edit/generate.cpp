#include "blendedpc/core/stopwatch.hpp"
#include "blendedpc/edit/generate.hpp"

#include <unistd.h>

#include <chrono>
#include <cstring>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>

#include "blendedpc/core/error.hpp"
#include "blendedpc/core/fileutil.hpp"
#include "blendedpc/edit/blended.hpp"
#include "blendedpc/edit/eps_models.hpp"
#include "blendedpc/edit/outputs.hpp"
#include "blendedpc/edit/session.hpp"
#include "blendedpc/geometry/mesh.hpp"
#include "blendedpc/geometry/frames.hpp"
#include "blendedpc/io/mesh_write.hpp"
#include "blendedpc/io/read.hpp"
#include "blendedpc/model/pointe_base.hpp"
#include "blendedpc/model/sdf_mesh.hpp"
#include "blendedpc/nn/ops.hpp"
#include "blendedpc/render/png.hpp"
#include "blendedpc/render/render.hpp"
#include "blendedpc/model/clip_text.hpp"
#include "blendedpc/text/tokenizer.hpp"

namespace bpc::edit {

namespace fs = std::filesystem;

PlainPointEEps::PlainPointEEps(model::InpaintE& model, std::span<const float> text)
    : model_(model), n_(model.config().n_points) {
  const int d = model.config().clip_dim;
  if (int(text.size()) != d)
    throw InputError("text embedding", std::to_string(text.size()) + " values, expected " + std::to_string(d));
  emb_.assign(2 * size_t(d), 0.f);  // [text, 0]: the unconditional branch is the zero vector
  std::copy(text.begin(), text.end(), emb_.begin());
  x2_.resize(2 * size_t(6) * n_);
  out_.resize(2 * size_t(6) * n_);
  t2_.assign(2, 0);
}

void PlainPointEEps::predict_eps(const float* x_in, int64_t t, float* eps_cond, float* eps_uncond) {
  const size_t per = size_t(6) * n_;
  const int batch = eps_uncond ? 2 : 1;
  for (int b = 0; b < batch; ++b) {
    std::memcpy(x2_.data() + b * per, x_in, per * sizeof(float));
    t2_[size_t(b)] = int(t);
  }
  const size_t d = emb_.size() / 2;
  model_.forward_plain(std::span<const float>(x2_.data(), batch * per), std::span<const int>(t2_.data(), size_t(batch)),
                       std::span<const float>(emb_.data(), batch * d), std::span<float>(out_.data(), batch * per), 6);
  std::memcpy(eps_cond, out_.data(), per * sizeof(float));
  if (eps_uncond) std::memcpy(eps_uncond, out_.data() + per, per * sizeof(float));
}

TextToCloud sample_text_to_cloud(model::InpaintE& base, model::Upsampler* up, std::span<const float> text,
                                 diffusion::NoiseSource& noise, const TextToCloudOptions& o,
                                 const ProgressCallback& progress, const diffusion::DenoiseObserver& on_base_denoise) {
  TextToCloud r;
  const int n = base.config().n_points;
  auto t0 = std::chrono::steady_clock::now();
  {
    PlainPointEEps eps(base, text);
    diffusion::StageConfig cfg = diffusion::StageConfig::base();
    cfg.steps = o.steps;
    cfg.guidance_scale = o.guidance_scale;
    cfg.sigmas = o.base_sigmas;
    diffusion::SampleOptions so;
    so.run = o.run;
    so.progress = progress;
    so.progress_stage = "base";
    so.on_denoise = on_base_denoise;
    diffusion::StageResult s = diffusion::sample_stage(eps, noise, cfg, so);
    r.base = std::move(s.den);
    unscale_channels(r.base, n);
    r.base_calls = s.denoiser_calls;
  }
  r.seconds_base = seconds_since(t0);
  if (!up) {
    r.samples = r.base;
    return r;
  }
  if (up->config().cond_points != n)
    throw InputError("upsampler", "conditioned on " + std::to_string(up->config().cond_points) +
                                      " points but the base model makes " + std::to_string(n));
  t0 = std::chrono::steady_clock::now();
  UpsamplerEps ueps(*up, r.base);
  diffusion::StageConfig ucfg = diffusion::StageConfig::upsampler();
  ucfg.steps = o.upsample_steps;
  ucfg.sigmas = o.upsampler_sigmas;
  diffusion::SampleOptions uo;
  uo.run = o.run;
  uo.progress = progress;
  uo.progress_stage = "upsample";
  diffusion::StageResult s = diffusion::sample_stage(ueps, noise, ucfg, uo);
  const int m = up->config().n_points;
  unscale_channels(s.den, m);
  r.upsampler_calls = s.denoiser_calls;
  // [1, 6, N + M] = cat([low_res, new], -1), channel by channel
  r.samples.resize(size_t(6) * (n + m));
  for (int c = 0; c < 6; ++c) {
    std::copy_n(r.base.data() + size_t(c) * n, n, r.samples.data() + size_t(c) * (n + m));
    std::copy_n(s.den.data() + size_t(c) * m, m, r.samples.data() + size_t(c) * (n + m) + n);
  }
  r.seconds_upsample = seconds_since(t0);
  return r;
}

namespace {

fs::path require(const fs::path& p, const std::string& hint) {
  if (!fs::exists(p)) throw InputError(p.string(), "model file not found" + hint);
  return p;
}

std::string iso_now() {
  std::time_t t = std::time(nullptr);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", std::gmtime(&t));
  return buf;
}

}  // namespace

GenerateSummary run_generate(const GenerateOptions& o, const ProgressCallback& progress,
                             const std::function<void(const std::string&)>& info) {
  const auto t_start = std::chrono::steady_clock::now();
  auto say = [&](const std::string& s) {
    if (info) info(s);
  };
  if (o.prompt.empty()) throw InputError("--prompt", "a text prompt is required (e.g. \"a red motorcycle\")");
  if (o.sampling.steps < 1 || o.sampling.upsample_steps < 1) throw InputError("--steps", "expected at least 1 step");
  if (o.mesh && o.mesh_grid < 2) throw InputError("--mesh-grid", "expected at least 2");
  const fs::path mdir = o.models_dir;
  const fs::path base_path = o.base_model.empty()
                                 ? require(mdir / "pointe-base40m-textvec.safetensors",
                                           " (scripts/get-models.sh converts Point-E's base_40m_textvec.pt)")
                                 : require(o.base_model, "");
  const fs::path clip_path = require(mdir / "clip-vit-l14-text.safetensors", "");
  fs::path up_path, sdf_path;
  if (o.upsample) up_path = require(mdir / "upsampler.safetensors", "; or pass --no-upsample");
  if (o.mesh) sdf_path = require(mdir / "sdf.safetensors", " (scripts/get-models.sh converts Point-E's sdf.pt)");
  model::LoadOptions lo;
  lo.max_batch = 2;
  model::InpaintE base = model::load_pointe_base(base_path, lo);
  std::optional<model::Upsampler> up;
  if (o.upsample) {
    model::LoadOptions ul;
    ul.max_batch = 1;
    up.emplace(model::Upsampler::load(up_path, ul));
  }
  // The output folder is checked before any work.
  fs::path out = o.out_dir.empty() ? fs::path("blendedpc-out") / ("generate-" + prompt_slug(o.prompt)) : o.out_dir;
  check_output_dir(out, false);
  std::vector<float> text;
  {
    model::ClipTextEncoder clip(weights::SafeTensorsFile::open(clip_path));
    const std::string merges = clip.embedded_merges();
    if (merges.empty()) throw InputError(clip_path.string(), "has no embedded tokenizer merges (tensor 'bpe_merges')");
    text::Tokenizer tok = text::Tokenizer::from_merges_text(merges, -1, clip_path.string());
    text = model::l2_normalized(clip.encode(tok.tokenize(o.prompt, clip.config().context)));
  }
  if (int(text.size()) != base.config().clip_dim)
    throw InputError(clip_path.string(), "embeds to " + std::to_string(text.size()) + " values; the base model expects " +
                                             std::to_string(base.config().clip_dim));
  diffusion::StageSeededNoise noise(o.seed);
  say("prompt: \"" + o.prompt + "\" -> " + std::to_string(base.config().n_points) + " points" +
      (up ? " + " + std::to_string(up->config().n_points) + " upsampled" : std::string()));
  TextToCloud r = sample_text_to_cloud(base, up ? &*up : nullptr, text, noise, o.sampling, progress);
  const int n = base.config().n_points, total = int(r.samples.size() / 6);

  // Point-E frame (Z up) -> ShapeTalk axes (Y up), same scale: an edit's default input frame.
  auto to_file = [&](const std::vector<float>& chw, int count) {
    io::PointCloud pc = output_to_point_cloud(chw, count, true);
    pc.coords = geometry::pointe_to_shapetalk(pc.coords);
    return pc;
  };
  const fs::path stage = staging_folder(out);
  fs::remove_all(stage);
  fs::create_directories(stage);
  std::vector<std::string> files;
  double mesh_s = 0;
  try {
    io::write_point_cloud(stage / "output.ply", to_file(r.samples, total));
    files.push_back("output.ply");
    if (up) {
      io::write_point_cloud(stage / ("output_" + std::to_string(n) + ".ply"), to_file(r.base, n));
      files.push_back("output_" + std::to_string(n) + ".ply");
    }
    if (o.render) {
      render::RenderOptions ro;
      io::PointCloud pc = output_to_point_cloud(r.samples, total, true);
      render::write_png(stage / "output.png", render::render_point_cloud(pc, ro));
      files.push_back("output.png");
    }
    if (o.mesh) {
      const auto t0 = std::chrono::steady_clock::now();
      model::SdfModel sdf = model::SdfModel::load(sdf_path);
      // marching_cubes_mesh on the cloud in Point-E's frame (xyz [3, N], colours 0..1)
      io::PointCloud pc = output_to_point_cloud(r.samples, total, true);
      std::vector<float> xyz(size_t(3) * total), rgb(size_t(3) * total);
      for (int i = 0; i < total; ++i)
        for (int c = 0; c < 3; ++c) {
          xyz[size_t(c) * total + i] = pc.coords(i, c);
          rgb[size_t(i) * 3 + c] = pc.rgb(i, c);
        }
      model::SdfGridOptions g;
      g.grid_size = o.mesh_grid;
      g.progress = progress;
      geometry::Mesh m = model::mesh_from_cloud(sdf, xyz, rgb, g);
      // to the clouds' file axes; the axis map is a reflection, so the winding flips
      io::Coords v(int(m.vertex_count()), 3);
      for (int i = 0; i < v.rows(); ++i)
        for (int c = 0; c < 3; ++c) v(i, c) = m.verts[size_t(i) * 3 + c];
      v = geometry::pointe_to_shapetalk(v);
      for (int i = 0; i < v.rows(); ++i)
        for (int c = 0; c < 3; ++c) m.verts[size_t(i) * 3 + c] = v(i, c);
      for (size_t f = 0; f < m.face_count(); ++f) std::swap(m.faces[f * 3], m.faces[f * 3 + 1]);
      io::write_mesh_ply(stage / "mesh.ply", m);
      files.push_back("mesh.ply");
      mesh_s = seconds_since(t0);
    }
    nlohmann::ordered_json meta;
    meta["tool"] = "blendedpc generate";
    meta["created"] = iso_now();
    meta["prompt"] = o.prompt;
    meta["points"] = total;
    meta["base_points"] = n;
    meta["steps"] = o.sampling.steps;
    meta["upsample_steps"] = up ? o.sampling.upsample_steps : 0;
    meta["guidance_scale"] = o.sampling.guidance_scale;
    meta["seed"] = o.seed;
    meta["noise"] = "seeded (std::mt19937_64 per run/stage, Box-Muller)";
    meta["precision"] = nn::precision_name(nn::precision());
    meta["frame"] = "Y up (ShapeTalk axes S = (P_y, P_z, -P_x) of Point-E's Z-up output), Point-E's scale";
    nlohmann::ordered_json models;
    models["pointe_base"] = {{"file", base_path.string()}, {"sha256", sha256_file(base_path)}};
    models["clip_text"] = {{"file", clip_path.string()}, {"sha256", sha256_file(clip_path)}};
    if (up) models["upsampler"] = {{"file", up_path.string()}, {"sha256", sha256_file(up_path)}};
    if (o.mesh) models["sdf"] = {{"file", sdf_path.string()}, {"sha256", sha256_file(sdf_path)}};
    meta["models"] = models;
    meta["denoiser_calls"] = {{"base", r.base_calls}, {"upsampler", r.upsampler_calls}};
    meta["seconds"] = {{"base", r.seconds_base}, {"upsample", r.seconds_upsample}, {"mesh", mesh_s},
                       {"total", seconds_since(t_start)}};
    meta["files"] = files;
    write_text_atomically(stage / "metadata.json", meta.dump(2) + "\n");
    files.push_back("metadata.json");
    publish_folder(stage, out);
  } catch (...) {
    std::error_code ec;
    fs::remove_all(stage, ec);
    throw;
  }
  GenerateSummary sum;
  sum.out_dir = out;
  sum.files = files;
  sum.points = total;
  sum.seconds_total = seconds_since(t_start);
  return sum;
}

}  // namespace bpc::edit
