// Unit tests of the model module on generated tiny weights: loader
// strictness, the generators, the guidance cache's exactness against the
// uncached reference path, and the no-allocation contract of the forwards.
#include <atomic>
#include <cmath>
#include <cstdlib>
#include <new>

#include "blendedpc/core/error.hpp"
#include "blendedpc/synth/random_weights.hpp"
#include "model_test_util.hpp"
#include "testing/errors.hpp"
#include "testing/testing.hpp"

// Counts operator new calls (the forwards must allocate nothing once warm).
// GCC flags the malloc/free pair of a replaced operator new once inlined.
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
static std::atomic<long> g_allocations{0};
void* operator new(size_t n) {
  ++g_allocations;
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, size_t) noexcept { std::free(p); }

using namespace bpc;
using namespace bpc::model;
using namespace bpc::synth;

namespace {

std::vector<float> pattern(size_t n, float scale, uint32_t seed) {
  std::vector<float> v(n);
  uint32_t s = seed * 2654435761u + 7;
  for (auto& x : v) {
    s = s * 1664525u + 1013904223u;
    x = scale * (float(s >> 8) / 16777216.f * 2.f - 1.f);
  }
  return v;
}

const InpaintEConfig kTiny = inpaint_e_config(32, 2, 4, 40);
const UpsamplerConfig kTinyUp = upsampler_config(32, 2, 2, 48, 16);

std::string load_error(const std::filesystem::path& p, bool upsampler = false) {
  return bpc::testing::error_message([&] {
    if (upsampler)
      Upsampler::load(p);
    else
      InpaintE::load(p);
  });
}

// A copy of a writer's tensors with one changed: dropped, reshaped or added.
weights::SafeTensorsWriter edited(const std::filesystem::path& src, const std::string& drop,
                                  const std::string& add = "") {
  auto f = weights::SafeTensorsFile::open(src);
  weights::SafeTensorsWriter wr;
  for (auto& n : f->names()) {
    if (n == drop) continue;
    auto v = test::floats(*f, n);
    wr.add_f32(n, f->info(n).shape, v.data());
  }
  if (!add.empty()) {
    float one = 1.f;
    wr.add_f32(add, {1}, &one);
  }
  for (auto& [k, v] : f->metadata()) wr.set_metadata(k, v);
  return wr;
}

}  // namespace

TEST(InpaintELoader, ReadsConfigFromTensorShapesAndMetadata) {
  bpc::testing::ScratchDir dir("model");
  tiny_inpaint_e_weights(kTiny, 1).write(dir / "m.safetensors");
  InpaintE m = InpaintE::load(dir / "m.safetensors");
  EXPECT_EQ(m.config().width, 32);
  EXPECT_EQ(m.config().layers, 2);
  EXPECT_EQ(m.config().heads, 4);
  EXPECT_EQ(m.config().n_points, 40);
  EXPECT_EQ(m.config().clip_dim, 768);
  EXPECT_TRUE(m.config().plain_blocks);
}

TEST(InpaintELoader, RejectsUnexpectedTensorNamingIt) {
  bpc::testing::ScratchDir dir("model");
  tiny_inpaint_e_weights(kTiny, 1).write(dir / "m.safetensors");
  edited(dir / "m.safetensors", "", "backbone.ctrl_resblocks.0.attn.extra").write(dir / "x.safetensors");
  EXPECT_NE(load_error(dir / "x.safetensors").find("backbone.ctrl_resblocks.0.attn.extra"), std::string::npos);
}

TEST(InpaintELoader, RejectsMissingTensorNamingIt) {
  bpc::testing::ScratchDir dir("model");
  tiny_inpaint_e_weights(kTiny, 1).write(dir / "m.safetensors");
  edited(dir / "m.safetensors", "backbone.ctrl_resblocks.1.attn.c_q2.bias").write(dir / "x.safetensors");
  EXPECT_NE(load_error(dir / "x.safetensors").find("backbone.ctrl_resblocks.1.attn.c_q2.bias"), std::string::npos);
}

TEST(InpaintELoader, RejectsWrongShapeNamingTheTensor) {
  bpc::testing::ScratchDir dir("model");
  tiny_inpaint_e_weights(kTiny, 1).write(dir / "m.safetensors");
  auto f = weights::SafeTensorsFile::open(dir / "m.safetensors");
  weights::SafeTensorsWriter wr;
  for (auto& n : f->names()) {
    auto v = test::floats(*f, n);
    auto shape = f->info(n).shape;
    if (n == "backbone.ctrl_resblocks.0.attn.c_kv.weight") shape = {shape[1], shape[0]};
    wr.add_f32(n, shape, v.data());
  }
  for (auto& [k, v] : f->metadata()) wr.set_metadata(k, v);
  wr.write(dir / "x.safetensors");
  EXPECT_NE(load_error(dir / "x.safetensors").find("backbone.ctrl_resblocks.0.attn.c_kv.weight"), std::string::npos);
}

