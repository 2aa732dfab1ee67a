// bpc-forward KIND MODEL.safetensors INPUTS.safetensors OUT.safetensors
//
// Loads MODEL with the project's loader for KIND, runs one forward on the named
// input tensors and writes the outputs (a test tool for tests/convert, which
// compares them with the same network run in PyTorch).
//
//   inpaint-e     x [B,6,N], t [B], embeddings [B,D], guidance [B,6,N]
//                 -> out (cached guidance), out_uncached, out_plain (if backbone.resblocks kept) [B,12,N];
//                 an input "guided_only" (any tensor) computes only `out`
//   pointe-base   x, t, embeddings -> out [B,12,N]   (plain Point-E base40M-textvec)
//   upsampler     x [B,6,N], t [B], low_res [B,6,M] -> out [B,12,N]
//   pointe-sdf    clouds [B,3,N], queries [B,3,M] -> latents [B,N,W], sdf [B,M]
//   upsampler-sample  low_res [1,6,M] (unscaled), x_T [1,6,N] (standard normals), steps [1] I32
//                 -> samples [1,6,M+N] unscaled: the engine's upsampler stage (Karras Heun,
//                 StageConfig::upsampler(), x_T given; s_churn 0 draws no other noise), the
//                 base points first (src/edit/blended.cpp upsample)
//   clip-text     tokens [B,ctx] -> encode [B,E]; with prompts (U8, a JSON list of strings) and
//   (or clip)     merges in the file: prompt_tokens [P,ctx] I32 and prompt_encode [P,E]
//   clip-vision   pixels [B,3,R,R] -> image_features [B,E]  (also for a "clip" file given pixels)
//   pointnet-seg  points [N,3] -> logits, log_probs [N,k], trans [3,3], labels [N] I32
//   pointnet-cls  points [B,3,N] -> logits, probs [B,C], fc1 [B,512], fc2 [B,256], maxpool [B,1024]
//
// Exit status: 0 done, 1 runtime error, 2 bad input (or unknown KIND).
#include <chrono>
#include <cstdio>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "blendedpc/core/error.hpp"
#include "blendedpc/core/stopwatch.hpp"
#include "blendedpc/diffusion/noise.hpp"
#include "blendedpc/diffusion/sampler.hpp"
#include "blendedpc/edit/eps_models.hpp"
#include "blendedpc/model/clip_vision.hpp"
#include "blendedpc/model/shape_classifier.hpp"
#include "blendedpc/model/inpaint_e.hpp"
#include "blendedpc/model/sdf.hpp"
#include "blendedpc/model/upsampler.hpp"
#include "blendedpc/io/point_cloud.hpp"
#include "blendedpc/model/pointnet.hpp"
#include "blendedpc/segment/segment.hpp"
#include "blendedpc/model/clip_text.hpp"
#include "blendedpc/text/tokenizer.hpp"
#include "blendedpc/weights/safetensors.hpp"

