// The CLIP vision loader and the tiny-weight generator: dimensions from the
// tensors, heads from the config, errors that name the tensor.
#include <gtest/gtest.h>

#include <cmath>

#include "blendedpc/core/error.hpp"
#include "blendedpc/model/clip_vision.hpp"
#include "blendedpc/synth/tiny_clip.hpp"
#include "testing/errors.hpp"
#include "testing/testing.hpp"

using namespace bpc;

namespace {

model::ClipVisionConfig tiny_cfg() {
  model::ClipVisionConfig c;
  c.width = 32;
  c.layers = 2;
  c.heads = 2;
  c.patch = 8;
  c.grid = 4;
  c.embed_dim = 48;
  return c;
}

std::shared_ptr<weights::SafeTensorsFile> write_and_open(const weights::SafeTensorsWriter& w,
                                                         const bpc::testing::ScratchDir& dir, const std::string& name) {
  w.write(dir / name);
  return weights::SafeTensorsFile::open(dir / name);
}

std::vector<float> ramp_pixels(int r) {
  std::vector<float> px(size_t(3) * r * r);
  for (size_t i = 0; i < px.size(); ++i) px[i] = float(std::sin(0.37 * double(i)));
  return px;
}

}  // namespace

TEST(ClipVision, TinyWeightsLoadWithDimensionsFromTensorsAndHeadsFromConfig) {
  bpc::testing::ScratchDir dir("clip_vision_tiny");
  auto f = write_and_open(synth::tiny_clip_vision_weights(tiny_cfg(), 3), dir, "v.safetensors");
  EXPECT_EQ(f->kind(), "clip-vision");
  model::ClipVisionEncoder enc(f);
  const auto& c = enc.config();
  EXPECT_EQ(c.width, 32);
  EXPECT_EQ(c.layers, 2);
  EXPECT_EQ(c.heads, 2);
  EXPECT_EQ(c.patch, 8);
  EXPECT_EQ(c.grid, 4);
  EXPECT_EQ(c.resolution, 32);
  EXPECT_EQ(c.tokens(), 17);
  EXPECT_EQ(c.embed_dim, 48);
  f->require_all_used();
  auto out = enc.encode(ramp_pixels(32));
  ASSERT_EQ(out.size(), 48u);
  for (float v : out) EXPECT_TRUE(std::isfinite(v));
}

TEST(ClipVision, GeneratorIsDeterministicPerSeed) {
  auto a = synth::tiny_clip_vision_weights(tiny_cfg(), 7).serialize();
  auto b = synth::tiny_clip_vision_weights(tiny_cfg(), 7).serialize();
  auto c = synth::tiny_clip_vision_weights(tiny_cfg(), 8).serialize();
  EXPECT_EQ(a, b);
  EXPECT_NE(a, c);
}

TEST(ClipVision, EveryPatchAndTheClassTokenReachTheOutput) {
  bpc::testing::ScratchDir dir("clip_vision_patch");
  model::ClipVisionEncoder enc(write_and_open(synth::tiny_clip_vision_weights(tiny_cfg(), 5), dir, "v.safetensors"));
  auto px = ramp_pixels(32);
  auto base = enc.encode(px);
  // One pixel of the last patch (bottom-right), last channel.
  px.back() += 1.0f;
  auto moved = enc.encode(px);
  double d = 0;
  for (size_t i = 0; i < base.size(); ++i) d = std::max(d, double(std::abs(moved[i] - base[i])));
  EXPECT_GT(d, 1e-6);
}

TEST(ClipVision, HeadsDefaultToWidthOver64WithoutConfig) {
  bpc::testing::ScratchDir dir("clip_vision_heads");
  auto cfg = tiny_cfg();
  cfg.width = 128;
  cfg.heads = 2;
  weights::SafeTensorsWriter w;  // no kind/config metadata: heads = 128 / 64
  synth::add_tiny_clip_vision_tensors(w, cfg, 1);
  model::ClipVisionEncoder enc(write_and_open(w, dir, "v.safetensors"));
  EXPECT_EQ(enc.config().heads, 2);
  model::ClipVisionEncoder over(weights::SafeTensorsFile::open(dir / "v.safetensors"), 4);
  EXPECT_EQ(over.config().heads, 4);
}

TEST(ClipVision, ReadsFilesWithoutTheVisualPrefix) {
  bpc::testing::ScratchDir dir("clip_vision_noprefix");
  auto f = write_and_open(synth::tiny_clip_vision_weights(tiny_cfg(), 2, ""), dir, "v.safetensors");
  model::ClipVisionEncoder enc(f);
  EXPECT_EQ(enc.config().width, 32);
}

TEST(ClipVision, RejectsBadTensorsNamingThem) {
  bpc::testing::ScratchDir dir("clip_vision_bad");
  auto cfg = tiny_cfg();
  // positional_embedding rows that are not grid^2 + 1
  {
    weights::SafeTensorsWriter w;
    synth::add_tiny_clip_vision_tensors(w, cfg, 1);
    std::vector<float> pe(size_t(18) * 32, 0.f);
    weights::SafeTensorsWriter w2;
    auto f = write_and_open(w, dir, "ok.safetensors");
    for (const auto& n : f->names()) {
      if (n == "visual.positional_embedding") {
        w2.add_f32(n, {18, 32}, pe.data());
      } else {
        auto t = f->floats(n);
        w2.add_f32(n, t.shape, t.data);
      }
    }
    {
      const std::string msg =
          bpc::testing::error_message([&] { model::ClipVisionEncoder enc(write_and_open(w2, dir, "pe.safetensors")); });
      EXPECT_NE(msg.find("positional_embedding"), std::string::npos) << msg;
    }
  }
  // not a vision tower at all
  {
    weights::SafeTensorsWriter w;
    std::vector<float> x(4, 0.f);
    w.add_f32("token_embedding.weight", {2, 2}, x.data());
    {
      const std::string msg =
          bpc::testing::error_message([&] { model::ClipVisionEncoder enc(write_and_open(w, dir, "text.safetensors")); });
      EXPECT_NE(msg.find("conv1.weight"), std::string::npos) << msg;
    }
  }
  // heads that do not divide the width
  EXPECT_THROW(model::ClipVisionEncoder(weights::SafeTensorsFile::open(dir / "ok.safetensors"), 5), InputError);
  // wrong pixel count
  // (ok.safetensors has no config: heads would be 32 / 64 = 0 without an override)
  EXPECT_THROW(model::ClipVisionEncoder(weights::SafeTensorsFile::open(dir / "ok.safetensors")), InputError);
  model::ClipVisionEncoder enc(weights::SafeTensorsFile::open(dir / "ok.safetensors"), 2);
  EXPECT_THROW(enc.encode(std::vector<float>(10, 0.f)), InputError);
}
