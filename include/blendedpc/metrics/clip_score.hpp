#pragma once
// CLIP-sim and CLIP-dir (BlendedPC's evaluation; no upstream code — the
// definitions the oracle fixtures pin, docs/fidelity.md):
//   image_embed = encode_image(preprocess(render(cloud))) / ||.||
//   text_embed  = encode_text(tokenize(prompt)) / ||.||
//   CLIP-sim = cos(E_I(output), E_T(descriptive prompt))
//   CLIP-dir = 1 - cos(dI, dT),  dI = E_I(output) - E_I(input),
//              dT = E_T(descriptive) - E_T(general "a <class>"),
//   differences of the NORMALISED embeddings.
//
// Model files: one combined "clip" file (OpenAI state_dict names: text tower
// at the top level, vision tower under "visual.", the tokenizer merges as the
// U8 tensor `bpe_merges`), or a "clip-vision" file plus a "clip-text" file.
// The tokenizer comes from the text file's embedded merges, else from a
// merges .txt.gz given explicitly.
//
// Rendering: render::render_point_cloud with `render_options` (BlendedPC's
// camera, 740 x 740 by default) of a cloud in the Point-E frame; callers
// holding ShapeTalk-frame clouds map them with geometry::shapetalk_to_pointe.
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "blendedpc/io/point_cloud.hpp"
#include "blendedpc/model/clip_vision.hpp"
#include "blendedpc/render/image.hpp"
#include "blendedpc/render/render.hpp"
#include "blendedpc/model/clip_text.hpp"
#include "blendedpc/text/tokenizer.hpp"

namespace bpc::metrics {

struct ClipModelFiles {
  std::filesystem::path clip;      // combined file (both towers); or:
  std::filesystem::path vision;    // "clip-vision" file
  std::filesystem::path text;      // "clip-text" file
  std::filesystem::path merges_gz; // bpe_simple_vocab_16e6.txt.gz, when no merges are embedded
  int vision_heads = 0;            // > 0 overrides the files' configs
  int text_heads = 0;
};

class ClipScorer {
 public:
  ClipScorer(std::shared_ptr<const model::ClipVisionEncoder> vision, std::shared_ptr<const model::ClipTextEncoder> text,
             std::shared_ptr<const text::Tokenizer> tokenizer);
  // Throws InputError naming the file when a tower or the tokenizer is missing
  // or the two towers' embed dims differ.
  static ClipScorer load(const ClipModelFiles& files);

  const model::ClipVisionEncoder& vision() const { return *vision_; }
  const model::ClipTextEncoder& text() const { return *text_; }
  const text::Tokenizer& tokenizer() const { return *tokenizer_; }

  // Unnormalised encode_image / encode_text.
  std::vector<float> image_features(const render::Image& image) const;
  std::vector<float> text_features(const std::string& prompt) const;
  // L2-normalised.
  std::vector<float> image_embedding(const render::Image& image) const;
  std::vector<float> text_embedding(const std::string& prompt) const;

  // The image CLIP sees for a cloud (Point-E frame).
  render::Image render(const io::PointCloud& pointe_cloud) const;

  double clip_sim(const render::Image& output, const std::string& descriptive) const;
  double clip_dir(const render::Image& input, const render::Image& output, const std::string& descriptive,
                  const std::string& general) const;

  render::RenderOptions render_options;  // BlendedPC's camera, 740 x 740

 private:
  std::shared_ptr<const model::ClipVisionEncoder> vision_;
  std::shared_ptr<const model::ClipTextEncoder> text_;
  std::shared_ptr<const text::Tokenizer> tokenizer_;
};

// On embeddings (any length; computed in double).
double cosine_similarity(const std::vector<float>& a, const std::vector<float>& b);
// cos(image_embed, text_embed), both already normalised.
double clip_sim(const std::vector<float>& image_embed, const std::vector<float>& text_embed);
// 1 - cos(out - in, descriptive - general) on normalised embeddings.
double clip_dir(const std::vector<float>& image_in, const std::vector<float>& image_out,
                const std::vector<float>& text_descriptive, const std::vector<float>& text_general);

// The general prompt of a class: "a chair", "an airplane".
std::string general_prompt(const std::string& category);

// A rule-based rewrite of a ShapeTalk comparative utterance (how the target
// differs from the source) into a description of the target, for when the
// CSV has no `utterance_llama3`:
//   "it has shorter legs"             -> "a chair with short legs"
//   "the legs are thick -er"          -> "a chair with thick legs"
//   "the back is flat not curved"     -> "a chair with a back that is flat not curved"
//   "target chair is long -er and slim -er" -> "a chair that is long and slim"
//   "there are no arms" / "it does not have arms" -> "a chair with no arms" / "a chair without arms"
// Rules, in order (documented in clip_score.cpp):
//  1. lower-case, drop trailing punctuation, split on spaces; comparatives
//     become their base adjective: ShapeTalk's spelled "X -er" drops "-er",
//     and a table of common comparatives maps "shorter" -> "short" (only
//     listed words, so "corner" or "under" are never touched); "more X" -> X;
//     intensifiers right before an adjective from a comparative (much, far,
//     slightly, a bit, a little, way, even, somewhat) are dropped;
//  2. the subject is stripped: "the target <class>", "target", "the <class>",
//     "it", "this (one|<class>)", "the target 's", "its" ... ;
//  3. by what remains: "has/have X" -> "with X"; "has no X" -> "with no X";
//     "does not have X" -> "without X"; "there is/are X" -> "with X";
//     object subject + "is/are P" -> "that is P"; part subject + "is/are A"
//     with A one adjective or "A and B" -> "with (a) A <part>"; part subject +
//     other verb phrase -> "with (a|the) <part> that <verb phrase>"; anything
//     else -> "with <rest>";
//  4. prefixed by "a <class>" / "an <class>"; spaces normalised.
// Deterministic; no model involved.
std::string descriptive_prompt(const std::string& utterance, const std::string& category);

// The prompt a row is scored with: `utterance_llama3` when present (not
// empty, not "nan"), else descriptive_prompt(utterance, category).
std::string descriptive_prompt_for_row(const std::string& utterance_llama3, const std::string& utterance,
                                       const std::string& category);

}  // namespace bpc::metrics
