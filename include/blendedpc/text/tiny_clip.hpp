#pragma once
// Tiny CLIP text towers for tests and CI (tools/make-tiny-weights): the real
// architecture and names with a small width and a small BPE vocabulary that
// learn_bpe_merges() learns from a prompt corpus. The merges travel in the
// file (tensor `bpe_merges`), so the engine runs it unchanged.
#include <cstdint>
#include <string>
#include <vector>

#include "blendedpc/weights/safetensors.hpp"

namespace bpc::text {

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

}  // namespace bpc::text
