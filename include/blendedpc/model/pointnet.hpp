#pragma once
// PointNet part segmentation: fxia22/pointnet.pytorch PointNetDenseCls(k,
// feature_transform=False), eval-mode forward,
// the network the ailia `<category>_100.onnx` files BlendedPC runs are exported from.
//
// Config / weights / scratch kept apart: PointNetSegConfig, PointNetSegWeights
// (BatchNorm folded into the preceding conv/linear at load), and the
// activations allocated per forward call (the cloud size varies per call).
#include <Eigen/Dense>
#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "blendedpc/geometry/coords.hpp"
#include "blendedpc/nn/batchnorm.hpp"
#include "blendedpc/weights/safetensors.hpp"

namespace bpc::model {

using RowMatrix = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
// Metadata kind of a part-segmentation model file.
inline constexpr const char* kPointNetSegKind = "pointnet-seg";

struct PointNetSegConfig {
  int k = 0;                        // number of part labels (conv4 output channels)
  std::string category;             // "" when the file does not say (fixture files)
  std::vector<std::string> parts;   // part names in label order ("" list when not given)
};

// The 1x1 conv and linear layers, each with its eval BatchNorm folded in (nn::BnMode::fold).
struct PointNetSegWeights {
  // feat.stn (STN3d)
  nn::ConvBn stn_conv1, stn_conv2, stn_conv3;  // 3->64->128->1024, + bn1..bn3
  nn::ConvBn stn_fc1, stn_fc2, stn_fc3;        // 1024->512->256->9, + bn4, bn5 (fc3 plain)
  // feat (PointNetfeat, global_feat=False)
  nn::ConvBn feat_conv1, feat_conv2, feat_conv3;  // 3->64->128->1024, + bn1..bn3
  // head; conv1 split by input channels: [global 1024 | pointfeat 64]
  RowMatrix conv1_global;                 // (512, 1024)
  nn::ConvBn conv1_point;                      // (512, 64) + bias + bn1
  nn::ConvBn conv2, conv3, conv4;              // 512->256->128->k (+ bn2, bn3; conv4 plain)
};

// Options for loading a model file.
struct PointNetLoadOptions {
  // Require metadata kind "pointnet-seg". Off only for bare state-dict dumps
  // such as the oracle fixture (which has no metadata).
  bool require_kind = true;
  // When non-empty: the file's config category must equal it (files without a
  // category are rejected when require_kind is set).
  std::string expected_category;
  // Called when the file's config names a category, after the config checks and
  // before the tensors are read: checks k against the category's part table and
  // fills cfg.parts when the file lists none (segment::load_pointnet installs the
  // part tables of segment/parts.hpp; throws InputError naming `subject`).
  std::function<void(const std::string& subject, PointNetSegConfig& cfg)> check_category;
};

// The output of one forward.
struct PointNetSegOutput {
  RowMatrix logits;     // (N, k), conv4 output
  RowMatrix log_probs;  // (N, k), log_softmax over k (ONNX 'pred')
  Eigen::Matrix3f trans;  // STN3d output incl. +I (ONNX 'trans'); points are row vectors times trans
  std::vector<int> labels;  // argmax over k per point (first maximum on ties, like numpy)
};

class PointNetSeg {
 public:
  // Loads and checks every tensor name and shape (errors name the tensor);
  // `num_batches_tracked` is accepted and ignored; any other extra tensor is an error.
  // k comes from config "k" when present (and must equal conv4.weight's rows), else from conv4.weight.
  static PointNetSeg load(const std::filesystem::path& path, const PointNetLoadOptions& options = {});
  static PointNetSeg from_file(const weights::SafeTensorsFile& file, const PointNetLoadOptions& options = {});

  const PointNetSegConfig& config() const { return config_; }
  int k() const { return config_.k; }

  // Forward of one cloud: points (N, 3) are the network input as it is (already
  // centred/scaled by the caller), the transpose of upstream's [1,3,N]. N >= 1.
  PointNetSegOutput forward(const geometry::Coords& points) const;

 private:
  PointNetSegConfig config_;
  std::shared_ptr<const PointNetSegWeights> w_;
};

}  // namespace bpc::model
