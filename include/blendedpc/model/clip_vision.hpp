#pragma once
// The CLIP image tower: openai/CLIP clip/model.py VisionTransformer (what
// `visual` is in ViT-B/32), CLIP.encode_image.
//
//   x = patches(pixel_values) @ conv1^T   (conv1 [W,3,P,P], kernel = stride = P,
//                                          patch flattened (channel, ky, kx),
//                                          grid row-major)
//   x = [class_embedding; x] + positional_embedding       [G^2 + 1, W]
//   x = ln_pre(x); L pre-LN blocks, no mask (nn::residual_block, CLIP's split
//   in_proj, QuickGELU); ln_post(x[0]) @ proj [W, E]       -> image_features [E]
//
// Dimensions come from the tensors: W and P from conv1.weight, G from
// positional_embedding (rows = G^2 + 1), input resolution G * P, L counted,
// E from proj; heads from the config "heads" (or an override), else W / 64 as
// openai/CLIP build_model infers it.
//
// Weight file kind "clip-vision" (names "visual.*"; a file without that
// prefix is read with prefix ""), or the vision side of a combined "clip"
// file (both towers, OpenAI state_dict names).
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "blendedpc/nn/transformer.hpp"
#include "blendedpc/weights/safetensors.hpp"

namespace bpc::model {

struct ClipVisionConfig {
  int width = 0;
  int layers = 0;
  int heads = 0;
  int patch = 0;
  int grid = 0;        // tokens = grid^2 + 1
  int resolution = 0;  // grid * patch
  int embed_dim = 0;
  int tokens() const { return grid * grid + 1; }
};

struct ClipVisionDebug {
  std::vector<float> embed;                     // [T, W] after + positional_embedding
  std::vector<float> ln_pre;                    // [T, W]
  std::vector<std::vector<float>> after_block;  // L x [T, W]
  std::vector<float> ln_post_cls;               // [W]
};

class ClipVisionEncoder {
 public:
  // prefix: "auto" = "visual." when the file has visual.conv1.weight, else "".
  // heads_override > 0 wins over the file's config.
  explicit ClipVisionEncoder(std::shared_ptr<const weights::SafeTensorsFile> file, int heads_override = 0,
                             const std::string& prefix = "auto");
  const ClipVisionConfig& config() const { return cfg_; }

  // encode_image of one image: pixel_values [3, R, R] -> unnormalised image_features [E].
  std::vector<float> encode(const std::vector<float>& pixel_values, ClipVisionDebug* debug = nullptr) const;

 private:
  std::shared_ptr<const weights::SafeTensorsFile> file_;
  ClipVisionConfig cfg_;
  nn::BlockConfig block_cfg_;
  const float* conv1_ = nullptr;                 // [W, 3 P P]
  const float* class_embedding_ = nullptr;       // [W]
  const float* positional_embedding_ = nullptr;  // [T, W]
  nn::LayerNorm ln_pre_, ln_post_;
  std::vector<nn::BlockWeights> blocks_;
  const float* proj_ = nullptr;  // [W, E], used as x @ proj
};

}  // namespace bpc::model
