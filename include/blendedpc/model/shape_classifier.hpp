#pragma once
// The ShapeTalk PointNet shape classifier used by Class Distortion and FPD:
// changeit3d models/pointcloud_classifier.py PointcloudClassifier built by
// model_descriptions.describe_pc_clf with the default arguments.
// Fixed architecture (only the class count varies):
//   encoder.pre_pooling_feature: 5 x [Conv1d(k=1) -> BN -> ReLU], 3->64->64->128->128->1024
//     (the last layer has a ReLU too, unlike fxia22's PointNetfeat);
//   max over points -> feat_maxpool [1024];
//   decoder.0 Linear(1024->512, no bias) -> feat_fc1 -> decoder.1 BN -> ReLU;
//   decoder.3 Linear(512->256, no bias)  -> feat_fc2 -> decoder.4 BN -> ReLU;
//   Dropout (identity in eval); decoder.7 Linear(256->C) -> class logits.
// BN is eval mode: (v - running_mean) / sqrt(running_var + 1e-5) * weight + bias.
// Model files: kind "pointnet-cls", config {"n_classes", "class_names"} (the
// class-name -> index map, ShapeTalk's 30 classes in alphabetical order for the
// released classifier); <models>/pointnet-cls-shapetalk.safetensors.
#include <Eigen/Dense>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "blendedpc/geometry/coords.hpp"
#include "blendedpc/nn/batchnorm.hpp"
#include "blendedpc/weights/safetensors.hpp"

namespace bpc::model {

inline constexpr const char* kPointNetClsKind = "pointnet-cls";
inline constexpr const char* kShapeClassifierFile = "pointnet-cls-shapetalk.safetensors";

// PointNet(init_feat_dim=3, conv_dims=[64, 64, 128, 128, 1024]) (model_descriptions.py):
// the encoder widths, its Sequential slots (conv, bn, relu per layer), the decoder widths.
inline constexpr int kClassifierConvDims[6] = {3, 64, 64, 128, 128, 1024};
inline constexpr int kClassifierConvIndex[5] = {0, 3, 6, 9, 12};
inline constexpr int kClassifierFc1 = 512, kClassifierFc2 = 256;

// ShapeTalk's 30 classes, alphabetical: class_name_to_idx of the released classifier.
const std::vector<std::string>& shapetalk_classes();

// center_in_unit_sphere (changeit3d in_out/pointcloud.py), on a copy: per axis
// subtract (max + min) / 2 in float32, then divide by the largest L2 norm
// (a division, as numpy's pc /= largest_distance). The classifier's input
// transform (all_metrics network_transformations['shape_classifier']).
geometry::Coords center_in_unit_sphere(const geometry::Coords& pc);

struct ShapeClassifierConfig {
  int n_classes = 0;
  std::vector<std::string> class_names;  // class_names[idx]; empty when the file has none (bare fixture dumps)
  // Index of a class name, or -1 when unknown (or no names are known).
  int class_index(const std::string& name) const;
};

using RowMatrixF = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

// Eval BatchNorm as a per-channel affine map y = v * scale + shift.
struct BatchNormEval {
  Eigen::VectorXf scale, shift;
};

struct ShapeClassifierWeights {
  nn::ConvBn conv[5];              // encoder.pre_pooling_feature.{0,3,6,9,12} with BN .{1,4,7,10,13} (affine)
  RowMatrixF fc1;                  // decoder.0.weight (512, 1024)
  BatchNormEval bn1;               // decoder.1
  RowMatrixF fc2;                  // decoder.3.weight (256, 512)
  BatchNormEval bn2;               // decoder.4
  RowMatrixF fc3;                  // decoder.7.weight (C, 256)
  Eigen::VectorXf fc3_bias;        // decoder.7.bias (C)
};

// One cloud's outputs, with the FPD hooks (fpd.py collect_features_on_pnet_classifier...).
struct ShapeClassifierOutput {
  Eigen::VectorXf feat_maxpool;  // [1024] hook 'maxpool': max over points after the last ReLU
  Eigen::VectorXf feat_fc1;      // [512]  hook 'fc1': decoder[0] output, before its BN
  Eigen::VectorXf feat_fc2;      // [256]  hook 'fc2' (FPD's): decoder[3] output, before its BN
  Eigen::VectorXf logits;        // [C]    class_logits
  Eigen::VectorXf probs;         // [C]    softmax(logits) (get_clf_probabilities)
};

struct ShapeClassifierLoadOptions {
  // Require metadata kind "pointnet-cls"; off only for bare state-dict dumps
  // such as the oracle fixture.
  bool require_kind = true;
};

class ShapeClassifier {
 public:
  // Checks every tensor name and shape (errors name the tensor); BatchNorm
  // num_batches_tracked is accepted and ignored; any other extra tensor is an error.
  static ShapeClassifier load(const std::filesystem::path& path, const ShapeClassifierLoadOptions& options = {});
  static ShapeClassifier from_file(const weights::SafeTensorsFile& file, const ShapeClassifierLoadOptions& options = {});

  const ShapeClassifierConfig& config() const { return config_; }
  int n_classes() const { return config_.n_classes; }

  // The network on an already-normalised cloud (N x 3, the transpose of
  // upstream's [1, 3, N]). N >= 1.
  ShapeClassifierOutput forward(const geometry::Coords& network_input) const;
  // forward(center_in_unit_sphere(shapetalk_points)): a ShapeTalk-frame cloud as it is.
  ShapeClassifierOutput classify(const geometry::Coords& shapetalk_points) const;

 private:
  ShapeClassifierConfig config_;
  std::shared_ptr<const ShapeClassifierWeights> w_;
};

// <models_dir>/pointnet-cls-shapetalk.safetensors
std::filesystem::path shape_classifier_path(const std::filesystem::path& models_dir);

}  // namespace bpc::model