TEST(InpaintELoader, PlainBlocksAreOptional) {
  bpc::testing::ScratchDir dir("model");
  tiny_inpaint_e_weights(inpaint_e_config(32, 2, 4, 40, false), 1).write(dir / "m.safetensors");
  InpaintE m = InpaintE::load(dir / "m.safetensors");
  EXPECT_FALSE(m.config().plain_blocks);
  std::vector<float> x(6 * 40), emb(768), out(12 * 40);
  std::vector<int> t = {3};
  EXPECT_THROW(m.forward_plain(x, t, emb, out), InputError);
}

TEST(ModelLoader, ChecksTheKindUnlessToldNot) {
  bpc::testing::ScratchDir dir("model");
  tiny_upsampler_weights(kTinyUp, 1).write(dir / "u.safetensors");
  tiny_inpaint_e_weights(kTiny, 1).write(dir / "m.safetensors");
  EXPECT_NE(load_error(dir / "u.safetensors").find("expected 'inpaint-e'"), std::string::npos);
  EXPECT_NE(load_error(dir / "m.safetensors", true).find("expected 'upsampler'"), std::string::npos);
  // Without kind and config metadata the heads must be given.
  edited(dir / "m.safetensors", "").write(dir / "copy.safetensors");
  auto f = weights::SafeTensorsFile::open(dir / "m.safetensors");
  weights::SafeTensorsWriter bare;
  for (auto& n : f->names()) bare.add_f32(n, f->info(n).shape, test::floats(*f, n).data());
  bare.write(dir / "bare.safetensors");
  LoadOptions o;
  o.check_kind = false;
  EXPECT_THROW(InpaintE::load(dir / "bare.safetensors", o), InputError);
  o.heads = 4;
  EXPECT_EQ(InpaintE::load(dir / "bare.safetensors", o).config().heads, 4);
}

TEST(RandomWeights, InMemoryModelEqualsTheWrittenTinyFile) {
  bpc::testing::ScratchDir dir("model");
  tiny_inpaint_e_weights(kTiny, 7).write(dir / "m.safetensors");
  InpaintE file_model = InpaintE::load(dir / "m.safetensors");
  InpaintE mem_model = random_inpaint_e(kTiny, 7);
  const int n = kTiny.n_points;
  auto x = pattern(2 * 6 * n, 1.f, 1), g = pattern(2 * 6 * n, 0.4f, 2), emb = pattern(2 * 768, 0.04f, 3);
  std::vector<int> t = {900, 12};
  std::vector<float> a(2 * 12 * n), b(a.size());
  file_model.forward(x, t, emb, g, a);
  mem_model.forward(x, t, emb, g, b);
  EXPECT_EQ(a, b);
  for (float v : a) ASSERT_TRUE(std::isfinite(v));
  // A different seed gives a different model.
  InpaintE other = random_inpaint_e(kTiny, 8);
  other.forward(x, t, emb, g, b);
  EXPECT_NE(a, b);
}

TEST(InpaintE, CachedGuidanceEqualsTheUncachedReference) {
  InpaintE m = random_inpaint_e(kTiny, 3);
  const int n = kTiny.n_points;
  auto x = pattern(2 * 6 * n, 1.f, 4), g = pattern(2 * 6 * n, 0.4f, 5), emb = pattern(2 * 768, 0.04f, 6);
  std::fill(emb.begin() + 768, emb.end(), 0.f);
  std::vector<int> t = {1023, 0};
  std::vector<float> ref(2 * 12 * n), out(ref.size());
  m.forward_uncached(x, t, emb, g, ref);
  m.forward(x, t, emb, g, out);
  BPC_EXPECT_CLOSE("per-item guidance", out.data(), ref.data(), out.size(), 1e-5);
  // Prepared once, shared by both items (the CFG pair) and reused across calls.
  std::vector<float> g_shared(g.begin(), g.begin() + 6 * n), g_pair(2 * 6 * n);
  std::copy(g_shared.begin(), g_shared.end(), g_pair.begin());
  std::copy(g_shared.begin(), g_shared.end(), g_pair.begin() + 6 * n);
  GuidanceCache cache = m.prepare_guidance(g_shared);
  EXPECT_EQ(cache.clouds(), 1);
  for (int step_t : {1023, 511, 0}) {
    t = {step_t, step_t};
    m.forward_uncached(x, t, emb, g_pair, ref);
    m.forward(x, t, emb, cache, {}, out);
    BPC_EXPECT_CLOSE("shared cache, t = " + std::to_string(step_t), out.data(), ref.data(), out.size(), 1e-5);
  }
}

