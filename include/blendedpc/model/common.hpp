#pragma once
// Pieces shared by the Point-E family models (Inpaint-E, plain Point-E, the
// upsampler): load options, the debug hook, and the trunk weights every one
// of them has (point_e/models/transformer.py PointDiffusionTransformer).
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "blendedpc/nn/transformer.hpp"
#include "blendedpc/weights/safetensors.hpp"

namespace bpc::model {

struct LoadOptions {
  // Require the file's metadata kind ("inpaint-e" / "upsampler"). The oracle
  // fixtures carry no kind metadata, so tests turn this off.
  bool check_kind = true;
  // > 0: the number of heads (wins over the file's config "heads"). Needed for
  // files without config metadata (the fixtures keep heads in fixture.json).
  int heads = 0;
  // Largest batch the scratch is sized for at construction; a larger call
  // grows it once (an allocation), later calls of that size allocate nothing.
  int max_batch = 2;
  // Upsampler only, > 0: override the config's point counts.
  int n_points = 0;
  int cond_points = 0;
};

// Called with intermediate activations of batch item `item` (rows x cols,
// row-major) when set; names follow the fixtures' debug tensors
// ("t_embed", "clip_embed", "x_tokens", "guidance_tokens",
// "after_ctrl_block_3", "after_block_3", "ln_post").
using DebugHook =
    std::function<void(const std::string& name, int item, const float* data, int rows, int cols)>;

// The weights every point diffusion transformer here has.
struct TrunkWeights {
  nn::Linear time_embed_c_fc;    // time_embed.c_fc [4W, W]
  nn::Linear time_embed_c_proj;  // time_embed.c_proj [W, 4W]
  nn::Linear input_proj;         // input_proj [W, 6]
  nn::LayerNorm ln_pre, ln_post; // [W]
  nn::Linear output_proj;        // output_proj [12, W]
};

// Keeps whatever the weight views point into alive (a mapped file, or an
// in-memory arena of generated weights).
using WeightStorage = std::shared_ptr<const void>;

}  // namespace bpc::model
