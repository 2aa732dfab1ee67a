// PointNetDenseCls(k, feature_transform=False) eval forward, loader, tiny weights.
// Layer names and order follow fxia22/pointnet.pytorch pointnet/model.py.
#include "blendedpc/segment/pointnet.hpp"

#include <cmath>
#include <limits>

#include "blendedpc/core/error.hpp"
#include "blendedpc/core/random.hpp"
#include "blendedpc/segment/parts.hpp"
#include "blendedpc/nn/batchnorm.hpp"

namespace bpc::segment {

namespace {

using weights::SafeTensorsFile;
using weights::Shape;


// Loads a conv1d ([out,in,1]) or linear ([out,in]) layer and, when bn is
// non-empty, folds eval BatchNorm `bn` into it:
//   s = gamma / sqrt(var + eps);  W' = s * W;  b' = (b - mean) * s + beta.
Dense load_dense(const SafeTensorsFile& f, const std::string& name, int out, int in, bool conv,
                 const std::string& bn) {
  Shape wshape = conv ? Shape{out, in, 1} : Shape{out, in};
  auto w = f.floats(name + ".weight", wshape);
  auto b = f.floats(name + ".bias", {out});
  Dense d;
  d.weight = Eigen::Map<const RowMatrix>(w.data, out, in);
  d.bias = Eigen::Map<const Eigen::VectorXf>(b.data, out);
  if (!bn.empty()) {
    const auto stats = nn::load_batchnorm(f, bn, out);
    for (int o = 0; o < out; ++o) {
      const double s = stats.scale[o];
      d.weight.row(o) *= static_cast<float>(s);
      d.bias[o] = static_cast<float>((double(d.bias[o]) - stats.mean[o]) * s + stats.beta[o]);
    }
  }
  return d;
}

// y = relu?(x W^T + b), x (N, in) -> (N, out)
void apply(const Dense& d, const RowMatrix& x, RowMatrix& y, bool relu) {
  y.resize(x.rows(), d.out());
  y.noalias() = x * d.weight.transpose();
  y.rowwise() += d.bias.transpose();
  if (relu) y = y.cwiseMax(0.0f);
}

Eigen::VectorXf apply_vec(const Dense& d, const Eigen::VectorXf& x, bool relu) {
  Eigen::VectorXf y = d.weight * x + d.bias;
  if (relu) y = y.cwiseMax(0.0f);
  return y;
}

// Max over points (rows), torch.max(x, 2).
Eigen::VectorXf max_over_points(const RowMatrix& x) { return x.colwise().maxCoeff().transpose(); }

}  // namespace

PointNetSeg PointNetSeg::load(const std::filesystem::path& path, const PointNetLoadOptions& options) {
  auto f = SafeTensorsFile::open(path);
  return from_file(*f, options);
}

PointNetSeg PointNetSeg::from_file(const SafeTensorsFile& f, const PointNetLoadOptions& options) {
  const std::string subject = f.path().string();
  PointNetSegConfig cfg;
  const std::string kind = f.kind();
  if (options.require_kind && kind != kPointNetSegKind)
    throw InputError(subject, "model kind is '" + (kind.empty() ? std::string("(none)") : kind) +
                                  "', expected '" + kPointNetSegKind + "' (a PointNet part-segmentation file)");
  const auto& jc = f.config();
  cfg.category = f.config_string("category", cfg.category);
  if (jc.contains("parts")) cfg.parts = f.config_strings("parts");
  if (!options.expected_category.empty() && (options.require_kind || !cfg.category.empty()) &&
      cfg.category != options.expected_category)
    throw InputError(subject, "model is for category '" + (cfg.category.empty() ? "(none)" : cfg.category) +
                                  "', expected '" + options.expected_category + "'");

  if (!f.has("conv4.weight")) throw InputError(subject, "missing tensor conv4.weight");
  const auto& c4 = f.info("conv4.weight");
  if (c4.shape.size() != 3 || c4.shape[1] != 128 || c4.shape[2] != 1 || c4.shape[0] < 1)
    throw InputError(subject, "tensor conv4.weight: shape " + weights::shape_str(c4.shape) +
                                  ", expected [k, 128, 1]");
  cfg.k = static_cast<int>(c4.shape[0]);
  if (jc.contains("k") && f.config_int("k", 0) != cfg.k)
    throw InputError(subject, "config k = " + std::to_string(f.config_int("k", 0)) +
                                  " but tensor conv4.weight has " + std::to_string(cfg.k) + " output channels");
  if (!cfg.parts.empty() && static_cast<int>(cfg.parts.size()) != cfg.k)
    throw InputError(subject, "config lists " + std::to_string(cfg.parts.size()) + " parts but k = " +
                                  std::to_string(cfg.k));
  if (!cfg.category.empty()) {
    const Category& cat = find_category(cfg.category);
    if (cat.num_parts() != cfg.k)
      throw InputError(subject, "k = " + std::to_string(cfg.k) + " but a " + cat.name + " has " +
                                    std::to_string(cat.num_parts()) + " parts (" + cat.parts_list() + ")");
    if (cfg.parts.empty()) cfg.parts = cat.parts;
  }

  auto w = std::make_shared<PointNetSegWeights>();
  w->stn_conv1 = load_dense(f, "feat.stn.conv1", 64, 3, true, "feat.stn.bn1");
  w->stn_conv2 = load_dense(f, "feat.stn.conv2", 128, 64, true, "feat.stn.bn2");
  w->stn_conv3 = load_dense(f, "feat.stn.conv3", 1024, 128, true, "feat.stn.bn3");
  w->stn_fc1 = load_dense(f, "feat.stn.fc1", 512, 1024, false, "feat.stn.bn4");
  w->stn_fc2 = load_dense(f, "feat.stn.fc2", 256, 512, false, "feat.stn.bn5");
  w->stn_fc3 = load_dense(f, "feat.stn.fc3", 9, 256, false, "");
  w->feat_conv1 = load_dense(f, "feat.conv1", 64, 3, true, "feat.bn1");
  w->feat_conv2 = load_dense(f, "feat.conv2", 128, 64, true, "feat.bn2");
  w->feat_conv3 = load_dense(f, "feat.conv3", 1024, 128, true, "feat.bn3");
  Dense conv1 = load_dense(f, "conv1", 512, 1088, true, "bn1");
  // The head's input is concat[global (1024, repeated), pointfeat (64)]: the
  // global half is the same for every point, so it is applied once.
  w->conv1_global = conv1.weight.leftCols(1024);
  w->conv1_point.weight = conv1.weight.rightCols(64);
  w->conv1_point.bias = conv1.bias;
  w->conv2 = load_dense(f, "conv2", 256, 512, true, "bn2");
  w->conv3 = load_dense(f, "conv3", 128, 256, true, "bn3");
  w->conv4 = load_dense(f, "conv4", cfg.k, 128, true, "");
  f.require_all_used();

  PointNetSeg net;
  net.config_ = std::move(cfg);
  net.w_ = std::move(w);
  return net;
}

PointNetSegOutput PointNetSeg::forward(const Points& points) const {
  const auto& w = *w_;
  const Eigen::Index n = points.rows();
  if (n < 1) throw InputError("PointNet input", "no points (need at least 1)");
  RowMatrix x = points;  // (N, 3)
  RowMatrix a, b;

  // STN3d: per-point MLP, max-pool, FC, + identity.
  apply(w.stn_conv1, x, a, true);
  apply(w.stn_conv2, a, b, true);
  apply(w.stn_conv3, b, a, true);
  Eigen::VectorXf g = max_over_points(a);
  g = apply_vec(w.stn_fc1, g, true);
  g = apply_vec(w.stn_fc2, g, true);
  g = apply_vec(w.stn_fc3, g, false);
  PointNetSegOutput out;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) out.trans(i, j) = g[3 * i + j] + (i == j ? 1.0f : 0.0f);  // view(-1,3,3), row-major

