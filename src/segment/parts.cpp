// Category part tables, prompt -> part, ChangeIt3D referred parts.
#include "blendedpc/core/strings.hpp"
#include "blendedpc/segment/parts.hpp"

#include <algorithm>
#include <cctype>
#include <map>
#include <set>
#include <sstream>

#include "blendedpc/core/error.hpp"

namespace bpc::segment {

namespace {

std::string join(const std::vector<std::string>& v, const char* sep = ", ") {
  std::string out;
  for (size_t i = 0; i < v.size(); ++i) out += (i ? sep : "") + v[i];
  return out;
}

// BlendedPC `CATEGORIES` (point_e/util/point_cloud.py, identical at HEAD and bb0d7d2).
const std::vector<Category> kCategories = {
    {"chair", {"back", "seat", "leg", "arm"}, true},
    {"table", {"top", "leg", "support"}, true},
    {"lamp", {"base", "shade", "bulb", "tube"}, true},
    {"airplane", {"body", "wing", "tail", "engine"}, true},
    {"sofa", {"back", "seat", "leg", "arm"}, false},
    {"knife", {"blade", "handle"}, true},
    {"cap", {"brim", "crown"}, true},
    {"skateboard", {"wheel", "deck", "truck"}, true},
    {"mug", {"handle", "body"}, true},
    {"pistol", {"barrel", "handle", "trigger"}, true},
    {"bag", {"strap", "body"}, true},
    {"guitar", {"head", "neck", "body"}, true},
};

// Our synonym map per category: word (singular, or a fixed form such as
// "legged") -> part. Our own lists first (chair seat <- base, where
// ChangeIt3D has leg <- base), then ChangeIt3D's keyword map
// (changeit3d in_out/datasets/shape_net_parts.py) singularised where it does not conflict.
using Synonyms = std::map<std::string, std::string>;

Synonyms make_synonyms(const std::vector<std::pair<std::string, std::vector<std::string>>>& lists) {
  Synonyms s;
  for (auto& [part, words] : lists)
    for (auto& w : words) s.emplace(w, part);  // first list wins on a clash
  return s;
}

const std::map<std::string, Synonyms>& synonym_maps() {
  static const std::map<std::string, Synonyms> maps = {
      {"chair", make_synonyms({
                    {"leg", {"leg", "foot", "legged", "wheel", "swivel", "footrest", "roller", "caster",
                             "castor", "legless"}},
                    {"arm", {"arm", "handle", "armrest", "cupholder", "armless", "armed"}},
                    {"seat", {"seat", "base", "apron", "sit", "seating", "sitting", "seater", "cushion"}},
                    {"back", {"back", "backrest", "backed", "backing", "backside", "backboard", "backpiece",
                              "slat", "slit", "slot", "bar", "head", "headrest", "backless"}},
                })},
      {"sofa", make_synonyms({
                   {"leg", {"leg", "foot", "legged"}},
                   {"arm", {"arm", "armrest", "armless"}},
                   {"seat", {"seat", "cushion", "seating"}},
                   {"back", {"back", "backrest", "backless"}},
               })},
      {"table", make_synonyms({
                    {"top", {"top", "tabletop", "apron", "surface", "skirt"}},
                    {"leg", {"leg", "foot", "footrest", "stretcher", "base", "pedestal", "legged"}},
                    {"support", {"support"}},
                })},
      {"lamp", make_synonyms({
                   {"shade", {"shade", "lampshade", "top", "head"}},
                   {"tube", {"tube", "leg", "rod", "arm", "neck", "pole", "strut", "body", "column", "stem",
                             "stalk"}},
                   {"base", {"base", "stand", "foot"}},
                   {"bulb", {"bulb", "lightbulb", "light", "canopy", "pendant"}},
               })},
      {"airplane", make_synonyms({
                       {"body", {"body", "fuselage", "cockpit", "nose"}},
                       {"wing", {"wing", "flap", "wingspan", "winglet"}},
                       {"tail", {"tail", "rudder", "elevator", "stabilizer", "fin"}},
                       {"engine", {"engine", "turbine", "propeller", "jet"}},
                   })},
      {"knife", make_synonyms({
                    {"blade", {"blade", "edge", "tip"}},
                    {"handle", {"handle", "grip", "handgrip", "hilt"}},
                })},
      {"cap", make_synonyms({
                  {"brim", {"brim", "visor", "bill", "peak"}},
                  {"crown", {"crown", "top", "dome"}},
              })},
      {"skateboard", make_synonyms({
                         {"wheel", {"wheel"}},
                         {"deck", {"deck", "board"}},
                         {"truck", {"truck", "axle"}},
                     })},
      {"mug", make_synonyms({
                  {"handle", {"handle"}},
                  {"body", {"body", "cup", "rim"}},
              })},
      {"pistol", make_synonyms({
                     {"barrel", {"barrel", "muzzle", "slide"}},
                     {"handle", {"handle", "grip", "butt"}},
                     {"trigger", {"trigger", "guard"}},
                 })},
      {"bag", make_synonyms({
                  {"strap", {"strap", "handle", "grip", "handgrip"}},
                  {"body", {"body"}},
              })},
      {"guitar", make_synonyms({
                     {"head", {"head", "headstock", "peghead"}},
                     {"neck", {"neck", "fretboard", "fingerboard"}},
                     {"body", {"body"}},
                 })},
  };
  return maps;
}

// Second tier, used only when a prompt names no part through the maps above:
// words that describe a part without naming it. A table's outline is its
// top's ("the target table is square"); tried after the nouns so that "a square
// support" still picks the support.
const std::map<std::string, Synonyms>& fallback_maps() {
  static const std::map<std::string, Synonyms> maps = {
      {"table", make_synonyms({{"top", {"square", "rectangular", "rectangle", "round", "circular", "circle", "oval",
                                        "octagonal", "hexagonal", "triangular"}}})},
  };
  return maps;
}

// ChangeIt3D canonical_part_names_to_relevant_words (in_out/datasets/shape_net_parts.py),
// verbatim: part name (as in idx_to_segmentation_part_name) -> keywords.
using KeywordMap = std::vector<std::pair<std::string, std::vector<std::string>>>;
const std::map<std::string, KeywordMap>& changeit3d_keywords() {
  static const std::map<std::string, KeywordMap> m = {
      {"chair",
       {{"leg", {"leg", "legged", "wheel", "wheels", "swivel", "foot", "base", "footrest", "roller", "caster"}},
        {"back", {"back", "backed", "backing", "backside", "backrest", "backboard", "backpiece", "slat", "slats",
                  "slit", "slits", "slot", "slots", "bars", "head", "headrest"}},
        {"arm", {"arm", "arms", "armrest", "armrests", "cupholder", "cupholders"}},
        {"seat", {"seat", "sit", "seating", "sitting", "seater"}}}},
      {"table",
       {{"leg", {"leg", "legs", "feet", "foot", "footrest", "stretcher", "base", "pedestal"}},
        {"top", {"top", "apron", "tabletop"}}}},
      {"lamp",
       {{"floor-base", {"base"}}, {"shade", {"shade", "lampshade"}}, {"canopy", {"canopy"}},
        {"body", {"body", "pole"}}}},
      {"airplane",
       {{"body", {"body", "fuselage"}},
        {"wings", {"wing", "wings", "flaps", "wingspan", "winglets"}},
        {"rudder", {"rudder", "elevator", "stabilizer", "fin"}},
        {"engines", {"engine", "engines"}}}},
      {"knife", {{"blade", {"blade"}}, {"handle", {"handle", "grip", "handgrip"}}}},
      {"bag", {{"body", {"body"}}, {"handle", {"handle", "grip", "handgrip"}}}},
      {"cap", {{"crown", {"crown"}}, {"visor", {"visor", "brim"}}}},
  };
  return m;
}

}  // namespace

int Category::label_of(const std::string& part) const {
  auto it = std::find(parts.begin(), parts.end(), part);
  return it == parts.end() ? -1 : static_cast<int>(it - parts.begin());
}

std::string Category::parts_list() const { return join(parts); }

const std::vector<Category>& all_categories() { return kCategories; }

std::string segmentable_categories_list() {
  std::vector<std::string> names;
  for (auto& c : kCategories)
    if (c.has_segmenter) names.push_back(c.name);
  return join(names);
}

const Category& find_category(const std::string& name) {
  std::string n = to_lower(name);
  for (auto& c : kCategories)
    if (c.name == n) return c;
  std::vector<std::string> names;
  for (auto& c : kCategories) names.push_back(c.name);
  throw InputError("category '" + name + "'", "unknown category; expected one of " + join(names));
}

const Category& segmentable_category(const std::string& name) {
  const Category& c = find_category(name);
  if (!c.has_segmenter)
    throw InputError("category '" + c.name + "'",
                     "has no part segmenter (BlendedPC's part table lists it, but ailia ships no " + c.name +
                         "_100.onnx PointNet); segmentable categories: " + segmentable_categories_list());
  return c;
}

std::vector<std::string> prompt_words(const std::string& prompt) {
  std::vector<std::string> words;
  std::string cur;
  for (char ch : prompt) {
    unsigned char u = static_cast<unsigned char>(ch);
    if (std::isalpha(u)) {
      cur += static_cast<char>(std::tolower(u));
    } else if (!cur.empty()) {
      words.push_back(cur);
      cur.clear();
    }
  }
  if (!cur.empty()) words.push_back(cur);
  return words;
}

std::vector<std::string> singular_candidates(const std::string& w) {
  std::vector<std::string> out{w};
  auto add = [&](const std::string& s) {
    if (s.size() >= 2 && std::find(out.begin(), out.end(), s) == out.end()) out.push_back(s);
  };
  auto ends = [&](const char* suf) {
    size_t n = std::char_traits<char>::length(suf);
    return w.size() > n && w.compare(w.size() - n, n, suf) == 0;
  };
  static const std::map<std::string, std::string> irregular = {
      {"feet", "foot"}, {"teeth", "tooth"}, {"men", "man"}, {"women", "woman"}};
  if (auto it = irregular.find(w); it != irregular.end()) add(it->second);
  if (ends("ies")) add(w.substr(0, w.size() - 3) + "y");             // bodies -> body
  if (ends("ves")) {                                                // shelves, knives
    add(w.substr(0, w.size() - 3) + "f");
    add(w.substr(0, w.size() - 3) + "fe");
  }
  if (ends("es")) {
    add(w.substr(0, w.size() - 1));  // tubes -> tube, bases -> base
    add(w.substr(0, w.size() - 2));  // boxes -> box, brushes -> brush
  } else if (ends("s") && !ends("ss") && !ends("us") && !ends("is")) {
    add(w.substr(0, w.size() - 1));  // legs -> leg
  }
  return out;
}

std::string part_for_word(const Category& category, const std::string& word) {
  auto& maps = synonym_maps();
  auto mit = maps.find(category.name);
  for (auto& cand : singular_candidates(word)) {
    if (category.label_of(cand) >= 0) return cand;
    if (mit != maps.end())
      if (auto it = mit->second.find(cand); it != mit->second.end()) return it->second;
  }
  return "";
}

namespace {
std::string fallback_part_for_word(const Category& category, const std::string& word) {
  auto& maps = fallback_maps();
  auto mit = maps.find(category.name);
  if (mit == maps.end()) return "";
  for (auto& cand : singular_candidates(word))
    if (auto it = mit->second.find(cand); it != mit->second.end()) return it->second;
  return "";
}

// (part, word) pairs in order of first mention; the fallback tier only when
// the first finds nothing.
std::vector<std::pair<std::string, std::string>> mentions(const Category& c, const std::string& prompt,
                                                          bool fallback = false) {
  std::vector<std::pair<std::string, std::string>> out;
  for (auto& w : prompt_words(prompt)) {
    std::string p = fallback ? fallback_part_for_word(c, w) : part_for_word(c, w);
    if (p.empty()) continue;
    bool seen = false;
    for (auto& [q, _] : out) seen |= (q == p);
    if (!seen) out.emplace_back(p, w);
  }
  if (out.empty() && !fallback) return mentions(c, prompt, true);
  return out;
}
}  // namespace

std::vector<std::string> parts_in_prompt(const Category& category, const std::string& prompt) {
  std::vector<std::string> out;
  for (auto& [p, _] : mentions(category, prompt)) out.push_back(p);
  return out;
}

PartChoice extract_part(const std::string& category, const std::string& prompt) {
  const Category& c = segmentable_category(category);
  auto m = mentions(c, prompt);
  if (m.empty())
    throw InputError("prompt \"" + prompt + "\"",
                     "names no part of a " + c.name + " (parts: " + c.parts_list() +
                         "); say which part to edit with --part");
  PartChoice r;
  r.part = m.front().first;
  r.word = m.front().second;
  r.label = c.label_of(r.part);
  for (auto& [p, _] : m) r.mentioned.push_back(p);
  return r;
}

PartChoice resolve_part(const std::string& category, const std::string& prompt,
                        const std::string& explicit_part) {
  if (explicit_part.empty()) return extract_part(category, prompt);
  const Category& c = segmentable_category(category);
  std::string want = to_lower(explicit_part);
  std::string p = c.label_of(want) >= 0 ? want : part_for_word(c, want);
  if (p.empty() || prompt_words(want).size() != 1)
    throw InputError("--part '" + explicit_part + "'",
                     "not a part of a " + c.name + "; expected one of " + c.parts_list());
  PartChoice r;
  r.part = p;
  r.word = want;
  r.label = c.label_of(p);
  r.mentioned = {p};
  r.explicit_part = true;
  return r;
}

const std::vector<std::string>& changeit3d_part_names(const std::string& shape_class) {
  // idx_to_segmentation_part_name (1-based upstream); table's third slot is None.
  static const std::map<std::string, std::vector<std::string>> names = {
      {"chair", {"back", "seat", "leg", "arm"}},
      {"table", {"top", "leg", ""}},
      {"lamp", {"floor-base", "shade", "canopy", "body"}},
      {"airplane", {"body", "wings", "rudder", "engines"}},
      {"cap", {"crown", "visor"}},
      {"knife", {"blade", "handle"}},
      {"bag", {"handle", "body"}},
      {"guitar", {"headstock", "neck", "body"}},
      {"mug", {"handle", "body"}},
      {"skateboard", {"wheels", "deck", "truck"}},
  };
  static const std::vector<std::string> none;
  auto it = names.find(shape_class);
  return it == names.end() ? none : it->second;
}

std::vector<int> changeit3d_referred_parts(const std::string& shape_class,
                                           const std::string& utterance_spelled) {
  auto& kw = changeit3d_keywords();
  auto it = kw.find(shape_class);
  if (it == kw.end()) return {};
  // Python str.split(): runs of whitespace separate, no empty tokens.
  std::set<std::string> tokens;
  {
    std::istringstream in(utterance_spelled);
    std::string t;
    while (in >> t) tokens.insert(t);
  }
  const auto& names = changeit3d_part_names(shape_class);
  std::vector<int> out;
  for (auto& [part, words] : it->second) {
    bool hit = false;
    for (auto& w : words) hit |= tokens.count(w) != 0;
    if (!hit) continue;
    auto pos = std::find(names.begin(), names.end(), part);
    if (pos != names.end()) out.push_back(static_cast<int>(pos - names.begin()));
  }
  std::sort(out.begin(), out.end());
  return out;
}

std::string category_named_by_path(const std::filesystem::path& p, const std::vector<std::string>& names) {
  std::string found;
  bool ambiguous = false;
  auto match = [&](std::string w) {
    w = to_lower(std::move(w));
    for (auto& name : names) {
      const std::string n = to_lower(name);
      if (w == n || w == n + "s") {
        if (found.empty()) found = name;
        else if (found != name) ambiguous = true;
      }
    }
  };
  for (auto& e : p.parent_path()) match(e.string());
  std::string word;
  for (unsigned char c : p.filename().string() + " ") {
    if (std::isalpha(c)) {
      word += char(c);
    } else if (!word.empty()) {
      match(word);
      word.clear();
    }
  }
  return ambiguous ? "" : found;
}

}  // namespace bpc::segment
