#pragma once
// Category part tables and prompt -> part name.
//
// Two rules live here, on purpose apart:
//  * BlendedPC's part tables (label order of the ailia/fxia22 PointNet per
//    category, `CATEGORIES` in BlendedPC point_e/util/point_cloud.py) and our
//    free-text extraction used by `blendedpc edit` (lowercase, split on
//    non-letters, singularise, per-category synonyms);
//  * ChangeIt3D's exact "referred parts" rule used by l-GD (whitespace split,
//    exact case-sensitive keyword match, no lemmatisation;
//    changeit3d evaluation/semantic_part_based.py + in_out/datasets/shape_net_parts.py).
#include <filesystem>
#include <string>
#include <vector>

namespace bpc::segment {

// One category as BlendedPC defines it: part names in label order.
struct Category {
  std::string name;
  std::vector<std::string> parts;  // parts[label]
  bool has_segmenter = true;       // false for sofa (ailia ships no sofa_100.onnx)

  int num_parts() const { return static_cast<int>(parts.size()); }
  // Label of a part name, or -1.
  int label_of(const std::string& part) const;
  // "back, seat, leg, arm"
  std::string parts_list() const;
};

// The one of `names` that a path names: a directory component or a word of the
// file name (letters only, case-insensitive) equal to a name or its plural with
// "s": "chair.ply", "my-lamp_02.obj", ".../tables/x.ply", ShapeTalk's
// ".../chair/ShapeNet/<id>.npz". "" when none, or when two different ones are named.
std::string category_named_by_path(const std::filesystem::path& p, const std::vector<std::string>& names);

// Every category BlendedPC knows, sofa included (in BlendedPC's CATEGORIES order).
const std::vector<Category>& all_categories();
// "chair, table, lamp, ..." (categories with a segmenter).
std::string segmentable_categories_list();

// The category by name (case-insensitive). InputError for an unknown one
// (listing the known ones).
const Category& find_category(const std::string& name);
// As find_category, and InputError when the category has no segmenter (sofa).
const Category& segmentable_category(const std::string& name);

// Result of prompt -> part.
struct PartChoice {
  std::string part;      // the chosen part name
  int label = -1;        // its label in the category's table
  std::string word;      // the prompt word that named it (as written, lowercased)
  // Every part named, in order of first mention (part names, no repeats).
  std::vector<std::string> mentioned;
  bool explicit_part = false;  // true when it came from --part
};

// Free text -> the words used for matching: lowercased, split on non-letters.
std::vector<std::string> prompt_words(const std::string& prompt);
// Singular candidates of a (lowercase) word, the word itself first:
// legs -> {legs, leg}; feet -> {feet, foot}; bodies -> {bodies, body};
// boxes -> {boxes, boxe, box}; glass -> {glass}.
std::vector<std::string> singular_candidates(const std::string& word);

// The part a word names in a category (via the category's synonym map and
// singularisation), or "" when none.
std::string part_for_word(const Category& category, const std::string& word);

// All parts a prompt names, in order of first mention (no repeats). When no
// word names a part, a second tier of descriptive words is tried (a table's
// outline adjectives "square", "round", ... -> top).
std::vector<std::string> parts_in_prompt(const Category& category, const std::string& prompt);

// Prompt -> part. Rule when several parts are named: the part mentioned FIRST
// in the prompt wins (sentences name the part being changed before what it is
// compared with: "the legs meet the table top at the corners" -> leg); every
// named part is reported in `mentioned`. No part named: InputError listing the
// category's parts and suggesting --part.
PartChoice extract_part(const std::string& category, const std::string& prompt);

// --part always wins over the prompt: explicit_part (an exact part name of the
// category, or a synonym of one) if non-empty, else extract_part. A part not in
// the category is an InputError listing the category's parts.
PartChoice resolve_part(const std::string& category, const std::string& prompt,
                        const std::string& explicit_part);

// ---- ChangeIt3D (l-GD) -----------------------------------------------------

// ChangeIt3D's part names in its label order (idx_to_segmentation_part_name,
// 1-based there, 0-based here); "" for an unnamed slot (table 3). Empty for a
// class it does not name.
const std::vector<std::string>& changeit3d_part_names(const std::string& shape_class);

// ChangeIt3D's referred parts: tokens = utterance.split() (whitespace); a part
// is referred when any token equals one of its keywords (exact, case-sensitive).
// Returns 0-based part indices, ascending. Classes without a keyword map give {}.
std::vector<int> changeit3d_referred_parts(const std::string& shape_class,
                                           const std::string& utterance_spelled);

}  // namespace bpc::segment
