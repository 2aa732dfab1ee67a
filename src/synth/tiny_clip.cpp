#include "blendedpc/synth/tiny_clip.hpp"

#include <cmath>
#include <map>

#include "blendedpc/core/error.hpp"
#include "blendedpc/core/random.hpp"
#include "blendedpc/text/tokenizer.hpp"

namespace bpc::synth {

using namespace bpc::text;  // split_words, clean_text, byte_to_unicode, Tokenizer

namespace {
std::string utf8_of(char32_t c) {
  std::string s;
  if (c < 0x80) s += char(c);
  else if (c < 0x800) { s += char(0xC0 | (c >> 6)); s += char(0x80 | (c & 0x3F)); }
  else { s += char(0xE0 | (c >> 12)); s += char(0x80 | ((c >> 6) & 0x3F)); s += char(0x80 | (c & 0x3F)); }
  return s;
}

}  // namespace

std::string learn_bpe_merges(const std::vector<std::string>& corpus, int n_merges) {
  std::map<std::vector<std::string>, int> words;  // symbol sequence -> count
  for (auto& line : corpus)
    for (auto& w : split_words(clean_text(line))) {
      std::vector<std::string> sym;
      for (unsigned char b : w) sym.push_back(utf8_of(byte_to_unicode(b)));
      if (sym.empty()) continue;
      sym.back() += "</w>";
      words[sym]++;
    }
  std::string out;
  for (int m = 0; m < n_merges; ++m) {
    std::map<std::pair<std::string, std::string>, int> pairs;
    for (auto& [sym, cnt] : words)
      for (size_t i = 0; i + 1 < sym.size(); ++i) pairs[{sym[i], sym[i + 1]}] += cnt;
    if (pairs.empty()) break;
    auto best = pairs.begin();
    for (auto it = pairs.begin(); it != pairs.end(); ++it)
      if (it->second > best->second) best = it;  // map order: ties keep the smallest pair
    auto [a, b] = best->first;
    out += a + " " + b + "\n";
    std::map<std::vector<std::string>, int> next;
    for (auto& [sym, cnt] : words) {
      std::vector<std::string> s2;
      for (size_t i = 0; i < sym.size(); ++i) {
        if (i + 1 < sym.size() && sym[i] == a && sym[i + 1] == b) {
          s2.push_back(a + b);
          ++i;
        } else {
          s2.push_back(sym[i]);
        }
      }
      next[s2] += cnt;
    }
    words.swap(next);
  }
  return out;
}

const std::vector<std::string>& default_prompt_corpus() {
  static const std::vector<std::string> c = {
      "COPY", "shorter legs", "longer legs", "thinner legs", "thicker legs", "the target has shorter legs",
      "the chair has a taller back", "a shorter back", "a thicker seat", "a thinner seat", "wider seat",
      "the target has arms", "no arms", "curved back", "straight legs", "the legs are splayed",
      "a thicker top", "a thinner top", "a round top", "a square top", "the table top is thicker",
      "longer table legs", "a wider support", "the lamp has a larger shade", "a smaller shade",
      "a thicker tube", "a thinner tube", "a taller lamp", "rounded base", "a wider base", "a bigger bulb",
      "it has shorter legs", "it has a thinner back", "a chair with short legs", "a table with thick top",
      "a lamp with a large shade"};
  return c;
}

weights::SafeTensorsWriter tiny_clip_text_weights(int width, int layers, int heads, int embed_dim,
                                                  const std::string& merges_text, uint64_t seed, int context) {
  Tokenizer tok = Tokenizer::from_merges_text(merges_text);
  const int vocab = tok.vocab_size();
  weights::SafeTensorsWriter w;
  auto add = [&](const std::string& name, const weights::Shape& shape, float mean, float sd) {
    std::vector<float> v(size_t(weights::shape_numel(shape)));
    fill_uniform(v.data(), v.size(), name, seed, mean, sd);
    w.add_f32(name, shape, v.data());
  };
  const float lin = 1.f / std::sqrt(float(width));
  add("token_embedding.weight", {vocab, width}, 0.f, 0.02f);
  add("positional_embedding", {context, width}, 0.f, 0.01f);
  for (int i = 0; i < layers; ++i) {
    std::string p = "transformer.resblocks." + std::to_string(i) + ".";
    add(p + "attn.in_proj_weight", {3 * width, width}, 0.f, lin);
    add(p + "attn.in_proj_bias", {3 * width}, 0.f, 0.02f);
    add(p + "attn.out_proj.weight", {width, width}, 0.f, lin);
    add(p + "attn.out_proj.bias", {width}, 0.f, 0.02f);
    add(p + "ln_1.weight", {width}, 1.f, 0.05f);
    add(p + "ln_1.bias", {width}, 0.f, 0.02f);
    add(p + "mlp.c_fc.weight", {4 * width, width}, 0.f, lin);
    add(p + "mlp.c_fc.bias", {4 * width}, 0.f, 0.02f);
    add(p + "mlp.c_proj.weight", {width, 4 * width}, 0.f, 1.f / std::sqrt(float(4 * width)));
    add(p + "mlp.c_proj.bias", {width}, 0.f, 0.02f);
    add(p + "ln_2.weight", {width}, 1.f, 0.05f);
    add(p + "ln_2.bias", {width}, 0.f, 0.02f);
  }
  add("ln_final.weight", {width}, 1.f, 0.05f);
  add("ln_final.bias", {width}, 0.f, 0.02f);
  add("text_projection", {width, embed_dim}, 0.f, lin);
  float ls = std::log(1.f / 0.07f);
  w.add_f32("logit_scale", {1}, &ls);
  w.add("bpe_merges", weights::DType::U8, {int64_t(merges_text.size())}, merges_text.data());
  w.set_model("clip-text", {{"width", width}, {"layers", layers}, {"heads", heads}, {"context", context},
                            {"embed_dim", embed_dim}, {"vocab", vocab}});
  return w;
}

// ---------------------------------------------------------------------------
// The CLIP vision tower (model/clip_vision.hpp).

namespace {

// Uniform in [-sqrt3 std, sqrt3 std] (zero mean, standard deviation std) plus mean.
std::vector<float> uniform_values(const std::string& name, uint64_t seed, size_t n, double mean, double std) {
  std::vector<float> v(n);
  fill_uniform(v.data(), n, name, seed, float(mean), float(std));
  return v;
}

}  // namespace

void add_tiny_clip_vision_tensors(weights::SafeTensorsWriter& wr, const model::ClipVisionConfig& cfg, uint64_t seed,
                                  const std::string& p) {
  const int64_t W = cfg.width, P = cfg.patch, T = int64_t(cfg.grid) * cfg.grid + 1, E = cfg.embed_dim;
  if (W <= 0 || P <= 0 || cfg.grid <= 0 || E <= 0 || cfg.layers <= 0 || cfg.heads <= 0 || W % cfg.heads)
    throw InputError("tiny clip vision", "invalid config (width, patch, grid, embed_dim, layers, heads)");
  auto add = [&](const std::string& name, const weights::Shape& shape, double mean, double std) {
    auto v = uniform_values(p + name, seed, size_t(weights::shape_numel(shape)), mean, std);
    wr.add_f32(p + name, shape, v.data());
  };
  const double emb = 1.0 / std::sqrt(double(W));
  add("class_embedding", {W}, 0, emb);
  add("positional_embedding", {T, W}, 0, emb);
  add("proj", {W, E}, 0, emb);
  add("conv1.weight", {W, 3, P, P}, 0, 1.0 / std::sqrt(double(3 * P * P)));
  add("ln_pre.weight", {W}, 1, 0.05);
  add("ln_pre.bias", {W}, 0, 0.02);
  for (int i = 0; i < cfg.layers; ++i) {
    const std::string b = "transformer.resblocks." + std::to_string(i) + ".";
    add(b + "attn.in_proj_weight", {3 * W, W}, 0, 1.0 / std::sqrt(double(W)));
    add(b + "attn.in_proj_bias", {3 * W}, 0, 0.02);
    add(b + "attn.out_proj.weight", {W, W}, 0, 1.0 / std::sqrt(double(W)));
    add(b + "attn.out_proj.bias", {W}, 0, 0.02);
    add(b + "ln_1.weight", {W}, 1, 0.05);
    add(b + "ln_1.bias", {W}, 0, 0.02);
    add(b + "mlp.c_fc.weight", {4 * W, W}, 0, 1.0 / std::sqrt(double(W)));
    add(b + "mlp.c_fc.bias", {4 * W}, 0, 0.02);
    add(b + "mlp.c_proj.weight", {W, 4 * W}, 0, 1.0 / std::sqrt(double(4 * W)));
    add(b + "mlp.c_proj.bias", {W}, 0, 0.02);
    add(b + "ln_2.weight", {W}, 1, 0.05);
    add(b + "ln_2.bias", {W}, 0, 0.02);
  }
  add("ln_post.weight", {W}, 1, 0.05);
  add("ln_post.bias", {W}, 0, 0.02);
}

weights::SafeTensorsWriter tiny_clip_vision_weights(const model::ClipVisionConfig& cfg, uint64_t seed,
                                                    const std::string& prefix) {
  weights::SafeTensorsWriter w;
  add_tiny_clip_vision_tensors(w, cfg, seed, prefix);
  w.set_model("clip-vision", {{"width", cfg.width},
                              {"layers", cfg.layers},
                              {"heads", cfg.heads},
                              {"patch", cfg.patch},
                              {"resolution", cfg.grid * cfg.patch},
                              {"embed_dim", cfg.embed_dim}});
  return w;
}

}  // namespace bpc::synth
