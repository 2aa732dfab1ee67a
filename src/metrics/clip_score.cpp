#include "blendedpc/metrics/clip_score.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <map>
#include <set>

#include "blendedpc/core/error.hpp"
#include "blendedpc/core/strings.hpp"
#include "blendedpc/metrics/clip_preprocess.hpp"

namespace bpc::metrics {

// --- scorer ------------------------------------------------------------------

ClipScorer::ClipScorer(std::shared_ptr<const model::ClipVisionEncoder> vision,
                       std::shared_ptr<const model::ClipTextEncoder> text,
                       std::shared_ptr<const text::Tokenizer> tokenizer)
    : vision_(std::move(vision)), text_(std::move(text)), tokenizer_(std::move(tokenizer)) {
  if (!vision_ || !text_ || !tokenizer_) throw InputError("clip", "scorer needs a vision tower, a text tower and a tokenizer");
  if (vision_->config().embed_dim != text_->config().embed_dim)
    throw InputError("clip", "vision embed dim " + std::to_string(vision_->config().embed_dim) +
                                 " differs from the text embed dim " + std::to_string(text_->config().embed_dim));
}

ClipScorer ClipScorer::load(const ClipModelFiles& files) {
  std::shared_ptr<weights::SafeTensorsFile> vf, tf;
  if (!files.clip.empty()) {
    vf = tf = weights::SafeTensorsFile::open(files.clip);
  } else {
    if (files.vision.empty() || files.text.empty())
      throw InputError("clip", "give a combined clip file, or both a clip-vision and a clip-text file");
    vf = weights::SafeTensorsFile::open(files.vision);
    tf = weights::SafeTensorsFile::open(files.text);
  }
  auto vision = std::make_shared<model::ClipVisionEncoder>(vf, files.vision_heads, "auto");
  auto text = std::make_shared<model::ClipTextEncoder>(tf, files.text_heads, "");
  std::shared_ptr<text::Tokenizer> tok;
  const std::string merges = text->embedded_merges();
  if (!merges.empty())
    tok = std::make_shared<text::Tokenizer>(text::Tokenizer::from_merges_text(merges, -1, tf->path().string()));
  else if (!files.merges_gz.empty())
    tok = std::make_shared<text::Tokenizer>(text::Tokenizer::from_merges_gz(files.merges_gz));
  else
    throw InputError(tf->path().string(), "no embedded 'bpe_merges' tensor and no merges file given for the tokenizer");
  if (tok->vocab_size() > text->config().vocab)
    throw InputError(tf->path().string(), "tokenizer vocabulary " + std::to_string(tok->vocab_size()) +
                                              " exceeds token_embedding rows " + std::to_string(text->config().vocab));
  // Every tensor must belong to a tower (whisper.cpp-style strict loading);
  // openai/CLIP checkpoints also carry these scalars.
  const std::vector<std::string> extras = {"logit_scale", "input_resolution", "context_length", "vocab_size",
                                           "bpe_merges"};
  if (vf == tf) {
    vf->require_all_used(extras);
  } else {
    vf->require_all_used(extras);
    tf->require_all_used(extras);
  }
  return ClipScorer(vision, text, tok);
}

std::vector<float> ClipScorer::image_features(const render::Image& image) const {
  return vision_->encode(clip_preprocess(image, vision_->config().resolution));
}

std::vector<float> ClipScorer::text_features(const std::string& prompt) const {
  return text_->encode(tokenizer_->tokenize(prompt, text_->config().context));
}

std::vector<float> ClipScorer::image_embedding(const render::Image& image) const {
  return model::l2_normalized(image_features(image));
}

std::vector<float> ClipScorer::text_embedding(const std::string& prompt) const {
  return model::l2_normalized(text_features(prompt));
}

render::Image ClipScorer::render(const io::PointCloud& pointe_cloud) const {
  return render::render_point_cloud(pointe_cloud, render_options);
}

double ClipScorer::clip_sim(const render::Image& output, const std::string& descriptive) const {
  return metrics::clip_sim(image_embedding(output), text_embedding(descriptive));
}

double ClipScorer::clip_dir(const render::Image& input, const render::Image& output, const std::string& descriptive,
                            const std::string& general) const {
  return metrics::clip_dir(image_embedding(input), image_embedding(output), text_embedding(descriptive),
                           text_embedding(general));
}

double cosine_similarity(const std::vector<float>& a, const std::vector<float>& b) {
  if (a.size() != b.size() || a.empty()) throw InputError("cosine", "vectors differ in length or are empty");
  double ab = 0, aa = 0, bb = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    ab += double(a[i]) * b[i];
    aa += double(a[i]) * a[i];
    bb += double(b[i]) * b[i];
  }
  if (aa == 0 || bb == 0) return 0.0;
  return ab / std::sqrt(aa * bb);
}

