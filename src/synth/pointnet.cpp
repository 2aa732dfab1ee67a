// Deterministic pseudo-random PointNet weights (the part segmenter and the shape
// classifier) with the real names and layouts, for tiny tests and tools/make-tiny-weights.
#include "blendedpc/synth/pointnet.hpp"

#include <cmath>

#include "blendedpc/core/error.hpp"
#include "blendedpc/core/random.hpp"
#include "blendedpc/model/pointnet.hpp"
#include "blendedpc/segment/parts.hpp"

namespace bpc::synth {

using weights::Shape;
using segment::Category;
using segment::segmentable_category;

// The part segmenter (fxia22 PointNetDenseCls).

namespace {

using SplitMix = bpc::SplitMix64;

constexpr float kTinyGlobalDamp = 0.02f;

}  // namespace

weights::SafeTensorsWriter tiny_pointnet_seg_weights(int k, uint64_t seed, const std::string& category,
                                                     weights::DType dtype) {
  if (dtype != weights::DType::F32 && dtype != weights::DType::F16)
    throw InputError("tiny_pointnet_seg_weights", "dtype must be F32 or F16");
  nlohmann::json cfg;
  if (!category.empty()) {
    const Category& cat = segmentable_category(category);
    if (k != cat.num_parts())
      throw InputError("tiny_pointnet_seg_weights", "k = " + std::to_string(k) + " but a " + cat.name + " has " +
                                                        std::to_string(cat.num_parts()) + " parts");
    cfg["category"] = cat.name;
    cfg["parts"] = cat.parts;
  }
  if (k < 1) throw InputError("tiny_pointnet_seg_weights", "k must be >= 1");
  cfg["k"] = k;

  SplitMix rng{seed * 0x2545F4914F6CDD1Dull + 0x1234567ull};
  weights::SafeTensorsWriter wr;
  auto put = [&](const std::string& name, const Shape& shape, const std::vector<float>& v) {
    wr.add_floats(name, shape, v.data(), dtype);
  };
  // He-uniform weights (bound sqrt(6 / fan_in)) and small biases: with
  // PyTorch's default init (1/sqrt(fan_in) for both) per-point differences
  // shrink about 3x per layer and drown in the biases, so every point of a
  // shape would get the same label. damp_cols/damp scale the first damp_cols
  // input columns.
  auto layer = [&](const std::string& name, int out, int in, bool conv, int damp_cols = 0, float damp = 1.0f) {
    float bound = std::sqrt(6.0f / static_cast<float>(in));
    std::vector<float> wv(size_t(out) * in), bv(out);
    for (size_t i = 0; i < wv.size(); ++i)
      wv[i] = rng.uniform(-bound, bound) * (int(i % in) < damp_cols ? damp : 1.0f);
    for (auto& x : bv) x = rng.uniform(-0.01f, 0.01f);
    put(name + ".weight", conv ? Shape{out, in, 1} : Shape{out, in}, wv);
    put(name + ".bias", {out}, bv);
  };
  auto bn = [&](const std::string& name, int c) {
    std::vector<float> g(c), b(c), m(c), v(c);
    for (int i = 0; i < c; ++i) {
      g[i] = rng.uniform(0.5f, 1.5f);
      b[i] = rng.uniform(-0.1f, 0.1f);
      m[i] = rng.uniform(-0.1f, 0.1f);
      v[i] = rng.uniform(0.5f, 1.5f);
    }
    put(name + ".weight", {c}, g);
    put(name + ".bias", {c}, b);
    put(name + ".running_mean", {c}, m);
    put(name + ".running_var", {c}, v);
    int64_t tracked = 0;
    wr.add_i64(name + ".num_batches_tracked", {}, &tracked);
  };
  // state_dict order: feat (stn, conv1..3, bn1..3), conv1..4, bn1..3.
  layer("feat.stn.conv1", 64, 3, true);
  layer("feat.stn.conv2", 128, 64, true);
  layer("feat.stn.conv3", 1024, 128, true);
  layer("feat.stn.fc1", 512, 1024, false);
  layer("feat.stn.fc2", 256, 512, false);
  layer("feat.stn.fc3", 9, 256, false);
  bn("feat.stn.bn1", 64);
  bn("feat.stn.bn2", 128);
  bn("feat.stn.bn3", 1024);
  bn("feat.stn.bn4", 512);
  bn("feat.stn.bn5", 256);
  layer("feat.conv1", 64, 3, true);
  layer("feat.conv2", 128, 64, true);
  layer("feat.conv3", 1024, 128, true);
  bn("feat.bn1", 64);
  bn("feat.bn2", 128);
  bn("feat.bn3", 1024);
  // Random weights let the global feature (the same for every point) dominate
  // the head, so every point would get one label. Damping the global half of
  // conv1's input makes labels vary over a shape, which tiny end-to-end tests
  // of masking need.
  layer("conv1", 512, 1088, true, 1024, kTinyGlobalDamp);
  layer("conv2", 256, 512, true);
  layer("conv3", 128, 256, true);
  layer("conv4", k, 128, true);
  bn("bn1", 512);
  bn("bn2", 256);
  bn("bn3", 128);
  wr.set_model(model::kPointNetSegKind, cfg);
  return wr;
}

// The ShapeTalk shape classifier (changeit3d PointcloudClassifier).

weights::SafeTensorsWriter tiny_pointnet_cls_weights(uint64_t seed, const std::vector<std::string>& class_names,
                                                     weights::DType dtype) {
  if (dtype != weights::DType::F32 && dtype != weights::DType::F16)
    throw InputError("tiny_pointnet_cls_weights", "dtype must be F32 or F16");
  if (class_names.empty()) throw InputError("tiny_pointnet_cls_weights", "need at least one class");
  const int n_classes = static_cast<int>(class_names.size());
  SplitMix64 rng{seed * 0x2545F4914F6CDD1Dull + 0x7654321ull};
  weights::SafeTensorsWriter wr;
  auto put = [&](const std::string& name, const Shape& shape, const std::vector<float>& v) {
    wr.add_floats(name, shape, v.data(), dtype);
  };
  // He-uniform weights keep per-shape differences alive through the layers.
  auto matrix = [&](const std::string& name, const Shape& shape, int in) {
    float bound = std::sqrt(6.0f / static_cast<float>(in));
    std::vector<float> v(static_cast<size_t>(weights::shape_numel(shape)));
    for (auto& x : v) x = rng.uniform(-bound, bound);
    put(name, shape, v);
  };
  auto vec = [&](const std::string& name, int c, float lo, float hi) {
    std::vector<float> v(c);
    for (auto& x : v) x = rng.uniform(lo, hi);
    put(name, {c}, v);
  };
  auto bn = [&](const std::string& p, int c) {
    vec(p + ".weight", c, 0.5f, 1.5f);
    vec(p + ".bias", c, -0.1f, 0.1f);
    vec(p + ".running_mean", c, -0.1f, 0.1f);
    vec(p + ".running_var", c, 0.5f, 1.5f);
    int64_t tracked = 0;
    wr.add_i64(p + ".num_batches_tracked", {1}, &tracked);
  };
  for (int l = 0; l < 5; ++l) {
    const int in = model::kClassifierConvDims[l], out = model::kClassifierConvDims[l + 1];
    const std::string conv = "encoder.pre_pooling_feature." + std::to_string(model::kClassifierConvIndex[l]);
    matrix(conv + ".weight", {out, in, 1}, in);
    vec(conv + ".bias", out, -0.01f, 0.01f);
    bn("encoder.pre_pooling_feature." + std::to_string(model::kClassifierConvIndex[l] + 1), out);
  }
  matrix("decoder.0.weight", {model::kClassifierFc1, 1024}, 1024);
  bn("decoder.1", model::kClassifierFc1);
  matrix("decoder.3.weight", {model::kClassifierFc2, model::kClassifierFc1}, model::kClassifierFc1);
  bn("decoder.4", model::kClassifierFc2);
  matrix("decoder.7.weight", {n_classes, model::kClassifierFc2}, model::kClassifierFc2);
  vec("decoder.7.bias", n_classes, -0.01f, 0.01f);
  nlohmann::json cfg;
  cfg["n_classes"] = n_classes;
  cfg["class_names"] = class_names;
  wr.set_model(model::kPointNetClsKind, cfg);
  return wr;
}

}  // namespace bpc::synth
