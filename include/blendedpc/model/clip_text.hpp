#pragma once
// The CLIP text tower (openai/CLIP clip/model.py CLIP.encode_text) and
// Point-E's text vector (point_e/models/pretrained_clip.py ImageCLIP.embed_text).
//
//   x = token_embedding[tokens] + positional_embedding
//   L causal pre-LN blocks (in_proj [q|k|v] split, QuickGELU)
//   ln_final, the row at the first EOT (argmax of the ids), @ text_projection [W, E]
//
// With the causal mask the EOT row depends only on positions <= EOT, so
// encode() runs only those rows (exact); encode_full() runs all of them, for
// the per-block debug comparison.
//
// Weight file kind "clip-text" (or the text-side tensors of a "clip" file):
// names are the OpenAI state_dict names. The tokenizer merges may travel in
// the file as the U8 tensor `bpe_merges` (the merges text, one "a b" per line,
// without the header line).
#include <memory>
#include <string>
#include <vector>

#include "blendedpc/nn/transformer.hpp"
#include "blendedpc/weights/safetensors.hpp"

namespace bpc::model {

struct ClipTextConfig {
  int vocab = 0;        // token_embedding rows
  int context = 0;      // positional_embedding rows (77)
  int width = 0;
  int layers = 0;
  int heads = 0;        // config "heads", else width / 64 (openai/CLIP build_model)
  int embed_dim = 0;    // text_projection columns
};

struct ClipTextDebug {
  std::vector<float> x_embed;                   // [T, W]
  std::vector<std::vector<float>> after_block;  // L x [T, W]
  std::vector<float> ln_final;                  // [T, W]
};

class ClipTextEncoder {
 public:
  // heads_override > 0 wins over the file's config (fixtures carry heads in fixture.json).
  explicit ClipTextEncoder(std::shared_ptr<const weights::SafeTensorsFile> file, int heads_override = 0,
                           const std::string& prefix = "");
  const ClipTextConfig& config() const { return cfg_; }

  // Unnormalised encode_text of one row of `context` token ids -> [E].
  std::vector<float> encode(const std::vector<int32_t>& tokens) const;
  // Same, computing every position (for debugging).
  std::vector<float> encode_full(const std::vector<int32_t>& tokens, ClipTextDebug* debug = nullptr) const;

  // The merges text embedded in the file ("" when absent).
  std::string embedded_merges() const;

 private:
  std::vector<float> run(const std::vector<int32_t>& tokens, int rows, ClipTextDebug* debug) const;

  std::shared_ptr<const weights::SafeTensorsFile> file_;
  ClipTextConfig cfg_;
  nn::BlockConfig block_cfg_;
  const float* token_embedding_ = nullptr;       // [V, W]
  const float* positional_embedding_ = nullptr;  // [ctx, W]
  std::vector<nn::BlockWeights> blocks_;
  nn::LayerNorm ln_final_;
  const float* text_projection_ = nullptr;  // [W, E], used as x @ P
};

// Point-E's conditioning vector: encode_text / ||encode_text||_2.
std::vector<float> l2_normalized(const std::vector<float>& v);

// Position of the first EOT (argmax of the ids, first on ties).
int eot_position(const std::vector<int32_t>& tokens);

}  // namespace bpc::model