TEST(InpaintE, GuidanceChangesTheOutputAndPointOrderMatters) {
  // zero_conv mixes token positions: the model is not permutation-equivariant.
  InpaintE m = random_inpaint_e(kTiny, 3);
  const int n = kTiny.n_points;
  auto x = pattern(6 * n, 1.f, 4), g = pattern(6 * n, 0.4f, 5), emb = pattern(768, 0.04f, 6);
  std::vector<int> t = {400};
  std::vector<float> a(12 * n), b(12 * n);
  m.forward(x, t, emb, g, a);
  auto g2 = g;
  for (int c = 0; c < 6; ++c) std::swap(g2[size_t(c) * n], g2[size_t(c) * n + 1]);
  m.forward(x, t, emb, g2, b);
  EXPECT_NE(a, b);
}

TEST(InpaintE, RejectsMismatchedInputSizes) {
  InpaintE m = random_inpaint_e(kTiny, 3);
  const int n = kTiny.n_points;
  std::vector<float> x(6 * n), g(6 * n), emb(768), out(12 * n);
  std::vector<int> t = {1, 2};  // batch 2, buffers for 1
  EXPECT_THROW(m.forward(x, t, emb, g, out), InputError);
  t = {1};
  std::vector<float> short_out(12 * n - 1);
  EXPECT_THROW(m.forward(x, t, emb, g, short_out), InputError);
  EXPECT_THROW(m.forward(x, t, emb, g, out, 13), InputError);
}

TEST(InpaintE, ForwardsAllocateNothingOnceWarm) {
  InpaintE m = random_inpaint_e(kTiny, 3, 2);
  const int n = kTiny.n_points;
  auto x = pattern(2 * 6 * n, 1.f, 4), g = pattern(2 * 6 * n, 0.4f, 5), emb = pattern(2 * 768, 0.04f, 6);
  std::vector<int> t = {700, 700}, cloud_of = {0, 0};
  std::vector<float> out(2 * 12 * n);
  GuidanceCache cache = m.prepare_guidance(std::span<const float>(g.data(), 6 * n));
  m.forward(x, t, emb, g, out);
  m.forward(x, t, emb, cache, cloud_of, out);
  m.forward_plain(x, t, emb, out);
  const long before = g_allocations.load();
  m.forward(x, t, emb, cache, cloud_of, out);
  m.forward(x, t, emb, g, out);
  m.forward_plain(x, t, emb, out);
  EXPECT_EQ(g_allocations.load() - before, 0);
}

TEST(Upsampler, LoadsTinyFileAndAllocatesNothingOnceWarm) {
  bpc::testing::ScratchDir dir("model");
  tiny_upsampler_weights(kTinyUp, 5).write(dir / "u.safetensors");
  Upsampler u = Upsampler::load(dir / "u.safetensors");
  EXPECT_EQ(u.config().width, 32);
  EXPECT_EQ(u.config().heads, 2);
  EXPECT_EQ(u.config().n_points, 48);
  EXPECT_EQ(u.config().cond_points, 16);
  EXPECT_EQ(u.config().tokens(), 1 + 256 + 16 + 48);
  Upsampler mem = random_upsampler(kTinyUp, 5);
  auto x = pattern(6 * 48, 1.f, 1), low = pattern(6 * 16, 100.f, 2);
  std::vector<int> t = {800};
  std::vector<float> a(12 * 48), b(a.size());
  u.forward(x, t, low, a);
  mem.forward(x, t, low, b);
  EXPECT_EQ(a, b);
  for (float v : a) ASSERT_TRUE(std::isfinite(v));
  const long before = g_allocations.load();
  u.forward(x, t, low, a);
  EXPECT_EQ(g_allocations.load() - before, 0);
}

TEST(Upsampler, EpsOnlyOutputIsTheFirstSixChannels) {
  Upsampler u = random_upsampler(kTinyUp, 5);
  auto x = pattern(6 * 48, 1.f, 1), low = pattern(6 * 16, 100.f, 2);
  std::vector<int> t = {300};
  std::vector<float> full(12 * 48), eps(6 * 48);
  u.forward(x, t, low, full);
  u.forward(x, t, low, eps, 6);
  BPC_EXPECT_CLOSE("eps channels", eps.data(), full.data(), eps.size(), 1e-6);
}