namespace {

using bpc::weights::SafeTensorsFile;
using bpc::weights::SafeTensorsWriter;
using Clock = std::chrono::steady_clock;


std::vector<float> floats(const SafeTensorsFile& f, const std::string& name, bpc::weights::Shape* shape) {
  auto v = f.floats(name);
  if (shape) *shape = v.shape;
  return std::vector<float>(v.data, v.data + v.numel());
}

std::vector<int> ints(const SafeTensorsFile& f, const std::string& name) {
  auto v = f.ints(name);
  return std::vector<int>(v.begin(), v.end());
}

// Plain Point-E base40M-textvec (kind pointe-base): the InpaintE class runs its
// plain forward over backbone.resblocks; the model module's loader wants control
// blocks, so the views are resolved here.
bpc::model::InpaintE load_pointe_base(const std::string& path, int max_batch) {
  using namespace bpc;
  auto f = weights::SafeTensorsFile::open(path);
  if (f->kind() != "pointe-base")
    throw InputError(path, "metadata kind is '" + f->kind() + "', expected 'pointe-base'");
  const auto& c = f->config();
  model::InpaintEConfig cfg;
  cfg.width = int(f->info("ln_pre.weight").shape.at(0));
  cfg.layers = nn::count_blocks(*f, "backbone.resblocks");
  cfg.heads = c.value("heads", cfg.width / 64);
  cfg.n_points = c.value("n_points", 1024);
  cfg.clip_dim = int(f->info("clip_embed.weight").shape.at(1));
  cfg.in_channels = int(f->info("input_proj.weight").shape.at(1));
  cfg.out_channels = int(f->info("output_proj.weight").shape.at(0));
  cfg.plain_blocks = true;
  const int w = cfg.width;
  model::InpaintEWeights iw;
  iw.trunk.time_embed_c_fc = nn::Linear::load(*f, "time_embed.c_fc", w, 4 * w);
  iw.trunk.time_embed_c_proj = nn::Linear::load(*f, "time_embed.c_proj", 4 * w, w);
  iw.trunk.ln_pre = nn::LayerNorm::load(*f, "ln_pre", w);
  nn::BlockConfig bc{w, cfg.heads, 4 * w, nn::QkvLayout::PerHeadFused, nn::Activation::GeluErf, false};
  for (int i = 0; i < cfg.layers; ++i)
    iw.plain.push_back(nn::BlockWeights::load(*f, "backbone.resblocks." + std::to_string(i), bc,
                                              nn::BlockNames::point_e()));
  iw.trunk.ln_post = nn::LayerNorm::load(*f, "ln_post", w);
  iw.trunk.input_proj = nn::Linear::load(*f, "input_proj", cfg.in_channels, w);
  iw.trunk.output_proj = nn::Linear::load(*f, "output_proj", w, cfg.out_channels);
  iw.clip_embed = nn::Linear::load(*f, "clip_embed", cfg.clip_dim, w);
  f->require_all_used();
  return model::InpaintE(cfg, std::move(iw), f, max_batch);
}

// Answers the stage's x_T draw with the given values; the eps draws (skipped where
// gamma = 0, the upsampler's case) are refused if ever requested with values.
class GivenXT : public bpc::diffusion::NoiseSource {
 public:
  explicit GivenXT(std::vector<float> x_t) : x_t_(std::move(x_t)) {}
  void randn(float* out, size_t n, const bpc::diffusion::NoiseRole& role) override {
    if (role.name != "x_T" || n != x_t_.size())
      throw bpc::InputError("x_T", "the sampler asked for " + role.str() + " (" + std::to_string(n) +
                                       " values); only x_T of " + std::to_string(x_t_.size()) + " is given");
    std::copy(x_t_.begin(), x_t_.end(), out);
  }
  void skip(size_t, const bpc::diffusion::NoiseRole&) override {}

