// PointNetDenseCls(k, feature_transform=False) eval forward and loader.
// Layer names and order follow fxia22/pointnet.pytorch pointnet/model.py.
#include "blendedpc/model/pointnet.hpp"

#include <cmath>
#include <limits>

#include "blendedpc/core/error.hpp"
#include "blendedpc/nn/batchnorm.hpp"

namespace bpc::model {

namespace {

using weights::SafeTensorsFile;
using weights::Shape;


// A conv1d ([out,in,1]) or linear ([out,in]) layer with, when bn is non-empty, its
// eval BatchNorm folded in (as the ONNX exporter folds it).
nn::ConvBn load_dense(const SafeTensorsFile& f, const std::string& name, int out, int in, bool conv,
                 const std::string& bn) {
  return nn::load_conv_bn(f, name, out, in, conv, bn, bn.empty() ? nn::BnMode::none : nn::BnMode::fold);
}

// y = relu?(x W^T + b), x (N, in) -> (N, out)
void apply(const nn::ConvBn& d, const RowMatrix& x, RowMatrix& y, bool relu) { nn::conv_bn_forward(d, x, y, relu); }

Eigen::VectorXf apply_vec(const nn::ConvBn& d, const Eigen::VectorXf& x, bool relu) {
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
  if (!cfg.category.empty() && options.check_category) options.check_category(subject, cfg);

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
  nn::ConvBn conv1 = load_dense(f, "conv1", 512, 1088, true, "bn1");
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

PointNetSegOutput PointNetSeg::forward(const geometry::Coords& points) const {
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

}  // namespace bpc::model
