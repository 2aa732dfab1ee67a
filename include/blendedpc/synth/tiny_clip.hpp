#pragma once
// Tiny CLIP towers for tests and CI (tools/make-tiny-weights): the real
// architecture and names with a small width and a small BPE vocabulary that
// learn_bpe_merges() learns from a prompt corpus. The merges travel in the
// file (tensor `bpe_merges`), so the engine runs it unchanged.
#include <cstdint>
#include <string>
#include <vector>

#include "blendedpc/model/clip_vision.hpp"
#include "blendedpc/weights/safetensors.hpp"

namespace bpc::synth {

// Greedy byte-level BPE in CLIP's alphabet: words from split_words(clean_text),
// bytes through byte_to_unicode, "</w>" on the last symbol; repeatedly merge
// the most frequent adjacent pair (ties: the lexicographically smallest).
// Returns "a b\n" lines, at most n_merges.
std::string learn_bpe_merges(const std::vector<std::string>& corpus, int n_merges);

// A built-in corpus of ShapeTalk-style prompts (chairs, tables, lamps).
const std::vector<std::string>& default_prompt_corpus();

// kind "clip-text", config {width, layers, heads, context, embed_dim, vocab}.
weights::SafeTensorsWriter tiny_clip_text_weights(int width, int layers, int heads, int embed_dim,
                                                  const std::string& merges_text, uint64_t seed,
                                                  int context = 77);

// A deterministic random vision tower with the real names and layout (kind
// "clip-vision", config {width, layers, heads, patch, resolution, embed_dim}),
// ready to write(): for tiny test models. Values are uniform, zero mean, from
// a splitmix64 stream per tensor (seed mixed with the name): conv1 and Linear
// weights std 1/sqrt(fan_in), biases 0.02, LayerNorm weights 1 +- 0.05,
// class/positional embedding and proj std 1/sqrt(W) (VisionTransformer's
// scale). Platform independent.
weights::SafeTensorsWriter tiny_clip_vision_weights(const model::ClipVisionConfig& cfg, uint64_t seed,
                                                    const std::string& prefix = "visual.");
// The same tensors added to an existing writer (e.g. next to a text tower in
// one "clip" file).
void add_tiny_clip_vision_tensors(weights::SafeTensorsWriter& w, const model::ClipVisionConfig& cfg, uint64_t seed,
                                  const std::string& prefix = "visual.");

}  // namespace bpc::synth