double clip_sim(const std::vector<float>& image_embed, const std::vector<float>& text_embed) {
  return cosine_similarity(image_embed, text_embed);
}

double clip_dir(const std::vector<float>& image_in, const std::vector<float>& image_out,
                const std::vector<float>& text_descriptive, const std::vector<float>& text_general) {
  const size_t n = image_in.size();
  if (image_out.size() != n || text_descriptive.size() != n || text_general.size() != n)
    throw InputError("clip-dir", "embeddings differ in length");
  std::vector<float> di(n), dt(n);
  for (size_t i = 0; i < n; ++i) {
    di[i] = image_out[i] - image_in[i];
    dt[i] = text_descriptive[i] - text_general[i];
  }
  return 1.0 - cosine_similarity(di, dt);
}

// --- prompts -----------------------------------------------------------------

namespace {

using Words = std::vector<std::string>;

bool starts_with_vowel(const std::string& w) {
  return !w.empty() && std::string("aeiou").find(w[0]) != std::string::npos;
}
std::string article(const std::string& w) { return starts_with_vowel(w) ? "an" : "a"; }

bool is_plural(const std::string& w) {
  return w.size() > 2 && w.back() == 's' && w[w.size() - 2] != 's' && w != "this" && w != "its";
}

std::string join(const Words& w, size_t from = 0, size_t to = std::string::npos) {
  std::string s;
  to = std::min(to, w.size());
  for (size_t i = from; i < to; ++i) {
    if (!s.empty() && w[i] != ",") s += ' ';
    s += w[i];
  }
  return s;
}

bool match_at(const Words& w, size_t i, const Words& pat) {
  if (i + pat.size() > w.size()) return false;
  for (size_t k = 0; k < pat.size(); ++k)
    if (w[i + k] != pat[k]) return false;
  return true;
}

// Common ShapeTalk comparatives -> base adjective. Only these words are
// touched (a suffix rule would mangle "corner", "under", "other").
const std::map<std::string, std::string>& comparatives() {
  static const std::map<std::string, std::string> m = {
      {"shorter", "short"},     {"longer", "long"},       {"taller", "tall"},         {"wider", "wide"},
      {"thinner", "thin"},      {"thicker", "thick"},     {"bigger", "big"},          {"smaller", "small"},
      {"larger", "large"},      {"higher", "high"},       {"lower", "low"},           {"narrower", "narrow"},
      {"broader", "broad"},     {"deeper", "deep"},       {"shallower", "shallow"},   {"rounder", "round"},
      {"flatter", "flat"},      {"slimmer", "slim"},      {"fatter", "fat"},          {"skinnier", "skinny"},
      {"heavier", "heavy"},     {"lighter", "light"},     {"curvier", "curvy"},       {"boxier", "boxy"},
      {"straighter", "straight"}, {"sharper", "sharp"},   {"smoother", "smooth"},     {"softer", "soft"},
      {"sturdier", "sturdy"},   {"bulkier", "bulky"},     {"chunkier", "chunky"},     {"denser", "dense"},
      {"fuller", "full"},       {"squarer", "square"},    {"simpler", "simple"},      {"fancier", "fancy"},
      {"plainer", "plain"},     {"darker", "dark"},       {"brighter", "bright"},     {"greater", "great"},
      {"tighter", "tight"},     {"looser", "loose"},      {"steeper", "steep"},       {"stubbier", "stubby"},
      {"stockier", "stocky"},   {"leaner", "lean"},       {"stronger", "strong"},
      {"closer", "close"},      {"puffier", "puffy"},     {"wavier", "wavy"},         {"pointier", "pointy"},
      {"bumpier", "bumpy"},     {"tinier", "tiny"},         {"cozier", "cozy"},
  };
  return m;
}

const std::set<std::string>& intensifiers() {
  static const std::set<std::string> s = {"much",          "far",        "slightly",    "way",      "even",
                                          "somewhat",      "considerably", "significantly", "noticeably",
                                          "substantially", "a bit",      "a little",    "a lot",    "a little bit",
                                          "quite a bit",   "just",       "very",        "bit"};
  return s;
}

// Lower-case, split on spaces, "x's" -> "x 's", punctuation off the ends,
// commas kept as their own word.
Words split_utterance(const std::string& utterance) {
  std::string s;
  for (unsigned char c : utterance) {
    if (c == ',') {
      s += " , ";
    } else {
      s += char(std::tolower(c));
    }
  }
  Words out;
  size_t i = 0;
  while (i < s.size()) {
    while (i < s.size() && std::isspace(static_cast<unsigned char>(s[i]))) ++i;
    size_t j = i;
    while (j < s.size() && !std::isspace(static_cast<unsigned char>(s[j]))) ++j;
    std::string w = s.substr(i, j - i);
    i = j;
    while (!w.empty() && std::string(".!?;:\"()").find(w.back()) != std::string::npos) w.pop_back();
    while (!w.empty() && std::string("\"(").find(w.front()) != std::string::npos) w.erase(w.begin());
    if (w.empty()) continue;
    if (w.size() > 2 && w.compare(w.size() - 2, 2, "'s") == 0) {
      out.push_back(w.substr(0, w.size() - 2));
      out.push_back("'s");
    } else if (w == "doesn't" || w == "don't") {
      out.push_back(w == "doesn't" ? "does" : "do");
      out.push_back("not");
    } else if (w == "isn't" || w == "aren't") {
      out.push_back(w == "isn't" ? "is" : "are");
      out.push_back("not");
    } else {
      out.push_back(w);
    }
  }
  return out;
}

// Rule 1: comparatives to base adjectives, intensifiers before them dropped.
Words base_adjectives(const Words& in) {
  Words w;
  std::vector<bool> from_comparative;
  for (size_t i = 0; i < in.size(); ++i) {
    if (in[i] == "-er") {
      if (!from_comparative.empty()) from_comparative.back() = true;
      continue;
    }
    if (in[i] == "more" && i + 1 < in.size() && in[i + 1] != "than") {  // "more rounded" -> "rounded"
      w.push_back(in[i + 1]);
      from_comparative.push_back(true);
      ++i;
      continue;
    }
    auto it = comparatives().find(in[i]);
    if (it != comparatives().end()) {
      w.push_back(it->second);
      from_comparative.push_back(true);
    } else {
      w.push_back(in[i]);
      from_comparative.push_back(false);
    }
  }
  // Drop intensifiers (1..3 words) right before an adjective from a comparative.
  Words out;
  for (size_t i = 0; i < w.size(); ++i) {
    if (from_comparative[i]) {
      for (int len = 3; len >= 1; --len) {
        if (int(out.size()) < len) continue;
        Words tail(out.end() - len, out.end());
        if (intensifiers().count(join(tail))) {
          out.resize(out.size() - size_t(len));
          break;
        }
      }
    }
    out.push_back(w[i]);
  }
  // "than the source"/"than before" adds nothing to a description.
  for (size_t i = 0; i < out.size(); ++i)
    if (out[i] == "than") {
      out.resize(i);
      break;
    }
  return out;
}

bool is_aux(const std::string& w) {
  static const std::set<std::string> s = {"is", "are", "has", "have", "does", "do", "was", "were",
                                          "looks", "look", "seems", "seem", "lacks", "lack"};
  return s.count(w) != 0;
}

bool is_function_word(const std::string& w) {
  static const std::set<std::string> s = {"of",   "on",   "in",    "at",   "with", "and",   "or",    "to",
                                          "from", "near", "under", "over", "below", "above", "by",   "for",
                                          "that", "which", "is",   "are",  "its",  "the",   "a",     "an",
                                          ",",    "as",   "than",  "but",  "not",  "no",    "this"};
  return s.count(w) != 0;
}

// Rule 3 for an object subject ("it", "the target chair") followed by w[i..].
std::string object_predicate(const Words& w, size_t i) {
  auto rest = [&](size_t k) { return join(w, k); };
  if (i >= w.size()) return "";
  if (match_at(w, i, {"does", "not", "have"}) || match_at(w, i, {"do", "not", "have"}))
    return "without " + rest(i + 3);
  if (match_at(w, i, {"has", "not", "got"})) return "without " + rest(i + 3);
  if (match_at(w, i, {"has", "no"}) || match_at(w, i, {"have", "no"})) return "with no " + rest(i + 2);
  if (match_at(w, i, {"lacks"}) || match_at(w, i, {"lack"})) return "without " + rest(i + 1);
  if (w[i] == "has" || w[i] == "have") return "with " + rest(i + 1);
  if (w[i] == "is" || w[i] == "are") return "that is " + rest(i + 1);
  return "that " + rest(i);
}

// The part noun phrase with its determiner: "the legs" -> "legs", "the back" -> "a back".
std::string part_phrase(Words np) {
  // "legs of the target" -> "legs"
  for (const Words& tail : {Words{"of", "the", "target"}, Words{"of", "target"}, Words{"on", "the", "target"},
                            Words{"of", "it"}, Words{"in", "the", "target"}})
    for (size_t k = 0; k + tail.size() <= np.size(); ++k)
      if (match_at(np, k, tail)) {
        np.erase(np.begin() + long(k), np.begin() + long(k + tail.size()));
        break;
      }
  if (!np.empty() && (np[0] == "the" || np[0] == "its" || np[0] == "their")) np.erase(np.begin());
  if (np.empty()) return "";
  static const std::set<std::string> quantifiers = {"all", "both", "each", "every", "some", "one", "two", "three",
                                                    "four", "five", "six", "many", "several", "a", "an", "no"};
  if (quantifiers.count(np[0]) || is_plural(np.back())) return join(np);
  return article(np[0]) + " " + join(np);
}

// True when p is one adjective or "A and B" (then "a A <part>" reads right).
bool is_simple_adjectives(const Words& p) {
  if (p.size() == 1) return !is_function_word(p[0]);
  if (p.size() == 3 && p[1] == "and") return !is_function_word(p[0]) && !is_function_word(p[2]);
  return false;
}

// Rule 3 for a part subject: np (the part words) + w[i..] (verb phrase).
std::string part_predicate(const Words& np, const Words& w, size_t i) {
  Words np_clean = np;
  if (i < w.size() && (w[i] == "is" || w[i] == "are")) {
    Words pred(w.begin() + long(i) + 1, w.end());
    if (is_simple_adjectives(pred)) {
      std::string part = part_phrase(np_clean);  // "a back" / "legs"
      const bool has_article = part.rfind("a ", 0) == 0 || part.rfind("an ", 0) == 0;
      std::string noun = has_article ? part.substr(part.find(' ') + 1) : part;
      const std::string adj = join(pred);
      return "with " + (has_article ? article(adj) + " " : std::string()) + adj + " " + noun;
    }
  }
  // Anything else keeps the verb phrase: "a chair with legs that do not curve".
  return "with " + part_phrase(np_clean) + " that " + join(w, i);
}

}  // namespace

