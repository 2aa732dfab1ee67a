// blendedpc bench: full-size random models in memory; times one Inpaint-E
// forward on the CFG pair and one upsampler forward, with the machine's
// sgemm rate on a model-shaped product measured in the same run.
#include <cblas.h>
#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "blendedpc/core/threads.hpp"
#include "blendedpc/diffusion/noise.hpp"
#include "blendedpc/edit/blended.hpp"
#include "blendedpc/metrics/chamfer.hpp"
#include "blendedpc/synth/random_weights.hpp"
#include "blendedpc/model/sdf_mesh.hpp"
#include "blendedpc/nn/attention.hpp"
#include "blendedpc/nn/kernel_path.hpp"
#include "blendedpc/nn/ops.hpp"
#include "blendedpc/model/clip_text.hpp"
#include "blendedpc/synth/tiny_clip.hpp"
#include "blendedpc/text/tokenizer.hpp"
#include "blendedpc/core/error.hpp"
#include "blendedpc/core/progress.hpp"
#include "cli.hpp"

extern "C" void openblas_set_num_threads(int);

namespace bpc::cli {

namespace {
namespace fs = std::filesystem;

struct BenchOptions {
  bool json = false;
  bool edit = false;  // also time a full-size edit (copy pass, edit pass from tau, upsampler)
  int steps = 64;     // with --edit: Heun steps actually run per stage (fewer: extrapolated)
  int repeats = 2;    // timed runs per forward (best is reported)
  bool skip_upsampler = false;
  bool deviation = false;  // run each fast knob on a mid-size model and measure its deviation
  int dev_width = 256, dev_layers = 4, dev_heads = 4;
  bool skip_sdf = false;
  bool sdf_only = false;
  int sdf_grid = 128;    // marching_cubes_mesh's default grid
  int sdf_batches = 8;   // query batches of 4096 timed; the rest of the grid is extrapolated (0 = all)
  std::string reference;  // --reference FILE.json: figures to compare with (bench --json keys)
  bool paths = false;  // only compare the kernel paths this CPU supports
};

// Reference figures the user passes (--reference FILE.json): any of the
// numeric keys that bench --json writes (e.g. the official code's times
// measured on the same machine), and an optional "label". Nothing is built in.
struct Reference {
  std::string label;
  nlohmann::json values = nlohmann::json::object();
  bool has(const char* key) const { return values.contains(key) && values[key].is_number(); }
  double get(const char* key) const { return values[key].get<double>(); }
  // "; reference LABEL R s (2.50x)" when the reference has key, else "".
  std::string vs(const char* key, double ours) const {
    if (!has(key)) return "";
    char buf[512];
    std::snprintf(buf, sizeof buf, "; reference %s %.3g s (%.2fx)", label.c_str(), get(key), get(key) / ours);
    return buf;
  }
};

Reference read_reference(const std::string& file) {
  Reference r;
  if (file.empty()) return r;
  std::ifstream in(file);
  if (!in) throw InputError(file, "cannot open the --reference file");
  nlohmann::json j = nlohmann::json::parse(in, nullptr, /*allow_exceptions=*/false);
  if (!j.is_object())
    throw InputError(file, "expected a JSON object of bench figures (the keys of bench --json, e.g. \"edit_s\")");
  r.label = j.contains("label") && j["label"].is_string() ? j["label"].get<std::string>() : "(" + file + ")";
  for (auto& [k, v] : j.items())
    if (v.is_number()) r.values[k] = v;
  if (r.values.empty()) throw InputError(file, "no numeric bench figure (e.g. \"edit_s\": 3960) in the --reference file");
  return r;
}

// Max relative deviation of b from a: max|a - b| / max|a|.
double rel_dev(const std::vector<float>& a, const std::vector<float>& b) {
  double d = 0, m = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    d = std::max(d, double(std::fabs(a[i] - b[i])));
    m = std::max(m, double(std::fabs(a[i])));
  }
  return d / std::max(m, 1e-30);
}

struct Knob {
  const char* name;
  nn::Precision precision;
  int steps, t_r, upsample_steps;
};
// The fast profile's knobs, each alone, then together (edit --profile fast).
const Knob kKnobs[] = {
    {"full fidelity (fp32, 64 + 64 steps)", nn::Precision::F32, 64, 20, 64},
    {"bf16 products", nn::Precision::BF16, 64, 20, 64},
    {"upsampler 32 steps", nn::Precision::F32, 64, 20, 32},
    {"base 32 steps (t_r 10)", nn::Precision::F32, 32, 10, 64},
    {"--profile fast (bf16 + upsampler 32)", nn::Precision::BF16, 64, 20, 32},
};

int64_t base_calls(const Knob& k) { return (2 * k.steps - 1) + (2 * k.t_r - 1); }
int64_t up_calls(const Knob& k) { return 2 * k.upsample_steps - 1; }

double now_s() {
  using namespace std::chrono;
  return duration<double>(steady_clock::now().time_since_epoch()).count();
}

std::string cpu_model() {
  std::ifstream in("/proc/cpuinfo");
  std::string line;
  while (std::getline(in, line))
    if (line.rfind("model name", 0) == 0) {
      auto p = line.find(':');
      if (p != std::string::npos) {
        auto s = line.substr(p + 1);
        while (!s.empty() && s.front() == ' ') s.erase(0, 1);
        return s;
      }
    }
  return "unknown";
}

// Peak resident set size in MiB (VmHWM; ru_maxrss as a fallback).
double peak_rss_mib() {
  std::ifstream in("/proc/self/status");
  std::string line;
  while (std::getline(in, line))
    if (line.rfind("VmHWM:", 0) == 0) return std::stod(line.substr(6)) / 1024.0;
  rusage ru{};
  getrusage(RUSAGE_SELF, &ru);
  return ru.ru_maxrss / 1024.0;
}

// Best of `repeats` timings of f (after one untimed warm-up).
template <class F>
double best_time(int repeats, F&& f) {
  f();
  double best = 1e30;
  for (int r = 0; r < repeats; ++r) {
    double t0 = now_s();
    f();
    best = std::min(best, now_s() - t0);
  }
  return best;
}

// GFLOP/s of C = A B^T on the shape of Inpaint-E's fused qkv projection,
// [1026, 512] x [512, 1536], through product(m, n, k, a, b, c).
template <class Product>
double probe_gflops(Product&& product) {
  const int m = 1026, k = 512, n = 1536;
  std::vector<float> a(size_t(m) * k, 0.5f), b(size_t(n) * k, 0.25f), c(size_t(m) * n);
  auto run = [&] { product(m, n, k, a.data(), b.data(), c.data()); };
  // Warm up for half a second first: the first ~100 ms of wide-vector work
  // after idle run at about a third of the rate (clock and vector-unit ramp).
  for (double t0 = now_s(); now_s() - t0 < 0.5;) run();
  const double s = best_time(10, run);
  return 2.0 * m * n * k / s / 1e9;
}

// Our own product (nn::gemm).
double sgemm_gflops() {
  return probe_gflops([](int m, int n, int k, const float* a, const float* b, float* c) {
    nn::gemm(false, true, m, n, k, 1.f, a, k, b, k, 0.f, c, n);
  });
}

// The same product through OpenBLAS with its own threads: the rate of the
// machine's stock BLAS, a second floor to state the edit against. The engine
// never runs this path with more than one BLAS thread (see core/threads.cpp),
// so the count is set back to 1 afterwards.
double openblas_sgemm_gflops(int threads) {
  openblas_set_num_threads(threads);
  const double r = probe_gflops([](int m, int n, int k, const float* a, const float* b, float* c) {
    cblas_sgemm(CblasRowMajor, CblasNoTrans, CblasTrans, m, n, k, 1.f, a, k, b, k, 0.f, c, n);
  });
  openblas_set_num_threads(1);
  return r;
}

void fill(std::vector<float>& v, uint32_t seed, float lo, float hi) {
  uint32_t s = seed * 2654435761u + 1;
  for (auto& x : v) {
    s = s * 1664525u + 1013904223u;
    x = lo + (hi - lo) * float(s >> 8) / 16777216.f;
  }
}

// --paths: each kernel path this CPU supports, forced in turn, on the same
// model-shaped product and attention, in one run (ratios are what to read on
// a shared machine).
int run_paths(const BenchOptions& o) {
  const nn::KernelPath keep = nn::kernel_path();
  const bool keep_own = nn::avx2_own_gemm();
  nlohmann::ordered_json j;
  j["cpu"] = cpu_model();
  j["cpu_features"] = nn::cpu_features();
  j["threads"] = num_threads();
  if (!o.json)
    std::printf("cpu: %s (%s), threads: %d, default path: %s\n", cpu_model().c_str(), nn::cpu_features().c_str(),
                num_threads(), nn::kernel_path_name(keep));
  struct Variant {
    nn::KernelPath p;
    bool own;  // avx2: our GEMM for the products instead of OpenBLAS
  };
  for (Variant v : {Variant{nn::KernelPath::Portable, false}, Variant{nn::KernelPath::Avx2, false},
                    Variant{nn::KernelPath::Avx2, true}, Variant{nn::KernelPath::Avx512, false}}) {
    const nn::KernelPath p = v.p;
    if (!nn::kernel_path_supported(p)) continue;
    nn::set_kernel_path(p);
    nn::set_avx2_own_gemm(v.own);
    const std::string name = std::string(nn::kernel_path_name(p)) + (v.own ? "+own-gemm" : "");
    const double g = sgemm_gflops();
    const int at = 1024, aw = 512;
    nn::AttentionSpec sp{aw, 8, nn::QkvLayout::PerHeadFused, false};
    std::vector<float> qkv(size_t(at) * 3 * aw), aout(size_t(at) * aw);
    fill(qkv, 7, -1.f, 1.f);
    nn::AttentionScratch sc;
    const double ta = best_time(o.repeats, [&] { nn::attention(sp, qkv.data(), at, aout.data(), sc); });
    const double fa = 4.0 * at * double(at) * aw;
    j["paths"][name] = {{"gemm", nn::gemm_backend()}, {"sgemm_gflops", g},
                                           {"attention_1024_s", ta}, {"attention_1024_gflops", fa / ta / 1e9}};
    if (!o.json)
      std::printf("  %-16s products %-18s gemm 1026x512 * 512x1536: %6.1f GFLOP/s; attention 8x64 over %d tokens: "
                  "%.4f s (%.1f GFLOP/s)\n",
                  name.c_str(), nn::gemm_backend().c_str(), g, at, ta, fa / ta / 1e9);
  }
  nn::set_kernel_path(keep);
  nn::set_avx2_own_gemm(keep_own);
  if (o.json) std::printf("%s\n", j.dump().c_str());
  return 0;
}

// Point-E's SDF model at the real config (point_e/models/configs.py "sdf") on a
// 4096-point cloud: the encoder once, then grid^3 queries in batches of 4096 as
// marching_cubes_mesh runs them.
struct SdfBench {
  double encode_s = 0, grid_s = 0, measured_s = 0, gflops = 0;
  int batches = 0, measured = 0;
};

SdfBench bench_sdf(const BenchOptions& o) {
  SdfBench r;
  const model::SdfConfig cfg = synth::real_sdf_config();
  model::SdfModel sdf = synth::random_sdf(cfg, 21);
  const int n = cfg.n_ctx;
  std::vector<float> cloud(3 * size_t(n));
  fill(cloud, 22, -0.45f, 0.45f);
  model::SdfEncoded enc;
  r.encode_s = best_time(1, [&] { sdf.encode(cloud, enc); });
  const int g = o.sdf_grid, batch = 4096;
  const size_t total = size_t(g) * g * g;
  r.batches = int((total + batch - 1) / batch);
  r.measured = o.sdf_batches > 0 ? std::min(o.sdf_batches, r.batches) : r.batches;
  std::vector<float> out(batch);
  size_t queries = 0;
  const double t0 = now_s();
  for (int b = 0; b < r.measured; ++b) {
    const size_t start = size_t(b) * batch, count = std::min<size_t>(batch, total - start);
    auto q = model::sdf_grid_coords(g, 1.02, start, count);
    sdf.predict(enc, q, std::span<float>(out.data(), count));
    queries += count;
  }
  r.measured_s = now_s() - t0;
  r.grid_s = r.measured_s * double(total) / double(queries);
  r.gflops = sdf.predict_flops(int(queries), n) / r.measured_s / 1e9;
  return r;
}

int run_bench(const BenchOptions& o) {
  if (o.paths) return run_paths(o);
  const Reference ref_figures = read_reference(o.reference);  // before any work: a bad file fails at once
  const int threads = num_threads();
  if (o.sdf_only) {
    const SdfBench b = bench_sdf(o);
    nlohmann::ordered_json j;
    j["cpu"] = cpu_model();
    j["threads"] = threads;
    j["gemm"] = nn::gemm_backend();
    j["sdf_encode_s"] = b.encode_s;
    j["sdf_grid_s"] = b.grid_s;
    j["sdf_grid_size"] = o.sdf_grid;
    j["sdf_grid_batches_timed"] = b.measured;
    j["sdf_grid_batches"] = b.batches;
    j["sdf_grid_gflops"] = b.gflops;
    std::printf("%s\n", o.json ? j.dump().c_str() : j.dump(2).c_str());
    return 0;
  }
  // --edit also loads a CLIP-sized text tower (below); its file is written
  // first, before the models are in memory, so the writer's buffer does not
  // raise the peak RSS.
  const fs::path clip_tmp = fs::temp_directory_path() / ("blendedpc-bench-clip-" + std::to_string(::getpid()) + ".safetensors");
  if (o.edit)
    synth::tiny_clip_text_weights(768, 12, 12, 768, synth::learn_bpe_merges(synth::default_prompt_corpus(), 200), 7)
        .write(clip_tmp);
  const double sgemm = sgemm_gflops();
  const double sgemm_blas = openblas_sgemm_gflops(threads);
  if (!o.json)
    std::printf("cpu: %s, threads: %d, kernels: %s, GEMM: %s\ngemm 1026x512 * 512x1536: %.1f GFLOP/s (OpenBLAS, %d threads: %.1f)\n",
                cpu_model().c_str(), threads, nn::kernel_path_name(nn::kernel_path()), nn::gemm_backend().c_str(), sgemm,
                threads, sgemm_blas);

  // Inpaint-E at the real size (base40M-textvec + 12 control blocks); the
  // unused backbone.resblocks are not generated.
  const model::InpaintEConfig icfg = synth::inpaint_e_config(512, 12, 8, 1024, /*plain_blocks=*/false);
  double t_gen = now_s();
  model::InpaintE inpaint = synth::random_inpaint_e(icfg, 1, 2);
  t_gen = now_s() - t_gen;
  const int n = icfg.n_points;
  std::vector<float> x(2 * 6 * n), emb(2 * icfg.clip_dim, 0.f), guidance(6 * n), out(2 * 12 * n);
  fill(x, 1, -1.f, 1.f);
  fill(guidance, 2, -0.4f, 0.4f);
  for (int i = 0; i < icfg.clip_dim; ++i) emb[i] = 1.f / std::sqrt(float(icfg.clip_dim));  // text half; second row 0
  std::vector<int> t = {700, 700};
  double t_prepare = now_s();
  model::GuidanceCache cache = inpaint.prepare_guidance(guidance);  // once per sampling pass
  t_prepare = now_s() - t_prepare;
  const std::vector<int> shared = {0, 0};
  const double t_cfg = best_time(o.repeats, [&] { inpaint.forward(x, t, emb, cache, shared, out); });
  std::vector<float> g2(2 * 6 * n);
  std::copy(guidance.begin(), guidance.end(), g2.begin());
  std::copy(guidance.begin(), guidance.end(), g2.begin() + 6 * n);
  const double t_uncached = best_time(1, [&] { inpaint.forward_uncached(x, t, emb, g2, out); });
  const double f_cfg = inpaint.forward_flops(2, true), f_unc = inpaint.forward_flops(2, false);
  if (!o.json) {
    std::printf("inpaint-e (W %d, L %d, H %d, %d tokens): weights generated in %.2f s, guidance prepared in %.3f s\n",
                icfg.width, icfg.layers, icfg.heads, icfg.tokens(), t_gen, t_prepare);
    std::printf("  CFG-pair forward (cached guidance): %.3f s, %.1f GFLOP, %.1f GFLOP/s (%.0f %% of sgemm)%s\n",
                t_cfg, f_cfg / 1e9, f_cfg / t_cfg / 1e9, 100 * f_cfg / t_cfg / 1e9 / sgemm,
                ref_figures.vs("inpaint_e_cfg_forward_s", t_cfg).c_str());
    std::printf("  CFG-pair forward (uncached):        %.3f s, %.1f GFLOP, %.1f GFLOP/s\n", t_uncached,
                f_unc / 1e9, f_unc / t_uncached / 1e9);
  }

  double t_up = 0, f_up = 0, f_up_upstream = 0, t_up16_out = 0, dev_up16_out = 0;
  model::UpsamplerConfig ucfg = synth::upsampler_config(512, 12, 8, 3072, 1024);
  if (!o.skip_upsampler) {
    model::Upsampler up = synth::random_upsampler(ucfg, 2, 1);
    std::vector<float> ux(6 * ucfg.n_points), low(6 * ucfg.cond_points), uout(12 * ucfg.n_points);
    fill(ux, 3, -1.f, 1.f);
    fill(low, 4, 0.f, 0.4f);
    std::vector<int> ut = {500};
    t_up = best_time(std::max(1, o.repeats - 1), [&] { up.forward(ux, ut, low, uout); });
    {
      const nn::Precision keep = nn::precision();
      nn::set_precision(nn::Precision::BF16);
      if (nn::precision() == nn::Precision::BF16) {
        nn::set_precision(nn::Precision::F32);
        std::vector<float> ref(uout.size()), out16(uout.size());
        up.forward(ux, ut, low, ref);
        nn::set_precision(nn::Precision::BF16);
        t_up16_out = best_time(std::max(1, o.repeats - 1), [&] { up.forward(ux, ut, low, out16); });
        dev_up16_out = rel_dev(ref, out16);
      }
      nn::set_precision(keep);
    }
    f_up = up.forward_flops(1);
    f_up_upstream = up.upstream_forward_flops(1);
    if (!o.json)
      std::printf("upsampler (%d tokens, computed as %d): forward %.3f s, %.1f GFLOP (upstream sequence %.1f), "
                  "%.1f GFLOP/s (%.0f %% of sgemm)%s\n",
                  ucfg.tokens(), ucfg.collapsed_tokens(), t_up, f_up / 1e9, f_up_upstream / 1e9, f_up / t_up / 1e9,
                  100 * f_up / t_up / 1e9 / sgemm, ref_figures.vs("upsampler_forward_s", t_up).c_str());
  }
  // ---- attention alone: 64-wide heads over the upsampler's 4098 computed tokens
  // (the uncollapsed upstream sequence too, 4353 tokens)
  auto time_attention = [&](int at, double& secs, double& flop) {
    const int aw = 512;
    nn::AttentionSpec sp{aw, 8, nn::QkvLayout::PerHeadFused, false};
    std::vector<float> qkv(size_t(at) * 3 * aw), aout(size_t(at) * aw);
    fill(qkv, 7, -1.f, 1.f);
    nn::AttentionScratch sc;
    secs = best_time(o.repeats, [&] { nn::attention(sp, qkv.data(), at, aout.data(), sc); });
    flop = 4.0 * at * double(at) * aw;
    if (!o.json)
      std::printf("attention (8 heads of 64 over %d tokens): %.3f s, %.1f GFLOP/s (%.0f %% of sgemm)\n", at,
                  secs, flop / secs / 1e9, 100 * flop / secs / 1e9 / sgemm);
  };
  double t_att = 0, f_att = 0, t_att_full = 0, f_att_full = 0;
  time_attention(ucfg.tokens(), t_att_full, f_att_full);
  time_attention(ucfg.collapsed_tokens(), t_att, f_att);

  // ---- the same forwards with bf16 products (the fast profile), and how far they move
  const nn::Precision user_precision = nn::precision();
  nn::set_precision(nn::Precision::BF16);
  const bool have_bf16 = nn::precision() == nn::Precision::BF16;
  double t_cfg16 = 0, t_up16 = 0, dev_cfg16 = 0, dev_up16 = 0;
  if (have_bf16) {
    std::vector<float> ref = out;
    nn::set_precision(nn::Precision::F32);
    inpaint.forward(x, t, emb, cache, shared, ref);
    nn::set_precision(nn::Precision::BF16);
    std::vector<float> out16(out.size());
    t_cfg16 = best_time(o.repeats, [&] { inpaint.forward(x, t, emb, cache, shared, out16); });
    dev_cfg16 = rel_dev(ref, out16);
    t_up16 = t_up16_out;
    dev_up16 = dev_up16_out;
    if (!o.json) {
      std::printf("bf16 products: Inpaint-E CFG-pair forward %.3f s (%.2fx fp32), output deviation %.2e of max|fp32|\n",
                  t_cfg16, t_cfg / t_cfg16, dev_cfg16);
      if (t_up16 > 0)
        std::printf("bf16 products: upsampler forward %.3f s (%.2fx fp32), output deviation %.2e of max|fp32|\n", t_up16,
                    t_up / t_up16, dev_up16);
    }
  }
  nn::set_precision(user_precision);

  // ---- the edit: copy pass (2n-1 calls), edit pass from tau = n - t_r, upsampler (2n-1 calls)
  constexpr int kSteps = 64, kTr = 20;
  const int64_t full_base_calls = (2 * kSteps - 1) + (2 * kTr - 1);  // 127 + 39
  const int64_t full_up_calls = 2 * kSteps - 1;
  const double floor_flop = double(full_base_calls) * f_cfg + double(full_up_calls) * f_up;
  double edit_s = 0, edit_base_call_s = 0, edit_up_call_s = 0, edit_measured_s = 0;
  double sgemm_before = 0, sgemm_after = 0, sgemm_edit = 0, floor_s = 0, floor_fastest_s = 0;
  double blas_before = 0, blas_after = 0, floor_blas_s = 0;
  int edit_steps = 0;
  std::vector<std::pair<std::string, double>> knob_seconds;
  struct KnobDeviation {
    std::string name;
    double seconds, max_disp, max_disp_edited, max_disp_kept, chamfer, chamfer_edited, chamfer_kept;
  };
  std::vector<KnobDeviation> deviations;
  if (o.edit) {
    if (o.skip_upsampler) throw InputError("--edit", "needs the upsampler (drop --no-upsampler)");
    model::Upsampler up = synth::random_upsampler(ucfg, 2, 1);
    // A CLIP ViT-L/14-sized text tower (width 768, 12 layers, 12 heads; a
    // small BPE vocabulary, as only the prompt's embedding rows are touched
    // anyway), loaded and run on two prompts and kept for the edit, so the
    // peak RSS counts all three models.
    model::ClipTextEncoder clip(weights::SafeTensorsFile::open(clip_tmp));
    fs::remove(clip_tmp);  // stays mapped until the encoder goes
    {
      text::Tokenizer tok = text::Tokenizer::from_merges_text(clip.embedded_merges(), -1, clip_tmp.string());
      const double c0 = now_s();
      clip.encode(tok.tokenize("COPY", clip.config().context));
      clip.encode(tok.tokenize("a chair with shorter legs", clip.config().context));
      if (!o.json) std::printf("clip text (W 768, L 12, H 12): two prompts encoded in %.3f s\n", now_s() - c0);
    }
    edit::EditInputs in;
    in.full_guidance.resize(size_t(6) * n);
    fill(in.full_guidance, 5, -0.4f, 0.4f);
    for (int i = 3 * n; i < 6 * n; ++i) in.full_guidance[size_t(i)] = 0.f;  // RGB 0
    for (int i = 0; i < n / 4; ++i) in.part_indices.push_back(i * 4);
    in.copy_text.assign(size_t(icfg.clip_dim), 1.f / std::sqrt(float(icfg.clip_dim)));
    in.edit_text = in.copy_text;
    in.edit_text[0] = -in.edit_text[0];
    edit::EditOptions eo;
    edit_steps = std::clamp(o.steps, 2, kSteps);
    eo.steps = edit_steps;
    eo.upsample_steps = edit_steps;
    eo.t_r = std::max(1, int(std::lround(double(kTr) * edit_steps / kSteps)));
    ProgressBar bar(!o.json);
    // Per-call times from a short measured edit, in each precision.
    auto measure = [&](nn::Precision p, double& base_s, double& up_s) {
      const nn::Precision keep = nn::precision();
      nn::set_precision(p);
      diffusion::SeededNoise noise(0);
      double t0 = now_s();
      edit::EditResult r = edit::run_edit({&inpaint, &up}, in, eo, noise, bar.callback());
      const double total = now_s() - t0;
      base_s = (r.seconds_copy + r.seconds_edit) / double(r.base_calls);
      up_s = r.seconds_upsample / double(r.upsampler_calls);
      nn::set_precision(keep);
      return total;
    };
    // The machine's rate drifts (a shared host): probe again right before and
    // after the measured edit, and take the floor from those two.
    blas_before = openblas_sgemm_gflops(threads);
    sgemm_before = sgemm_gflops();
    edit_measured_s = measure(nn::Precision::F32, edit_base_call_s, edit_up_call_s);
    sgemm_after = sgemm_gflops();
    blas_after = openblas_sgemm_gflops(threads);
    sgemm_edit = 0.5 * (sgemm_before + sgemm_after);
    floor_s = floor_flop / (sgemm_edit * 1e9);
    floor_blas_s = floor_flop / (0.5 * (blas_before + blas_after) * 1e9);
    floor_fastest_s = floor_flop / (std::max({sgemm, sgemm_before, sgemm_after}) * 1e9);
    edit_s = edit_steps == kSteps && eo.t_r == kTr
                 ? edit_measured_s
                 : edit_base_call_s * double(full_base_calls) + edit_up_call_s * double(full_up_calls);
    double base16 = edit_base_call_s, up16 = edit_up_call_s;
    if (have_bf16) measure(nn::Precision::BF16, base16, up16);
    if (!o.json) {
      std::printf("edit (full size, %d steps, t_r %d: %lld Inpaint-E CFG calls + %lld upsampler calls)%s: %.1f s = %.1f min\n",
                  kSteps, kTr, (long long)full_base_calls, (long long)full_up_calls,
                  edit_steps == kSteps ? "" : " extrapolated from a shorter run", edit_s, edit_s / 60);
      std::printf("  measured %d steps per stage in %.1f s: %.3f s per Inpaint-E call, %.3f s per upsampler call\n",
                  edit_steps, edit_measured_s, edit_base_call_s, edit_up_call_s);
      std::printf("  sgemm probes: %.1f GFLOP/s at the start, %.1f right before the edit, %.1f right after%s\n", sgemm,
                  sgemm_before, sgemm_after,
                  std::abs(sgemm_before - sgemm_after) > 0.05 * sgemm_edit ? " (the machine's speed moved: ratio uncertain)" : "");
      std::printf("  fp32 floor (%.1f TFLOP at the mean of the probes around the edit, %.1f GFLOP/s): %.1f s -> %.2fx the floor"
                  " (%.2fx against the fastest probe)\n",
                  floor_flop / 1e12, sgemm_edit, floor_s, edit_s / floor_s, edit_s / floor_fastest_s);
      std::printf("  fp32 floor at OpenBLAS's rate (%.1f / %.1f GFLOP/s around the edit): %.1f s"
                  " -> %.2fx that floor\n",
                  blas_before, blas_after, floor_blas_s, edit_s / floor_blas_s);
      if (ref_figures.has("edit_s"))
        std::printf("  reference %s: edit %.1f s, %.2fx this edit's time\n", ref_figures.label.c_str(),
                    ref_figures.get("edit_s"), ref_figures.get("edit_s") / edit_s);
      std::printf("  fast-profile knobs (per-call times measured in each precision; bf16 %.3f s / %.3f s per call):\n",
                  base16, up16);
    }
    for (const Knob& k : kKnobs) {
      const bool b16 = k.precision == nn::Precision::BF16;
      if (b16 && !have_bf16) continue;
      const double est = double(base_calls(k)) * (b16 ? base16 : edit_base_call_s) +
                         double(up_calls(k)) * (b16 ? up16 : edit_up_call_s);
      knob_seconds.push_back({k.name, est});
      if (!o.json)
        std::printf("    %-40s %7.1f s = %5.1f min%s\n", k.name, est, est / 60, ref_figures.vs("edit_s", est).c_str());
    }
  }
  // ---- deviation of each knob from full fidelity, on a mid-size model (full runs, same seed)
  if (o.deviation) {
    if (o.skip_upsampler) throw InputError("--deviation", "needs the upsampler (drop --no-upsampler)");
    const model::InpaintEConfig dcfg = synth::inpaint_e_config(o.dev_width, o.dev_layers, o.dev_heads, 1024, false);
    const model::UpsamplerConfig ducfg = synth::upsampler_config(o.dev_width, o.dev_layers, o.dev_heads, 3072, 1024);
    model::InpaintE dbase = synth::random_inpaint_e(dcfg, 11, 2);
    model::Upsampler dup = synth::random_upsampler(ducfg, 12, 1);
    const int dn = dcfg.n_points;
    edit::EditInputs in;
    in.full_guidance.resize(size_t(6) * dn);
    fill(in.full_guidance, 5, -0.4f, 0.4f);
    for (int i = 3 * dn; i < 6 * dn; ++i) in.full_guidance[size_t(i)] = 0.f;
    std::vector<char> edited(size_t(dn), 0);
    for (int i = 0; i < dn / 4; ++i) {
      in.part_indices.push_back(i * 4);
      edited[size_t(i) * 4] = 1;
    }
    in.copy_text.assign(size_t(dcfg.clip_dim), 1.f / std::sqrt(float(dcfg.clip_dim)));
    in.edit_text = in.copy_text;
    in.edit_text[0] = -in.edit_text[0];
    ProgressBar bar(!o.json);
    std::vector<float> ref;
    if (!o.json)
      std::printf("deviation from full fidelity (mid-size random model W %d, L %d, H %d; full runs, seed 0; outputs "
                  "in model units, the cloud spans about 0.8):\n", o.dev_width, o.dev_layers, o.dev_heads);
    for (const Knob& k : kKnobs) {
      const bool b16 = k.precision == nn::Precision::BF16;
      if (b16 && !have_bf16) continue;
      edit::EditOptions eo;
      eo.steps = k.steps;
      eo.t_r = k.t_r;
      eo.upsample_steps = k.upsample_steps;
      const nn::Precision keep = nn::precision();
      nn::set_precision(k.precision);
      diffusion::SeededNoise noise(0);
      const double t0 = now_s();
      edit::EditResult r = edit::run_edit({&dbase, &dup}, in, eo, noise, bar.callback());
      const double secs = now_s() - t0;
      nn::set_precision(keep);
      const int P = int(r.samples.size() / 6);
      if (ref.empty()) {
        ref = r.samples;
        if (!o.json) std::printf("    %-40s %6.1f s (reference)\n", k.name, secs);
        continue;
      }
      // Region of each output point: base points by the mask; upsampled
      // points by the mask of their nearest base point (reference output).
      auto pt = [&](const std::vector<float>& v, int i) {
        return Eigen::Vector3f(v[size_t(i)], v[size_t(P + i)], v[size_t(2 * P + i)]);
      };
      std::vector<char> region(static_cast<size_t>(P), 0);
      for (int i = 0; i < P; ++i) {
        if (i < dn) {
          region[size_t(i)] = edited[size_t(i)];
          continue;
        }
        int best = 0;
        float bd = 1e30f;
        for (int j = 0; j < dn; ++j) {
          const float d = (pt(ref, i) - pt(ref, j)).squaredNorm();
          if (d < bd) bd = d, best = j;
        }
        region[size_t(i)] = edited[size_t(best)];
      }
      double maxd[2] = {0, 0};
      std::vector<Eigen::Vector3f> ra[2], rb[2];
      for (int i = 0; i < P; ++i) {
        const int g = region[size_t(i)];
        maxd[g] = std::max(maxd[g], double((pt(ref, i) - pt(r.samples, i)).norm()));
        ra[g].push_back(pt(ref, i));
        rb[g].push_back(pt(r.samples, i));
      }
      auto cd = [](const std::vector<Eigen::Vector3f>& a, const std::vector<Eigen::Vector3f>& b) {
        metrics::Coords ca(Eigen::Index(a.size()), 3), cb(Eigen::Index(b.size()), 3);
        for (size_t i = 0; i < a.size(); ++i) ca.row(Eigen::Index(i)) = a[i].transpose();
        for (size_t i = 0; i < b.size(); ++i) cb.row(Eigen::Index(i)) = b[i].transpose();
        return 1000.0 * metrics::chamfer_distance(ca, cb);
      };
      std::vector<Eigen::Vector3f> all_a = ra[0], all_b = rb[0];
      all_a.insert(all_a.end(), ra[1].begin(), ra[1].end());
      all_b.insert(all_b.end(), rb[1].begin(), rb[1].end());
      KnobDeviation d{k.name, secs, std::max(maxd[0], maxd[1]), maxd[1], maxd[0], cd(all_a, all_b), cd(ra[1], rb[1]),
                      cd(ra[0], rb[0])};
      deviations.push_back(d);
      if (!o.json)
        std::printf("    %-40s %6.1f s: max displacement %.4f (edited %.4f, kept %.4f); Chamfer x1000 %.3f "
                    "(edited %.3f, kept %.3f)\n",
                    k.name, secs, d.max_disp, d.max_disp_edited, d.max_disp_kept, d.chamfer, d.chamfer_edited,
                    d.chamfer_kept);
    }
  }
  SdfBench sdfb;
  if (!o.skip_sdf) {
    sdfb = bench_sdf(o);
    if (!o.json)
      std::printf("sdf (W 256, 8+4 layers, 4096 points): encode %.3f s; grid %d^3 = %.2f M queries: %.1f s "
                  "(%d of %d batches timed, %.1f GFLOP/s)\n",
                  sdfb.encode_s, o.sdf_grid, std::pow(double(o.sdf_grid), 3) / 1e6, sdfb.grid_s, sdfb.measured,
                  sdfb.batches, sdfb.gflops);
  }
  const double rss = peak_rss_mib();
  if (o.json) {
    nlohmann::ordered_json j;
    j["cpu"] = cpu_model();
    j["threads"] = threads;
    j["kernel_path"] = nn::kernel_path_name(nn::kernel_path());
    j["gemm"] = nn::gemm_backend();
    j["sgemm_gflops"] = sgemm;
    j["sgemm_openblas_gflops"] = sgemm_blas;
    j["inpaint_e_cfg_forward_s"] = t_cfg;
    j["inpaint_e_cfg_forward_gflop"] = f_cfg / 1e9;
    j["inpaint_e_cfg_forward_gflops"] = f_cfg / t_cfg / 1e9;
    j["inpaint_e_cfg_forward_uncached_s"] = t_uncached;
    j["inpaint_e_guidance_prepare_s"] = t_prepare;
    if (!o.skip_upsampler) {
      j["upsampler_forward_s"] = t_up;
      j["upsampler_forward_gflop"] = f_up / 1e9;
      j["upsampler_forward_gflops"] = f_up / t_up / 1e9;
    }
    if (o.edit) {
      j["edit_s"] = edit_s;
      j["edit_steps_measured"] = edit_steps;
      j["edit_measured_s"] = edit_measured_s;
      j["edit_base_call_s"] = edit_base_call_s;
      j["edit_upsampler_call_s"] = edit_up_call_s;
      j["sgemm_gflops_before_edit"] = sgemm_before;
      j["sgemm_gflops_after_edit"] = sgemm_after;
      j["fp32_floor_s"] = floor_s;
      j["edit_vs_floor"] = edit_s / floor_s;
      j["edit_vs_floor_fastest_probe"] = edit_s / floor_fastest_s;
      j["sgemm_openblas_gflops_before_edit"] = blas_before;
      j["sgemm_openblas_gflops_after_edit"] = blas_after;
      j["fp32_floor_openblas_s"] = floor_blas_s;
      j["edit_vs_floor_openblas"] = edit_s / floor_blas_s;
      for (auto& [name, secs] : knob_seconds) {
        j["knobs"][name] = {{"edit_s", secs}};
        if (ref_figures.has("edit_s")) j["knobs"][name]["reference_edit_s_ratio"] = ref_figures.get("edit_s") / secs;
      }
    }
    j["attention_s"] = t_att;
    j["attention_gflops"] = f_att / t_att / 1e9;
    j["attention_vs_sgemm"] = f_att / t_att / 1e9 / sgemm;
    j["attention_4353_s"] = t_att_full;
    j["attention_4353_vs_sgemm"] = f_att_full / t_att_full / 1e9 / sgemm;
    if (have_bf16) {
      j["bf16_inpaint_e_cfg_forward_s"] = t_cfg16;
      j["bf16_inpaint_e_deviation"] = dev_cfg16;
      if (t_up16 > 0) {
        j["bf16_upsampler_forward_s"] = t_up16;
        j["bf16_upsampler_deviation"] = dev_up16;
      }
    }
    for (auto& d : deviations)
      j["deviation"][d.name] = {{"seconds_mid_size", d.seconds},      {"max_displacement", d.max_disp},
                                {"max_displacement_edited", d.max_disp_edited}, {"max_displacement_kept", d.max_disp_kept},
                                {"chamfer_x1000", d.chamfer},         {"chamfer_x1000_edited", d.chamfer_edited},
                                {"chamfer_x1000_kept", d.chamfer_kept}};
    if (!o.skip_sdf) {
      j["sdf_encode_s"] = sdfb.encode_s;
      j["sdf_grid_s"] = sdfb.grid_s;
      j["sdf_grid_size"] = o.sdf_grid;
      j["sdf_grid_batches_timed"] = sdfb.measured;
      j["sdf_grid_batches"] = sdfb.batches;
      j["sdf_grid_gflops"] = sdfb.gflops;
    }
    j["peak_rss_mib"] = rss;
    if (!o.reference.empty()) {
      // reference value / this run's value for every figure both have (a time ratio > 1: this run is faster)
      j["reference"] = {{"file", o.reference}, {"label", ref_figures.label}};
      for (auto& [k, v] : ref_figures.values.items())
        if (j.contains(k) && j[k].is_number() && j[k].get<double>() != 0)
          j["reference"]["ratios"][k] = v.get<double>() / j[k].get<double>();
    }
    std::printf("%s\n", j.dump().c_str());
  } else {
    std::printf("peak RSS: %.0f MiB\n", rss);
  }
  return 0;
}

}  // namespace