 private:
  std::vector<float> x_t_;
};

int run(const std::string& kind, const std::string& model_path, const std::string& in_path,
        const std::string& out_path) {
  using namespace bpc;
  auto in = SafeTensorsFile::open(in_path);
  SafeTensorsWriter out;
  auto t0 = Clock::now();
  double load_s = 0;

  if (kind == "inpaint-e" || kind == "pointe-base") {
    weights::Shape xs;
    auto x = floats(*in, "x", &xs);
    auto t = ints(*in, "t");
    auto emb = floats(*in, "embeddings", nullptr);
    const int batch = int(t.size());
    model::LoadOptions opt;
    opt.max_batch = batch;
    auto m = kind == "inpaint-e" ? model::InpaintE::load(model_path, opt) : load_pointe_base(model_path, batch);
    load_s = seconds_since(t0);
    const auto& c = m.config();
    std::vector<float> y(size_t(batch) * c.out_channels * c.n_points);
    const weights::Shape ys{batch, c.out_channels, c.n_points};
    t0 = Clock::now();
    // An input tensor "guided_only" limits inpaint-e to the cached guided forward (full-size test).
    const bool guided_only = in->has("guided_only");
    if (kind == "inpaint-e") {
      auto g = floats(*in, "guidance", nullptr);
      m.forward(x, t, emb, g, y, c.out_channels);
      out.add_f32("out", ys, y.data());
      if (!guided_only) {
        m.forward_uncached(x, t, emb, g, y, c.out_channels);
        out.add_f32("out_uncached", ys, y.data());
      }
    }
    if (c.plain_blocks && !guided_only) {
      m.forward_plain(x, t, emb, y, c.out_channels);
      out.add_f32(kind == "inpaint-e" ? "out_plain" : "out", ys, y.data());
    }
  } else if (kind == "pointe-sdf") {
    weights::Shape cs, qs;
    auto clouds = floats(*in, "clouds", &cs);
    auto queries = floats(*in, "queries", &qs);
    auto m = model::SdfModel::load(model_path);
    load_s = seconds_since(t0);
    t0 = Clock::now();
    const int b = int(cs.at(0)), n = int(cs.at(2)), q = int(qs.at(2)), w = m.config().width;
    std::vector<float> lat(size_t(b) * n * w), sdf(size_t(b) * q);
    for (int i = 0; i < b; ++i) {
      auto e = m.encode(std::span<const float>(clouds.data() + size_t(i) * 3 * n, size_t(3) * n));
      std::copy(e.latents.begin(), e.latents.end(), lat.begin() + size_t(i) * n * w);
      m.predict(e, std::span<const float>(queries.data() + size_t(i) * 3 * q, size_t(3) * q),
                std::span<float>(sdf.data() + size_t(i) * q, size_t(q)));
    }
    out.add_f32("latents", {b, n, w}, lat.data());
    out.add_f32("sdf", {b, q}, sdf.data());
  } else if (kind == "upsampler") {
    auto x = floats(*in, "x", nullptr);
    auto t = ints(*in, "t");
    auto low = floats(*in, "low_res", nullptr);
    model::LoadOptions opt;
    opt.max_batch = int(t.size());
    auto m = model::Upsampler::load(model_path, opt);
    load_s = seconds_since(t0);
    const auto& c = m.config();
    std::vector<float> y(t.size() * c.out_channels * c.n_points);
    t0 = Clock::now();
    m.forward(x, t, low, y, c.out_channels);
    out.add_f32("out", {int64_t(t.size()), c.out_channels, c.n_points}, y.data());
  } else if (kind == "upsampler-sample") {
    weights::Shape ls, xs;
    auto low = floats(*in, "low_res", &ls);
    auto xt = floats(*in, "x_T", &xs);
    const int steps = ints(*in, "steps").at(0);
    auto m = model::Upsampler::load(model_path);
    load_s = seconds_since(t0);
    const auto& c = m.config();
    if (ls.size() != 3 || ls[0] != 1 || ls[1] != 6 || ls[2] != c.cond_points)
      throw InputError(in_path, "low_res must be [1, 6, " + std::to_string(c.cond_points) + "]");
    if (xs.size() != 3 || xs[0] != 1 || xs[1] != 6 || xs[2] != c.n_points)
      throw InputError(in_path, "x_T must be [1, 6, " + std::to_string(c.n_points) + "]");
    t0 = Clock::now();
    edit::UpsamplerEps eps(m, low);
    diffusion::StageConfig cfg = diffusion::StageConfig::upsampler();
    cfg.steps = steps;
    GivenXT noise(xt);
    auto r = diffusion::sample_stage(eps, noise, cfg);
    edit::unscale_channels(r.den, c.n_points);
    const int m_pts = c.cond_points, n_pts = c.n_points;
    std::vector<float> y(size_t(6) * (m_pts + n_pts));
    for (int ch = 0; ch < 6; ++ch) {
      std::copy(low.begin() + size_t(ch) * m_pts, low.begin() + size_t(ch + 1) * m_pts, y.begin() + size_t(ch) * (m_pts + n_pts));
      std::copy(r.den.begin() + size_t(ch) * n_pts, r.den.begin() + size_t(ch + 1) * n_pts,
                y.begin() + size_t(ch) * (m_pts + n_pts) + m_pts);
    }
    out.add_f32("samples", {1, 6, m_pts + n_pts}, y.data());
  } else if (kind == "clip-text" || kind == "clip" || kind == "clip-vision") {
    auto f = SafeTensorsFile::open(model_path);
    if (f->kind() != kind)
      throw InputError(model_path, "metadata kind is '" + f->kind() + "', expected '" + kind + "'");
    std::unique_ptr<model::ClipTextEncoder> enc;
    std::unique_ptr<model::ClipVisionEncoder> vis;
    if (kind != "clip-vision") enc = std::make_unique<model::ClipTextEncoder>(f);
    if (kind != "clip-text" && in->has("pixels")) vis = std::make_unique<model::ClipVisionEncoder>(f);
    load_s = seconds_since(t0);
    t0 = Clock::now();
    if (enc) {
      const auto& c = enc->config();
      auto encode_rows = [&](const std::vector<int>& tok, int rows, const char* name) {
        std::vector<float> e(size_t(rows) * c.embed_dim);
        for (int r = 0; r < rows; ++r) {
          std::vector<int32_t> row(tok.begin() + size_t(r) * c.context, tok.begin() + size_t(r + 1) * c.context);
          auto v = enc->encode(row);
          std::copy(v.begin(), v.end(), e.begin() + size_t(r) * c.embed_dim);
        }
        out.add_f32(name, {rows, c.embed_dim}, e.data());
      };
      auto tok = ints(*in, "tokens");
      encode_rows(tok, int(tok.size() / c.context), "encode");
      if (in->has("prompts")) {
        size_t n = 0;
        const uint8_t* b = in->bytes("prompts", &n);
        auto prompts = nlohmann::json::parse(std::string(reinterpret_cast<const char*>(b), n));
        std::string merges = enc->embedded_merges();
        if (merges.empty()) throw InputError(model_path, "no embedded bpe_merges");
        auto tk = text::Tokenizer::from_merges_text(merges, -1, model_path + ": bpe_merges");
        std::vector<int> all;
        for (auto& p : prompts) {
          auto row = tk.tokenize(p.get<std::string>(), c.context);
          all.insert(all.end(), row.begin(), row.end());
        }
        const int rows = int(prompts.size());
        std::vector<int32_t> all32(all.begin(), all.end());
        out.add("prompt_tokens", weights::DType::I32, {rows, c.context}, all32.data());
        encode_rows(all, rows, "prompt_encode");
      }
    }
    if (vis) {
      const auto& c = vis->config();
      weights::Shape ps;
      auto px = floats(*in, "pixels", &ps);
      const int64_t per = int64_t(3) * c.resolution * c.resolution;
      if (ps.size() != 4 || ps[1] != 3 || ps[2] != c.resolution || ps[3] != c.resolution)
        throw InputError(in_path, "pixels must be [B, 3, " + std::to_string(c.resolution) + ", " +
                                      std::to_string(c.resolution) + "]");
      std::vector<float> feats;
      for (int64_t b = 0; b < ps[0]; ++b) {
        std::vector<float> img(px.begin() + b * per, px.begin() + (b + 1) * per);
        auto e = vis->encode(img);
        feats.insert(feats.end(), e.begin(), e.end());
      }
      out.add_f32("image_features", {ps[0], c.embed_dim}, feats.data());
    }
  } else if (kind == "pointnet-seg") {
    auto net = segment::load_pointnet(model_path);
    load_s = seconds_since(t0);
    weights::Shape ps;
    auto p = floats(*in, "points", &ps);
    if (ps.size() != 2 || ps[1] != 3) throw InputError(in_path, "points must be [N, 3]");
    segment::Points pts(ps[0], 3);
    std::copy(p.begin(), p.end(), pts.data());
    t0 = Clock::now();
    auto r = net.forward(pts);
    const int64_t n = ps[0], k = net.k();
    out.add_f32("logits", {n, k}, r.logits.data());
    out.add_f32("log_probs", {n, k}, r.log_probs.data());
    Eigen::Matrix<float, 3, 3, Eigen::RowMajor> tr = r.trans;
    out.add_f32("trans", {3, 3}, tr.data());
    std::vector<int32_t> labels(r.labels.begin(), r.labels.end());
    out.add("labels", weights::DType::I32, {n}, labels.data());
  } else if (kind == "pointnet-cls") {
    auto clf = model::ShapeClassifier::load(model_path);
    load_s = seconds_since(t0);
    weights::Shape ps;
    auto p = floats(*in, "points", &ps);
    if (ps.size() != 3 || ps[1] != 3) throw InputError(in_path, "points must be [B, 3, N]");
    const int64_t batch = ps[0], n = ps[2], c = clf.n_classes();
    std::vector<float> logits, probs, fc1, fc2, pool;
    t0 = Clock::now();
    for (int64_t b = 0; b < batch; ++b) {
      io::Coords pts(n, 3);
      for (int64_t i = 0; i < n; ++i)
        for (int a = 0; a < 3; ++a) pts(i, a) = p[(b * 3 + a) * n + i];
      auto r = clf.forward(pts);
      logits.insert(logits.end(), r.logits.data(), r.logits.data() + c);
      probs.insert(probs.end(), r.probs.data(), r.probs.data() + c);
      fc1.insert(fc1.end(), r.feat_fc1.data(), r.feat_fc1.data() + r.feat_fc1.size());
      fc2.insert(fc2.end(), r.feat_fc2.data(), r.feat_fc2.data() + r.feat_fc2.size());
      pool.insert(pool.end(), r.feat_maxpool.data(), r.feat_maxpool.data() + r.feat_maxpool.size());
    }
    out.add_f32("logits", {batch, c}, logits.data());
    out.add_f32("probs", {batch, c}, probs.data());
    out.add_f32("fc1", {batch, int64_t(fc1.size() / batch)}, fc1.data());
    out.add_f32("fc2", {batch, int64_t(fc2.size() / batch)}, fc2.data());
    out.add_f32("maxpool", {batch, int64_t(pool.size() / batch)}, pool.data());
  } else {
    std::fprintf(stderr, "bpc-forward: unknown kind '%s'\n", kind.c_str());
    return 2;
  }
  const double fwd_s = seconds_since(t0);
  out.write(out_path);
  std::fprintf(stderr, "bpc-forward %s: load %.3f s, forward %.3f s\n", kind.c_str(), load_s, fwd_s);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 5) {
    std::fprintf(stderr, "usage: bpc-forward KIND MODEL.safetensors INPUTS.safetensors OUT.safetensors\n");
    return 2;
  }
  try {
    return run(argv[1], argv[2], argv[3], argv[4]);
  } catch (const bpc::InputError& e) {
    std::fprintf(stderr, "bpc-forward: %s\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bpc-forward: %s\n", e.what());
    return 1;
  }
}
