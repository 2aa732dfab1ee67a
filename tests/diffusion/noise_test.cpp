// Noise sources: the seeded generator's determinism and moments, skip parity,
// recording + file round trip, the replay rules, the per-stage streams.
#include "blendedpc/diffusion/noise.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "blendedpc/core/error.hpp"
#include "blendedpc/core/random.hpp"
#include "blendedpc/weights/safetensors.hpp"
#include "testing/errors.hpp"
#include "testing/testing.hpp"

using namespace bpc::diffusion;

TEST(SeededNoise, SameSeedSameValuesOtherSeedOtherValues) {
  SeededNoise a(7), b(7), c(8);
  std::vector<float> va(1001), vb(1001), vc(1001);
  NoiseRole r = NoiseRole::x_T("sample", "base");
  a.randn(va.data(), va.size(), r);
  b.randn(vb.data(), vb.size(), r);
  c.randn(vc.data(), vc.size(), r);
  EXPECT_EQ(va, vb);
  EXPECT_NE(va, vc);
}

TEST(SeededNoise, IsStandardNormal) {
  SeededNoise g(123);
  const size_t n = 200000;
  std::vector<float> v(n);
  g.randn(v.data(), n, NoiseRole::x_T("sample", "base"));
  double m = 0, m2 = 0, m4 = 0;
  for (float x : v) m += x;
  m /= n;
  for (float x : v) {
    double d = x - m;
    m2 += d * d;
    m4 += d * d * d * d;
  }
  m2 /= n;
  m4 /= n;
  // Sampling errors: mean ±0.0022, var ±0.0032, kurtosis ±0.011 (1 sd); allow ~5 sd.
  EXPECT_NEAR(m, 0.0, 0.011);
  EXPECT_NEAR(m2, 1.0, 0.016);
  EXPECT_NEAR(m4 / (m2 * m2), 3.0, 0.06);
}

TEST(SeededNoise, SkipAdvancesTheStreamLikeADraw) {
  SeededNoise a(5), b(5);
  std::vector<float> tmp(6 * 33), va(6 * 33), vb(6 * 33);
  NoiseRole r = NoiseRole::eps("sample", "upsampler", 0);
  a.randn(tmp.data(), tmp.size(), r);
  b.skip(tmp.size(), r);
  a.randn(va.data(), va.size(), r);
  b.randn(vb.data(), vb.size(), r);
  EXPECT_EQ(va, vb);
  // Odd sizes too: each draw starts on a fresh pair.
  SeededNoise c(5), d(5);
  std::vector<float> o(7);
  c.randn(o.data(), 7, r);
  d.skip(7, r);
  c.randn(va.data(), 10, r);
  d.randn(vb.data(), 10, r);
  EXPECT_TRUE(std::equal(va.begin(), va.begin() + 10, vb.begin()));
}

TEST(NoiseRole, NamesFollowTheFixtureLayout) {
  EXPECT_EQ(NoiseRole::x_T("copy", "base").tensor_name(), "noise.copy.base.x_T");
  EXPECT_EQ(NoiseRole::eps("edit", "upsampler", 63).tensor_name(), "noise.edit.upsampler.eps_63");
}

namespace {
// Records a small two-stage flow: x_T + 3 eps (eps_1 skipped) per stage.
NoiseRecord record_flow(uint64_t seed) {
  SeededNoise g(seed);
  NoiseRecord rec;
  RecordingNoise r(g, rec);
  std::vector<float> buf(12);
  for (const char* stage : {"base", "upsampler"}) {
    r.randn(buf.data(), 12, NoiseRole::x_T("copy", stage));
    for (int i = 0; i < 3; ++i) {
      if (i == 1)
        r.skip(12, NoiseRole::eps("copy", stage, i));
      else
        r.randn(buf.data(), 12, NoiseRole::eps("copy", stage, i));
    }
  }
  return rec;
}
}  // namespace

TEST(RecordingNoise, RecordsValuesAndPlaceholders) {
  NoiseRecord rec = record_flow(3);
  ASSERT_EQ(rec.draws.size(), 8u);
  EXPECT_EQ(rec.draws[0].role, NoiseRole::x_T("copy", "base"));
  EXPECT_EQ(rec.draws[0].shape, (std::vector<int64_t>{1, 6, 2}));
  EXPECT_TRUE(rec.draws[0].used);
  EXPECT_EQ(rec.draws[0].values.size(), 12u);
  EXPECT_FALSE(rec.draws[2].used);
  EXPECT_FALSE(rec.draws[2].has_values());
  // The recorded values are the generator's stream, skips included.
  SeededNoise g(3);
  std::vector<float> v(12);
  g.randn(v.data(), 12, {});
  EXPECT_EQ(rec.draws[0].values, v);
  g.randn(v.data(), 12, {});
  EXPECT_EQ(rec.draws[1].values, v);
  g.skip(12, {});
  g.randn(v.data(), 12, {});
  EXPECT_EQ(rec.draws[3].values, v);
}

TEST(NoiseRecord, SaveLoadRoundTripsAndReplaysBitForBit) {
  NoiseRecord rec = record_flow(11);
  bpc::testing::ScratchDir tmp("diffusion-noise-unit");
  rec.save(tmp / "noise.safetensors");
  auto back = std::make_shared<NoiseRecord>(NoiseRecord::load(tmp / "noise.safetensors"));
  ASSERT_EQ(back->draws.size(), rec.draws.size());
  ReplayNoise replay(back, ReplayOrder::sequential);
  std::vector<float> buf(12);
  for (const NoiseDraw& d : rec.draws) {
    if (!d.has_values()) {
      replay.skip(12, d.role);
      continue;
    }
    replay.randn(buf.data(), 12, d.role);
    EXPECT_EQ(buf, d.values) << d.role.str();
  }
  EXPECT_EQ(replay.consumed(), rec.draws.size());
  // The draw list travels in __metadata__ in the fixture's format.
  nlohmann::json j = back->draws_json();
  EXPECT_EQ(j[0]["tensor"], "noise.copy.base.x_T");
  EXPECT_TRUE(j[2]["tensor"].is_null());
  EXPECT_EQ(j[2]["used"], false);
}

