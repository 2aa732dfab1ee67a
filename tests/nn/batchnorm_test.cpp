#include "blendedpc/nn/batchnorm.hpp"

#include <cmath>
#include <limits>

#include "blendedpc/core/error.hpp"
#include "testing/errors.hpp"
#include "testing/testing.hpp"

using namespace bpc::nn;
using bpc::weights::SafeTensorsFile;
using bpc::weights::SafeTensorsWriter;

namespace {

// A BatchNorm1d of 3 channels named "bn" with running_var `var`; `channels` is the
// shape written for bn.weight.
std::shared_ptr<SafeTensorsFile> write_bn(const bpc::testing::ScratchDir& dir, const std::vector<float>& var,
                                          bool counter, int64_t channels = 3) {
  SafeTensorsWriter w;
  std::vector<float> gamma = {2.f, -1.f, 0.5f}, beta = {0.25f, 1.f, -3.f}, mean = {1.f, -2.f, 0.f};
  w.add_f32("bn.weight", {channels}, gamma.data());
  w.add_f32("bn.bias", {3}, beta.data());
  w.add_f32("bn.running_mean", {3}, mean.data());
  w.add_f32("bn.running_var", {3}, var.data());
  int64_t n = 7;
  if (counter) w.add_i64("bn.num_batches_tracked", {}, &n);
  w.write(dir.path() / "bn.safetensors");
  return SafeTensorsFile::open(dir.path() / "bn.safetensors");
}

}  // namespace

TEST(BatchNorm, ScaleIsGammaOverRootVarPlusEpsAndStatsAreCopied) {
  bpc::testing::ScratchDir dir("bn");
  auto f = write_bn(dir, {3.f, 0.f, 0.25f}, true);
  auto bn = load_batchnorm(*f, "bn", 3);
  // Hand-computed with eps = 1e-5 (torch.nn.BatchNorm1d's default).
  EXPECT_DOUBLE_EQ(bn.scale[0], 2.0 / std::sqrt(3.00001));
  EXPECT_DOUBLE_EQ(bn.scale[1], -1.0 / std::sqrt(1e-5));
  EXPECT_DOUBLE_EQ(bn.scale[2], 0.5 / std::sqrt(0.25001));
  EXPECT_EQ(bn.mean, (std::vector<double>{1.0, -2.0, 0.0}));
  EXPECT_EQ(bn.beta, (std::vector<double>{0.25, 1.0, -3.0}));
  // The training counter counts as read; nothing is left over.
  EXPECT_TRUE(f->unused_names().empty());
  auto bn2 = load_batchnorm(*f, "bn", 3, 0.75);
  EXPECT_DOUBLE_EQ(bn2.scale[2], 0.5);
}

TEST(BatchNorm, NegativeOrNaNVarianceAndWrongShapeNameTheTensor) {
  bpc::testing::ScratchDir dir("bn");
  for (float bad : {-1.f, std::numeric_limits<float>::quiet_NaN()}) {
    auto f = write_bn(dir, {1.f, bad, 1.f}, false);
    std::string msg = bpc::testing::error_message([&] { load_batchnorm(*f, "bn", 3); });
    EXPECT_NE(msg.find("bn.safetensors"), std::string::npos) << msg;
    EXPECT_NE(msg.find("bn.running_var: negative or NaN variance at 1"), std::string::npos) << msg;
  }
  auto f = write_bn(dir, {1.f, 1.f, 1.f}, false);
  std::string msg = bpc::testing::error_message([&] { load_batchnorm(*f, "bn", 4); });
  EXPECT_NE(msg.find("bn.weight"), std::string::npos) << msg;
}