void register_bench(CLI::App& app, Context& ctx) {
  auto o = std::make_shared<BenchOptions>();
  auto* sub = app.add_subcommand("bench", "Benchmark the models at full size (random weights in memory)");
  sub->add_flag("--json", o->json, "Print one JSON object");
  sub->add_flag("--edit", o->edit, "Also time a full-size edit (copy pass, edit pass from tau = 44, upsampler)");
  sub->add_option("--steps", o->steps, "With --edit: steps run per stage, 1 to 64; fewer than 64 are extrapolated")
      ->capture_default_str()
      ->check(CLI::Range(1, 64));
  sub->add_option("--repeats", o->repeats, "Timed runs per forward; the best is reported")->check(CLI::PositiveNumber);
  sub->add_flag("--no-upsampler", o->skip_upsampler, "Skip the upsampler forward");
  sub->add_flag("--deviation", o->deviation,
                "Run each fast-profile knob through a whole edit on a mid-size model and measure its deviation");
  sub->add_option("--dev-width", o->dev_width, "--deviation model width")->capture_default_str();
  sub->add_option("--dev-layers", o->dev_layers, "--deviation model layers")->capture_default_str();
  sub->add_option("--dev-heads", o->dev_heads, "--deviation model heads")->capture_default_str();
  sub->add_option("--reference", o->reference,
                  "JSON file of figures to compare with (keys of bench --json, e.g. another run's output; optional \"label\")");
  sub->add_flag("--paths", o->paths, "Only compare the kernel paths this CPU supports (product and attention)");
  sub->footer("Examples:\n"
              "  blendedpc bench\n"
              "  blendedpc bench --paths            # each kernel path this CPU supports, in one run\n"
              "  BLENDEDPC_KERNEL=portable blendedpc bench --edit --json\n");
  sub->add_flag("--sdf-only", o->sdf_only, "Only the SDF model's grid evaluation");
  sub->add_flag("--no-sdf", o->skip_sdf, "Skip the SDF model's grid evaluation (sdf_grid_s)");
  sub->add_option("--sdf-grid", o->sdf_grid, "SDF grid samples per side")->capture_default_str();
  sub->add_option("--sdf-batches", o->sdf_batches,
                  "SDF query batches (4096 each) timed; the whole grid is extrapolated from them (0 = all)")
      ->capture_default_str();
  add_common_flags(sub, ctx);
  sub->callback([&ctx, o] { ctx.run = [o] { return run_bench(*o); }; });
}

}  // namespace bpc::cli