TEST(ReplayNoise, SequentialRejectsADrawOutOfOrder) {
  auto rec = std::make_shared<NoiseRecord>(record_flow(1));
  ReplayNoise replay(rec, ReplayOrder::sequential);
  std::vector<float> buf(12);
  EXPECT_THROW(replay.randn(buf.data(), 12, NoiseRole::eps("copy", "base", 0)), bpc::InputError);
}

TEST(ReplayNoise, RejectsWrongSizeAndValuesOfAPlaceholder) {
  auto rec = std::make_shared<NoiseRecord>(record_flow(1));
  ReplayNoise replay(rec);
  std::vector<float> buf(24);
  EXPECT_THROW(replay.randn(buf.data(), 24, NoiseRole::x_T("copy", "base")), bpc::InputError);
  EXPECT_THROW(replay.randn(buf.data(), 12, NoiseRole::eps("copy", "base", 1)), bpc::InputError);
  EXPECT_THROW(replay.randn(buf.data(), 12, NoiseRole::eps("copy", "base", 7)), bpc::InputError);
}

TEST(ReplayNoise, ByRoleWithSourceRunServesTheCopysDraws) {
  auto rec = std::make_shared<NoiseRecord>(record_flow(9));
  ReplayNoise edit(rec, ReplayOrder::by_role, "copy");
  std::vector<float> buf(12);
  // Any order, the edit run's roles answered from the copy run.
  edit.randn(buf.data(), 12, NoiseRole::eps("edit", "base", 2));
  EXPECT_EQ(buf, rec->find(NoiseRole::eps("copy", "base", 2))->values);
  edit.randn(buf.data(), 12, NoiseRole::x_T("edit", "upsampler"));
  EXPECT_EQ(buf, rec->find(NoiseRole::x_T("copy", "upsampler"))->values);
  edit.skip(12, NoiseRole::eps("edit", "base", 1));  // unused draws need not exist
}

TEST(ReplayNoise, ByRoleServesRepeatedRolesInTheirRecordedOrder) {
  SeededNoise g(2);
  NoiseRecord rec;
  RecordingNoise r(g, rec);
  std::vector<float> a(6), b(6);
  r.randn(a.data(), 6, {"sample", "base", "resample_3"});
  r.randn(b.data(), 6, {"sample", "base", "resample_3"});
  auto shared = std::make_shared<NoiseRecord>(rec);
  ReplayNoise replay(shared);
  std::vector<float> got(6);
  replay.randn(got.data(), 6, {"sample", "base", "resample_3"});
  EXPECT_EQ(got, a);
  replay.randn(got.data(), 6, {"sample", "base", "resample_3"});
  EXPECT_EQ(got, b);
  // Saved with distinct keys, loaded back in order.
  bpc::testing::ScratchDir tmp("diffusion-noise-dup");
  rec.save(tmp / "n.safetensors");
  NoiseRecord back = NoiseRecord::load(tmp / "n.safetensors");
  ASSERT_EQ(back.draws.size(), 2u);
  EXPECT_EQ(back.draws[1].values, b);
}

TEST(NoiseRecord, LoadWithoutADrawListNamesTheFile) {
  bpc::testing::ScratchDir tmp("diffusion-noise-nolist");
  bpc::weights::SafeTensorsWriter w;
  float v[6] = {0};
  w.add_f32("noise.copy.base.x_T", {1, 6, 1}, v);
  w.write(tmp / "bare.safetensors");
  {
    const std::string msg = bpc::testing::error_message([&] { NoiseRecord::load(tmp / "bare.safetensors"); });
    EXPECT_NE(msg.find("bare.safetensors"), std::string::npos) << msg;
  }
}

TEST(StageSeededNoise, EachRunAndStageHasItsOwnStreamWhateverTheOrder) {
  StageSeededNoise a(7), b(7);
  std::vector<float> x(8), y(8), z(8), w(8);
  a.randn(x.data(), 8, NoiseRole::x_T("copy", "base"));
  a.randn(y.data(), 8, NoiseRole::x_T("edit", "upsampler"));
  b.randn(w.data(), 8, NoiseRole::x_T("edit", "upsampler"));  // other order
  b.randn(z.data(), 8, NoiseRole::x_T("copy", "base"));
  EXPECT_EQ(x, z);
  EXPECT_EQ(y, w);
  EXPECT_NE(x, y);
  StageSeededNoise c(8);
  c.randn(z.data(), 8, NoiseRole::x_T("copy", "base"));
  EXPECT_NE(x, z);
}

TEST(StageSeededNoise, AStreamIsSeededNoiseFromTheKeyedSeedOfRunSlashStage) {
  StageSeededNoise stages(7);
  SeededNoise direct(bpc::keyed_seed(7, "copy/base"));
  std::vector<float> a(16), b(16);
  stages.randn(a.data(), 16, NoiseRole::eps("copy", "base", 3));
  direct.randn(b.data(), 16, NoiseRole::eps("copy", "base", 3));
  EXPECT_EQ(a, b);
}