  // PointNetfeat: x' = x trans (points as row vectors), bmm in model.py.
  RowMatrix xt = x * out.trans;
  RowMatrix pointfeat;
  apply(w.feat_conv1, xt, pointfeat, true);  // (N, 64)
  apply(w.feat_conv2, pointfeat, a, true);   // (N, 128)
  apply(w.feat_conv3, a, b, false);          // (N, 1024), bn3 without relu
  Eigen::VectorXf global = max_over_points(b);

  // Head.
  Eigen::VectorXf head_bias = w.conv1_global * global + w.conv1_point.bias;  // (512)
  a.resize(n, 512);
  a.noalias() = pointfeat * w.conv1_point.weight.transpose();
  a.rowwise() += head_bias.transpose();
  a = a.cwiseMax(0.0f);
  apply(w.conv2, a, b, true);
  apply(w.conv3, b, a, true);
  apply(w.conv4, a, out.logits, false);

  const int k = config_.k;
  out.log_probs.resize(n, k);
  out.labels.resize(n);
  for (Eigen::Index i = 0; i < n; ++i) {
    float m = -std::numeric_limits<float>::infinity();
    int arg = 0;
    for (int c = 0; c < k; ++c)
      if (out.logits(i, c) > m) {
        m = out.logits(i, c);
        arg = c;
      }
    double s = 0;
    for (int c = 0; c < k; ++c) s += std::exp(double(out.logits(i, c)) - m);
    float lse = m + static_cast<float>(std::log(s));
    for (int c = 0; c < k; ++c) out.log_probs(i, c) = out.logits(i, c) - lse;
    out.labels[i] = arg;
  }
  return out;
}

// ---------------------------------------------------------------------------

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
  wr.set_model(kPointNetSegKind, cfg);
  return wr;
}

}  // namespace bpc::segment
