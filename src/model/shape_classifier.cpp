// ShapeTalk PointNet shape classifier (changeit3d PointcloudClassifier with
// describe_pc_clf defaults): loader, eval forward with the FPD hooks.
// No FMA contraction: upstream (numpy / torch CPU) rounds every product.
#pragma GCC optimize("fp-contract=off")
#include "blendedpc/model/shape_classifier.hpp"

#include <cmath>
#include <limits>

#include "blendedpc/core/error.hpp"
#include "blendedpc/nn/ops.hpp"
#include "blendedpc/nn/batchnorm.hpp"

namespace bpc::model {

namespace {

using weights::SafeTensorsFile;
using weights::Shape;


BatchNormEval load_bn(const SafeTensorsFile& f, const std::string& p, int c) {
  const auto stats = nn::load_batchnorm(f, p, c);
  BatchNormEval bn;
  bn.scale.resize(c);
  bn.shift.resize(c);
  for (int i = 0; i < c; ++i) {
    const double s = stats.scale[i];
    bn.scale[i] = static_cast<float>(s);
    bn.shift[i] = static_cast<float>(stats.beta[i] - stats.mean[i] * s);
  }
  return bn;
}

RowMatrixF load_matrix(const SafeTensorsFile& f, const std::string& name, const Shape& shape, int rows, int cols) {
  auto t = f.floats(name, shape);
  return Eigen::Map<const RowMatrixF>(t.data, rows, cols);
}


}  // namespace

const std::vector<std::string>& shapetalk_classes() {
  static const std::vector<std::string> names = {
      "airplane", "bag",    "bathtub", "bed",     "bench",    "bookshelf",  "bottle", "bowl",     "cabinet", "cap",
      "chair",    "clock",  "display", "dresser", "faucet",   "flowerpot",  "guitar", "helmet",   "knife",   "lamp",
      "mug",      "person", "pistol",  "plant",   "scissors", "skateboard", "sofa",   "table",    "trashbin", "vase"};
  return names;
}

geometry::Coords center_in_unit_sphere(const geometry::Coords& pc_in) {
  if (pc_in.rows() < 1) throw InputError("center_in_unit_sphere", "empty cloud");
  geometry::Coords pc = pc_in;
  for (int axis = 0; axis < 3; ++axis) {
    float r_max = pc.col(axis).maxCoeff(), r_min = pc.col(axis).minCoeff();
    // (r_max + r_min) / 2.0: float32 sum, exact halving; the in-place subtract is float32.
    float gap = static_cast<float>(double(r_max + r_min) / 2.0);
    pc.col(axis).array() -= gap;
  }
  float largest = 0;
  for (Eigen::Index i = 0; i < pc.rows(); ++i) {
    float x = pc(i, 0), y = pc(i, 1), z = pc(i, 2);
    float xx = x * x, yy = y * y, zz = z * z;  // pc ** 2, then a 3-term sum
    largest = std::max(largest, std::sqrt((xx + yy) + zz));
  }
  if (!(largest > 0)) throw InputError("center_in_unit_sphere", "all points coincide (no extent to scale)");
  pc.array() /= largest;
  return pc;
}

int ShapeClassifierConfig::class_index(const std::string& name) const {
  for (size_t i = 0; i < class_names.size(); ++i)
    if (class_names[i] == name) return static_cast<int>(i);
  return -1;
}

ShapeClassifier ShapeClassifier::load(const std::filesystem::path& path, const ShapeClassifierLoadOptions& options) {
  auto f = SafeTensorsFile::open(path);
  return from_file(*f, options);
}

ShapeClassifier ShapeClassifier::from_file(const SafeTensorsFile& f, const ShapeClassifierLoadOptions& options) {
  const std::string subject = f.path().string();
  const std::string kind = f.kind();
  if (options.require_kind && kind != kPointNetClsKind)
    throw InputError(subject, "model kind is '" + (kind.empty() ? std::string("(none)") : kind) + "', expected '" +
                                  kPointNetClsKind + "' (the ShapeTalk PointNet shape classifier)");
  ShapeClassifierConfig cfg;
  const std::string head = "decoder.7.weight";
  if (!f.has(head)) throw InputError(subject, "missing tensor " + head);
  const auto& hi = f.info(head);
  if (hi.shape.size() != 2 || hi.shape[1] != kClassifierFc2 || hi.shape[0] < 1)
    throw InputError(subject, "tensor " + head + ": shape " + weights::shape_str(hi.shape) + ", expected [n_classes, 256]");
  cfg.n_classes = static_cast<int>(hi.shape[0]);
  const auto& jc = f.config();
  if (jc.contains("n_classes") && f.config_int("n_classes", 0) != cfg.n_classes)
    throw InputError(subject, "config n_classes = " + std::to_string(f.config_int("n_classes", 0)) + " but tensor " +
                                  head + " has " + std::to_string(cfg.n_classes) + " rows");
  if (jc.contains("class_names")) {
    cfg.class_names = f.config_strings("class_names");
    if (static_cast<int>(cfg.class_names.size()) != cfg.n_classes)
      throw InputError(subject, "config class_names lists " + std::to_string(cfg.class_names.size()) +
                                    " classes but the classifier has " + std::to_string(cfg.n_classes));
  } else if (options.require_kind) {
    throw InputError(subject, "config has no class_names (the class-name -> index map)");
  }

  auto w = std::make_shared<ShapeClassifierWeights>();
  for (int l = 0; l < 5; ++l) {
    const int in = kClassifierConvDims[l], out = kClassifierConvDims[l + 1];
    const std::string conv = "encoder.pre_pooling_feature." + std::to_string(kClassifierConvIndex[l]);
    const std::string bn = "encoder.pre_pooling_feature." + std::to_string(kClassifierConvIndex[l] + 1);
    w->conv[l] = nn::load_conv_bn(f, conv, out, in, true, bn, nn::BnMode::affine);
  }
  w->fc1 = load_matrix(f, "decoder.0.weight", {kClassifierFc1, 1024}, kClassifierFc1, 1024);
  w->bn1 = load_bn(f, "decoder.1", kClassifierFc1);
  w->fc2 = load_matrix(f, "decoder.3.weight", {kClassifierFc2, kClassifierFc1}, kClassifierFc2, kClassifierFc1);
  w->bn2 = load_bn(f, "decoder.4", kClassifierFc2);
  w->fc3 = load_matrix(f, head, {cfg.n_classes, kClassifierFc2}, cfg.n_classes, kClassifierFc2);
  auto b7 = f.floats("decoder.7.bias", {cfg.n_classes});
  w->fc3_bias = Eigen::Map<const Eigen::VectorXf>(b7.data, cfg.n_classes);
  f.require_all_used();

  ShapeClassifier c;
  c.config_ = std::move(cfg);
  c.w_ = std::move(w);
  return c;
}

ShapeClassifierOutput ShapeClassifier::forward(const geometry::Coords& points) const {
  const auto& w = *w_;
  if (points.rows() < 1) throw InputError("shape classifier input", "no points (need at least 1)");
  RowMatrixF x = points, y;
  for (int l = 0; l < 5; ++l) {
    nn::conv_bn_forward(w.conv[l], x, y, true);
    std::swap(x, y);
  }
  ShapeClassifierOutput out;
  out.feat_maxpool = x.colwise().maxCoeff().transpose();
  out.feat_fc1 = w.fc1 * out.feat_maxpool;
  Eigen::VectorXf h = (out.feat_fc1.array() * w.bn1.scale.array() + w.bn1.shift.array()).cwiseMax(0.0f);
  out.feat_fc2 = w.fc2 * h;
  h = (out.feat_fc2.array() * w.bn2.scale.array() + w.bn2.shift.array()).cwiseMax(0.0f);
  out.logits = w.fc3 * h + w.fc3_bias;
  out.probs = out.logits;
  nn::softmax_rows(out.probs.data(), 1, static_cast<int>(out.probs.size()));
  return out;
}

ShapeClassifierOutput ShapeClassifier::classify(const geometry::Coords& shapetalk_points) const {
  return forward(center_in_unit_sphere(shapetalk_points));
}

std::filesystem::path shape_classifier_path(const std::filesystem::path& models_dir) {
  return models_dir / kShapeClassifierFile;
}

}  // namespace bpc::model