std::string general_prompt(const std::string& category) {
  std::string c = category;
  std::replace(c.begin(), c.end(), '_', ' ');
  c = to_lower(c);
  return article(c) + " " + c;
}

std::string descriptive_prompt(const std::string& utterance, const std::string& category) {
  const std::string head = general_prompt(category);
  std::string cat = head.substr(head.find(' ') + 1);
  Words w = base_adjectives(split_utterance(utterance));
  if (w.empty()) return head;
  if (match_at(w, 0, {"it", "'s"})) w[1] = "is";  // "it's" = "it is"

  // Rule 2: object subjects ("the target chair", "it", "this one") and possessives.
  std::vector<Words> object_subjects;
  for (const Words& base : {Words{"the", "target"}, Words{"target"}, Words{"this"}, Words{"the"}, Words{"that"}}) {
    for (const std::string& noun : {cat, cat + "s", std::string("object"), std::string("shape"), std::string("one")}) {
      Words s = base;
      for (const auto& x : split_utterance(noun)) s.push_back(x);
      object_subjects.push_back(s);
    }
  }
  object_subjects.push_back({"the", "target"});
  object_subjects.push_back({"target"});
  object_subjects.push_back({"it"});
  object_subjects.push_back({"this"});
  std::sort(object_subjects.begin(), object_subjects.end(),
            [](const Words& a, const Words& b) { return a.size() > b.size(); });

  std::string phrase;
  size_t i = 0;
  bool object_subject = false;
  for (const Words& s : object_subjects)
    if (match_at(w, 0, s)) {
      i = s.size();
      object_subject = true;
      break;
    }
  if (object_subject && i < w.size() && w[i] == "'s") {
    ++i;  // "the target 's legs ..." : the part is the subject
    object_subject = false;
  } else if (!object_subject && !w.empty() && w[0] == "its") {
    i = 1;
  }

  if (!object_subject && i == 0 && is_aux(w[0])) object_subject = true;  // "has no armrests": subject left out
  if (object_subject && i < w.size() && is_aux(w[i])) {
    phrase = object_predicate(w, i);
  } else if (match_at(w, i, {"there", "is"}) || match_at(w, i, {"there", "are"})) {
    const size_t k = i + 2;
    if (match_at(w, k, {"no"})) phrase = "with no " + join(w, k + 1);
    else if (match_at(w, k, {"not"})) phrase = "without " + join(w, k + 1);
    else phrase = "with " + join(w, k);
  } else if (object_subject && i < w.size() && !is_function_word(w[i]) &&
             std::none_of(w.begin() + long(i), w.end(), is_aux)) {
    // "it leans back": an object subject with a plain verb
    phrase = "that " + join(w, i);
  } else {
    // A part subject: the words up to the first auxiliary verb.
    size_t v = std::string::npos;
    for (size_t k = i + 1; k < w.size(); ++k)
      if (is_aux(w[k])) {
        v = k;
        break;
      }
    if (v == std::string::npos) {
      // "the backrest comes to a point", "the legs meet the top": article, noun, verb
      const size_t n = (i < w.size() && w[i] == "the") ? i + 1 : std::string::npos;
      if (n != std::string::npos && n + 1 < w.size() && !is_function_word(w[n + 1])) {
        const std::string& noun = w[n];
        const std::string& verb = w[n + 1];
        const bool singular_verb = verb.size() > 2 && verb.back() == 's' && !is_plural(noun);
        const bool plural_verb = is_plural(noun) && verb.back() != 's';
        if (singular_verb || plural_verb) v = n + 1;
      }
    }
    if (v != std::string::npos) {
      phrase = part_predicate(Words(w.begin() + long(i), w.begin() + long(v)), w, v);
    } else {
      Words rest(w.begin() + long(i), w.end());
      if (!rest.empty() && rest[0] == "the") rest.erase(rest.begin());
      phrase = rest.empty() ? "" : "with " + join(rest);
    }
  }
  std::string out = head;
  if (!phrase.empty()) out += " " + phrase;
  // Tidy spacing ("with  legs" when a part was empty).
  std::string tidy;
  for (char c : out)
    if (!(c == ' ' && (tidy.empty() || tidy.back() == ' '))) tidy += c;
  while (!tidy.empty() && tidy.back() == ' ') tidy.pop_back();
  return tidy;
}

std::string descriptive_prompt_for_row(const std::string& utterance_llama3, const std::string& utterance,
                                       const std::string& category) {
  std::string l = utterance_llama3;
  while (!l.empty() && std::isspace(static_cast<unsigned char>(l.back()))) l.pop_back();
  while (!l.empty() && std::isspace(static_cast<unsigned char>(l.front()))) l.erase(l.begin());
  const std::string lower = to_lower(l);
  if (!l.empty() && lower != "nan" && lower != "none") return l;
  return descriptive_prompt(utterance, category);
}

}  // namespace bpc::metrics
