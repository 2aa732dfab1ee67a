#include "blendedpc/text/tokenizer.hpp"

#include <zlib.h>

#include <algorithm>
#include <cstring>
#include <mutex>
#include <unordered_map>

#include "blendedpc/core/error.hpp"
#include "unicode_tables.hpp"

namespace bpc::text {
namespace {

namespace U = unicode;

// ---------------------------------------------------------------- UTF-8 ----

std::u32string decode_utf8(std::string_view s, const char* subject) {
  std::u32string out;
  out.reserve(s.size());
  size_t i = 0;
  while (i < s.size()) {
    uint8_t b = uint8_t(s[i]);
    char32_t cp;
    int n;
    if (b < 0x80) {
      cp = b, n = 1;
    } else if ((b & 0xE0) == 0xC0) {
      cp = b & 0x1F, n = 2;
    } else if ((b & 0xF0) == 0xE0) {
      cp = b & 0x0F, n = 3;
    } else if ((b & 0xF8) == 0xF0) {
      cp = b & 0x07, n = 4;
    } else {
      throw InputError(subject, "invalid UTF-8 at byte " + std::to_string(i));
    }
    if (i + size_t(n) > s.size())
      throw InputError(subject, "truncated UTF-8 sequence at byte " + std::to_string(i));
    for (int k = 1; k < n; ++k) {
      uint8_t c = uint8_t(s[i + size_t(k)]);
      if ((c & 0xC0) != 0x80) throw InputError(subject, "invalid UTF-8 at byte " + std::to_string(i));
      cp = (cp << 6) | (c & 0x3F);
    }
    static const char32_t kMin[5] = {0, 0, 0x80, 0x800, 0x10000};
    if (cp < kMin[n] || cp > 0x10FFFF || (cp >= 0xD800 && cp <= 0xDFFF))
      throw InputError(subject, "invalid UTF-8 (overlong, surrogate or out of range) at byte " +
                                    std::to_string(i));
    out.push_back(cp);
    i += size_t(n);
  }
  return out;
}

void append_utf8(std::string& out, char32_t cp) {
  if (cp < 0x80) {
    out.push_back(char(cp));
  } else if (cp < 0x800) {
    out.push_back(char(0xC0 | (cp >> 6)));
    out.push_back(char(0x80 | (cp & 0x3F)));
  } else if (cp < 0x10000) {
    out.push_back(char(0xE0 | (cp >> 12)));
    out.push_back(char(0x80 | ((cp >> 6) & 0x3F)));
    out.push_back(char(0x80 | (cp & 0x3F)));
  } else {
    out.push_back(char(0xF0 | (cp >> 18)));
    out.push_back(char(0x80 | ((cp >> 12) & 0x3F)));
    out.push_back(char(0x80 | ((cp >> 6) & 0x3F)));
    out.push_back(char(0x80 | (cp & 0x3F)));
  }
}

std::string encode_utf8(std::u32string_view s) {
  std::string out;
  out.reserve(s.size());
  for (char32_t c : s) append_utf8(out, c);
  return out;
}

// ------------------------------------------------------ character classes --

bool in_ranges(const U::CodeRange* r, size_t n, char32_t cp) {
  // last range with lo <= cp
  const U::CodeRange* end = r + n;
  const U::CodeRange* it =
      std::upper_bound(r, end, cp, [](char32_t v, const U::CodeRange& x) { return v < x.lo; });
  if (it == r) return false;
  --it;
  return cp <= it->hi;
}

bool is_letter(char32_t c) {
  if (c < 0x80) return (c | 0x20) >= 'a' && (c | 0x20) <= 'z';
  return in_ranges(U::kLetterRanges, U::kLetterRanges_size, c);
}
bool is_number(char32_t c) {
  if (c < 0x80) return c >= '0' && c <= '9';
  return in_ranges(U::kNumberRanges, U::kNumberRanges_size, c);
}
// Python's str.isspace() (used by str.strip()).
bool is_python_space(char32_t c) { return in_ranges(U::kPythonSpaceRanges, U::kPythonSpaceRanges_size, c); }
// The `regex` module's \s in a str pattern: the Unicode White_Space property
// (regex/_regex_core.py maps \s to SPACE = White_Space), fixed since Unicode 6.3.
// Unlike str.isspace() it excludes U+001C..U+001F.
bool is_regex_space(char32_t c) {
  return (c >= 0x09 && c <= 0x0D) || c == 0x20 || c == 0x85 || c == 0xA0 || c == 0x1680 ||
         (c >= 0x2000 && c <= 0x200A) || c == 0x2028 || c == 0x2029 || c == 0x202F || c == 0x205F ||
         c == 0x3000;
}
bool is_cased(char32_t c) { return in_ranges(U::kCasedRanges, U::kCasedRanges_size, c); }
bool is_case_ignorable(char32_t c) {
  return in_ranges(U::kCaseIgnorableRanges, U::kCaseIgnorableRanges_size, c);
}

// ------------------------------------------------------------ lowercase ----

char32_t lower_single(char32_t c) {
  if (c < 0x80) return (c >= 'A' && c <= 'Z') ? c + 32 : c;
  const U::LowerRun* r = U::kLowerRuns;
  const U::LowerRun* end = r + U::kLowerRuns_size;
  const U::LowerRun* it = std::upper_bound(r, end, c, [](char32_t v, const U::LowerRun& x) { return v < x.lo; });
  if (it == r) return c;
  --it;
  if (c <= it->hi && (c - it->lo) % char32_t(it->stride) == 0) return char32_t(int32_t(c) + it->delta);
  return c;
}

// Python's str.lower(), CPython Objects/unicodeobject.c lower_ucs4 +
// handle_capital_sigma: U+03A3 becomes final sigma when preceded by a cased
// character (skipping case-ignorable ones) and not followed by one.
std::u32string lower(std::u32string_view s) {
  std::u32string out;
  out.reserve(s.size());
  for (size_t i = 0; i < s.size(); ++i) {
    char32_t c = s[i];
    if (c == 0x3A3) {
      size_t j = i;
      bool final_sigma = false;
      while (j > 0 && is_case_ignorable(s[j - 1])) --j;
      final_sigma = j > 0 && is_cased(s[j - 1]);
      if (final_sigma) {
        size_t k = i + 1;
        while (k < s.size() && is_case_ignorable(s[k])) ++k;
        final_sigma = k == s.size() || !is_cased(s[k]);
      }
      out.push_back(final_sigma ? 0x3C2 : 0x3C3);
      continue;
    }
    bool special = false;
    if (c >= 0x80) {
      for (size_t k = 0; k < U::kLowerSpecials_size; ++k) {
        if (U::kLowerSpecials[k].cp == c) {
          for (int m = 0; m < U::kLowerSpecials[k].n; ++m) out.push_back(U::kLowerSpecials[k].lower[m]);
          special = true;
          break;
        }
      }
    }
    if (!special) out.push_back(lower_single(c));
  }
  return out;
}

// --------------------------------------------------------- html.unescape ---

const char* find_entity(const std::string& name) {
  const U::HtmlEntity* b = U::kHtmlEntities;
  const U::HtmlEntity* e = b + U::kHtmlEntities_size;
  const U::HtmlEntity* it =
      std::lower_bound(b, e, name, [](const U::HtmlEntity& x, const std::string& v) { return std::strcmp(x.name, v.c_str()) < 0; });
  if (it != e && name == it->name) return it->value;
  return nullptr;
}

void append_u32_from_utf8(std::u32string& out, const char* utf8) {
  out += decode_utf8(utf8, "html entity table");
}

bool is_ascii_digit(char32_t c) { return c >= '0' && c <= '9'; }
int hex_value(char32_t c) {
  if (c >= '0' && c <= '9') return int(c - '0');
  if (c >= 'a' && c <= 'f') return int(c - 'a' + 10);
  if (c >= 'A' && c <= 'F') return int(c - 'A' + 10);
  return -1;
}

// Numeric character reference -> replacement, Python html._replace_charref.
void append_charref(std::u32string& out, uint64_t num) {
  for (size_t k = 0; k < U::kInvalidCharrefs_size; ++k) {
    if (U::kInvalidCharrefs[k].num == num) {
      out.push_back(U::kInvalidCharrefs[k].replacement);
      return;
    }
  }
  if ((num >= 0xD800 && num <= 0xDFFF) || num > 0x10FFFF) {
    out.push_back(0xFFFD);
    return;
  }
  const char32_t* ib = U::kInvalidCodepoints;
  const char32_t* ie = ib + U::kInvalidCodepoints_size;
  if (std::binary_search(ib, ie, char32_t(num))) return;
  out.push_back(char32_t(num));
}

// Python html.unescape: re.sub of
//   &(#[0-9]+;?|#[xX][0-9a-fA-F]+;?|[^\t\n\f <&#;]{1,32};?)
// scanning left to right, never rescanning a replacement.
std::u32string unescape(std::u32string_view s) {
  if (s.find(U'&') == std::u32string_view::npos) return std::u32string(s);
  std::u32string out;
  out.reserve(s.size());
  const size_t n = s.size();
  size_t i = 0;
  while (i < n) {
    if (s[i] != U'&') {
      out.push_back(s[i++]);
      continue;
    }
    size_t p = i + 1;
    // Values saturate just above U+10FFFF: anything larger maps to U+FFFD alike.
    constexpr uint64_t kCap = 0x110000;
    if (p < n && s[p] == U'#') {
      size_t q = p + 1;
      uint64_t num = 0;
      if (q < n && is_ascii_digit(s[q])) {
        while (q < n && is_ascii_digit(s[q])) num = std::min(kCap, num * 10 + (s[q++] - U'0'));
      } else if (q + 1 < n && (s[q] == U'x' || s[q] == U'X') && hex_value(s[q + 1]) >= 0) {
        ++q;
        while (q < n && hex_value(s[q]) >= 0) num = std::min(kCap, num * 16 + uint64_t(hex_value(s[q++])));
      } else {
        out.push_back(U'&');  // '#' cannot start a named reference
        i = p;
        continue;
      }
      if (q < n && s[q] == U';') ++q;
      append_charref(out, num);
      i = q;
      continue;
    }
    // Named reference: up to 32 characters outside [\t\n\f <&#;], then ';'?
    size_t q = p;
    auto name_char = [](char32_t c) {
      return c != U'\t' && c != U'\n' && c != U'\f' && c != U' ' && c != U'<' && c != U'&' && c != U'#' &&
             c != U';';
    };
    while (q < n && q - p < 32 && name_char(s[q])) ++q;
    if (q == p) {
      out.push_back(U'&');
      i = p;
      continue;
    }
    if (q < n && s[q] == U';') ++q;
    std::u32string_view ref = s.substr(p, q - p);
    // The table's names are ASCII; a name with other characters matches only
    // through an ASCII prefix.
    std::string ascii;
    for (char32_t c : ref) {
      if (c >= 0x80) break;
      ascii.push_back(char(c));
    }
    bool done = false;
    if (ascii.size() == ref.size()) {
      if (const char* v = find_entity(ascii)) {
        append_u32_from_utf8(out, v);
        done = true;
      }
    }
    // Longest prefix of length len-1 .. 2 (html._replace_charref).
    for (size_t x = std::min(ref.size() - 1, ascii.size()); !done && x >= 2; --x) {
      if (const char* v = find_entity(ascii.substr(0, x))) {
        append_u32_from_utf8(out, v);
        out.append(ref.substr(x));
        done = true;
      }
    }
    if (!done) {
      out.push_back(U'&');
      out.append(ref);
    }
    i = q;
  }
  return out;
}

// ------------------------------------------------------- whitespace clean --

std::u32string python_strip(std::u32string_view s) {
  size_t b = 0, e = s.size();
  while (b < e && is_python_space(s[b])) ++b;
  while (e > b && is_python_space(s[e - 1])) --e;
  return std::u32string(s.substr(b, e - b));
}

// basic_clean (minus ftfy) + whitespace_clean + lower, simple_tokenizer.py.
std::u32string clean(std::u32string_view text) {
  std::u32string t = python_strip(unescape(unescape(text)));
  std::u32string collapsed;
  collapsed.reserve(t.size());
  for (size_t i = 0; i < t.size();) {
    if (is_regex_space(t[i])) {
      collapsed.push_back(U' ');
      while (i < t.size() && is_regex_space(t[i])) ++i;
    } else {
      collapsed.push_back(t[i++]);
    }
  }
  return lower(python_strip(collapsed));
}

// ------------------------------------------------------------- splitting ---

// Case-insensitive match of one pattern letter under simple case folding
// (the `regex` module's IGNORECASE): s also matches U+017F, k also U+212A.
bool ci_equal(char32_t c, char p) {
  if (c == char32_t(p)) return true;
  if (p >= 'a' && p <= 'z') {
    if (c == char32_t(p - 32)) return true;
    if (p == 's' && c == 0x17F) return true;
    if (p == 'k' && c == 0x212A) return true;
  }
  return false;
}

bool match_at(std::u32string_view s, size_t i, std::string_view lit) {
  if (i + lit.size() > s.size()) return false;
  for (size_t k = 0; k < lit.size(); ++k)
    if (!ci_equal(s[i + k], lit[k])) return false;
  return true;
}

// [^\s\p{L}\p{N}] under IGNORECASE. The `regex` module tests a multi-member
// set against every case variant of the character (_regex.c
// matches_member_ign), so U+0345 COMBINING GREEK YPOGEGRAMMENI, whose simple
// case folding is the letter U+03B9, is outside the negated set; no other
// alternative matches it either, so findall skips it like whitespace. It is the
// only such code point (scripts/gen_unicode_tables.py checks). The one-member
// sets [\p{L}] and [\p{N}] compile to plain property tests.
bool is_other(char32_t c) { return !is_regex_space(c) && !is_letter(c) && !is_number(c) && c != 0x345; }

constexpr std::string_view kSot = "<|startoftext|>";
constexpr std::string_view kEot = "<|endoftext|>";

// regex.findall with CLIP's pattern: the alternatives are tried in order at
// each position, the first that matches wins; whitespace matches none of them
// and is skipped.
std::vector<std::u32string> split(std::u32string_view s) {
  static constexpr std::string_view kContractions[] = {"'s", "'t", "'re", "'ve", "'m", "'ll", "'d"};
  std::vector<std::u32string> words;
  size_t i = 0;
  const size_t n = s.size();
  while (i < n) {
    char32_t c = s[i];
    size_t len = 0;
    if (match_at(s, i, kSot)) {
      len = kSot.size();
    } else if (match_at(s, i, kEot)) {
      len = kEot.size();
    } else if (c == U'\'') {
      for (auto lit : kContractions)
        if (match_at(s, i, lit)) {
          len = lit.size();
          break;
        }
    }
    if (len == 0) {
      if (is_letter(c)) {
        size_t j = i;
        while (j < n && is_letter(s[j])) ++j;
        len = j - i;
      } else if (is_number(c)) {
        len = 1;
      } else if (is_other(c)) {
        size_t j = i;
        while (j < n && is_other(s[j])) ++j;
        len = j - i;
      }
    }
    if (len == 0) {
      ++i;
      continue;
    }
    words.emplace_back(s.substr(i, len));
    i += len;
  }
  return words;
}

// ------------------------------------------------------- byte <-> unicode --

// bytes_to_unicode: printable bytes map to themselves, the other 68 to
// U+0100.. in byte order; ids 0..255 follow the printable-first order.
struct ByteTable {
  char32_t to_unicode[256];
  uint8_t order[256];  // order[id] = byte
  std::string utf8[256];
  ByteTable() {
    auto printable = [](int b) { return (b >= 0x21 && b <= 0x7E) || (b >= 0xA1 && b <= 0xAC) || (b >= 0xAE && b <= 0xFF); };
    int k = 0, extra = 0;
    for (int b = 0; b < 256; ++b)
      if (printable(b)) to_unicode[b] = char32_t(b), order[k++] = uint8_t(b);
    for (int b = 0; b < 256; ++b)
      if (!printable(b)) to_unicode[b] = char32_t(0x100 + extra++), order[k++] = uint8_t(b);
    for (int b = 0; b < 256; ++b) append_utf8(utf8[b], to_unicode[b]);
  }
};
const ByteTable& byte_table() {
  static const ByteTable t;
  return t;
}

// The decompressed text of a gzip file, stopping once it holds max_lines
// newlines (CLIP uses the first 48895 of its 262146 lines).
std::string gunzip_lines(const std::filesystem::path& path, size_t max_lines) {
  gzFile f = gzopen(path.string().c_str(), "rb");
  if (!f) throw InputError(path.string(), "cannot open the BPE merges file (expected a .txt.gz)");
  gzbuffer(f, 1 << 17);
  std::string out;
  size_t newlines = 0;
  std::vector<char> buf(1 << 17);
  while (newlines < max_lines) {
    int got = gzread(f, buf.data(), unsigned(buf.size()));
    if (got < 0) {
      int err = 0;
      std::string msg = gzerror(f, &err);
      gzclose(f);
      throw InputError(path.string(), "corrupt gzip data: " + msg);
    }
    if (got == 0) break;
    newlines += size_t(std::count(buf.data(), buf.data() + got, '\n'));
    out.append(buf.data(), size_t(got));
  }
  gzclose(f);
  return out;
}

// Python str.split() on ASCII whitespace.
std::vector<std::string_view> split_fields(std::string_view line) {
  std::vector<std::string_view> f;
  size_t i = 0;
  auto ws = [](char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\v' || c == '\f'; };
  while (i < line.size()) {
    while (i < line.size() && ws(line[i])) ++i;
    size_t j = i;
    while (j < line.size() && !ws(line[j])) ++j;
    if (j > i) f.push_back(line.substr(i, j - i));
    i = j;
  }
  return f;
}

std::vector<std::string_view> split_lines(std::string_view text) {
  std::vector<std::string_view> lines;
  size_t b = 0;
  for (;;) {
    size_t e = text.find('\n', b);
    if (e == std::string_view::npos) {
      lines.push_back(text.substr(b));
      break;
    }
    lines.push_back(text.substr(b, e - b));
    b = e + 1;
  }
  return lines;
}

}  // namespace

// ------------------------------------------------------------- Tokenizer ---

struct Tokenizer::Impl {
  std::vector<std::string> vocab;                   // id -> string
  std::unordered_map<std::string, int> encoder;     // string -> id (last one wins, as dict(zip()))
  std::unordered_map<std::string, int> bpe_ranks;   // "A B" -> rank (last one wins)
  int n_merges = 0;
  int sot = 0, eot = 0;

  struct Word {
    std::vector<int> ids;
    std::vector<std::string> pieces;
  };
  mutable std::mutex cache_mutex;
  mutable std::unordered_map<std::string, Word> cache;  // byte-encoded word -> BPE

  int rank(const std::string& a, const std::string& b) const {
    std::string key;
    key.reserve(a.size() + b.size() + 1);
    key.append(a).push_back(' ');
    key.append(b);
    auto it = bpe_ranks.find(key);
    return it == bpe_ranks.end() ? -1 : it->second;
  }

  // SimpleTokenizer.bpe: merge the lowest-ranked adjacent pair everywhere,
  // left to right, until none is ranked or one symbol is left.
  std::vector<std::string> bpe(const std::u32string& word_chars) const {
    std::vector<std::string> word;
    word.reserve(word_chars.size());
    for (char32_t c : word_chars) {
      std::string s;
      append_utf8(s, c);
      word.push_back(std::move(s));
    }
    if (word.empty()) return word;
    word.back() += "</w>";
    while (word.size() > 1) {
      int best = -1;
      size_t best_at = 0;
      for (size_t k = 0; k + 1 < word.size(); ++k) {
        int r = rank(word[k], word[k + 1]);
        if (r >= 0 && (best < 0 || r < best)) best = r, best_at = k;
      }
      if (best < 0) break;
      const std::string first = word[best_at], second = word[best_at + 1];
      std::vector<std::string> merged;
      merged.reserve(word.size());
      for (size_t k = 0; k < word.size();) {
        if (k + 1 < word.size() && word[k] == first && word[k + 1] == second) {
          merged.push_back(first + second);
          k += 2;
        } else {
          merged.push_back(std::move(word[k]));
          k += 1;
        }
      }
      word = std::move(merged);
    }
    return word;
  }

  // Returns a copy: another thread may clear the cache meanwhile.
  Word lookup(const std::u32string& piece) const {
    // The word as CLIP's byte-encoded string (UTF-8 bytes through bytes_to_unicode).
    const ByteTable& bt = byte_table();
    std::string utf8 = encode_utf8(piece);
    std::u32string chars;
    chars.reserve(utf8.size());
    for (char b : utf8) chars.push_back(bt.to_unicode[uint8_t(b)]);
    std::string key = encode_utf8(chars);
    {
      std::lock_guard<std::mutex> lock(cache_mutex);
      auto it = cache.find(key);
      if (it != cache.end()) return it->second;
    }
    Word w;
    if (key == kSot || key == kEot) {
      // The cache upstream starts with the two special strings, unsplit.
      w.pieces = {key};
      w.ids = {key == kSot ? sot : eot};
    } else {
      w.pieces = bpe(chars);
      for (const auto& p : w.pieces) {
        auto it = encoder.find(p);
        if (it == encoder.end()) throw Error("tokenizer", "BPE piece '" + p + "' is not in the vocabulary");
        w.ids.push_back(it->second);
      }
    }
    std::lock_guard<std::mutex> lock(cache_mutex);
    // Bounded, so a long evaluation over many prompts does not grow without end.
    if (cache.size() > (1u << 16)) cache.clear();
    cache.emplace(std::move(key), w);
    return w;
  }
};

Tokenizer::Tokenizer(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Tokenizer::Tokenizer(Tokenizer&&) noexcept = default;
Tokenizer& Tokenizer::operator=(Tokenizer&&) noexcept = default;
Tokenizer::~Tokenizer() = default;

std::string Tokenizer::merges_text_from_gz(const std::filesystem::path& path) {
  std::string all = gunzip_lines(path, size_t(kClipMergeCount) + 1);
  auto lines = split_lines(all);
  // Lines 1 .. kClipMergeCount (simple_tokenizer.py: merges[1:49152-256-2+1]).
  if (lines.size() < size_t(kClipMergeCount) + 1)
    throw InputError(path.string(), "expected at least " + std::to_string(kClipMergeCount + 1) +
                                        " lines (header + merges), found " + std::to_string(lines.size()));
  std::string out;
  out.reserve(all.size());
  for (size_t k = 1; k <= size_t(kClipMergeCount); ++k) out.append(lines[k]).push_back('\n');
  return out;
}

Tokenizer Tokenizer::from_merges_gz(const std::filesystem::path& path) {
  return from_merges_text(merges_text_from_gz(path), kClipMergeCount, path.string());
}

Tokenizer Tokenizer::from_merges_text(std::string_view text, int max_merges, const std::string& subject) {
  auto lines = split_lines(text);
  size_t first = 0;
  if (!lines.empty() && lines[0].find("#version") != std::string_view::npos) first = 1;
  size_t last = lines.size();
  if (last > first && lines[last - 1].empty()) --last;  // the final newline
  if (max_merges >= 0) last = std::min(last, first + size_t(max_merges));

  auto impl = std::make_unique<Impl>();
  const ByteTable& bt = byte_table();
  impl->vocab.reserve(512 + (last - first) + 2);
  for (int id = 0; id < 256; ++id) impl->vocab.push_back(bt.utf8[bt.order[id]]);
  for (int id = 0; id < 256; ++id) impl->vocab.push_back(bt.utf8[bt.order[id]] + "</w>");
  impl->bpe_ranks.reserve(last - first);
  for (size_t k = first; k < last; ++k) {
    auto f = split_fields(lines[k]);
    if (f.size() != 2)
      throw InputError(subject, "line " + std::to_string(k + 1) + ": expected a merge 'A B', found '" +
                                    std::string(lines[k].substr(0, 80)) + "'");
    std::string key;
    key.reserve(f[0].size() + f[1].size() + 1);
    key.append(f[0]).push_back(' ');
    key.append(f[1]);
    impl->bpe_ranks.insert_or_assign(std::move(key), int(k - first));
    std::string joined;
    joined.reserve(f[0].size() + f[1].size());
    joined.append(f[0]).append(f[1]);
    impl->vocab.push_back(std::move(joined));
  }
  impl->n_merges = int(last - first);
  impl->vocab.emplace_back(kSot);
  impl->vocab.emplace_back(kEot);
  impl->encoder.reserve(impl->vocab.size());
  for (size_t id = 0; id < impl->vocab.size(); ++id) impl->encoder[impl->vocab[id]] = int(id);
  impl->sot = impl->encoder.at(std::string(kSot));
  impl->eot = impl->encoder.at(std::string(kEot));
  return Tokenizer(std::move(impl));
}

int Tokenizer::vocab_size() const { return int(impl_->vocab.size()); }
int Tokenizer::n_merges() const { return impl_->n_merges; }
int Tokenizer::sot() const { return impl_->sot; }
int Tokenizer::eot() const { return impl_->eot; }

const std::string& Tokenizer::token_string(int id) const {
  if (id < 0 || id >= vocab_size())
    throw InputError("tokenizer", "token id " + std::to_string(id) + " outside [0, " +
                                      std::to_string(vocab_size()) + ")");
  return impl_->vocab[size_t(id)];
}

std::vector<int> Tokenizer::encode(std::string_view utf8) const {
  std::vector<int> out;
  for (const auto& w : split(clean(decode_utf8(utf8, "prompt")))) {
    const Impl::Word word = impl_->lookup(w);
    out.insert(out.end(), word.ids.begin(), word.ids.end());
  }
  return out;
}

std::vector<std::string> Tokenizer::pieces(std::string_view utf8) const {
  std::vector<std::string> out;
  for (const auto& w : split(clean(decode_utf8(utf8, "prompt")))) {
    const Impl::Word word = impl_->lookup(w);
    out.insert(out.end(), word.pieces.begin(), word.pieces.end());
  }
  return out;
}

std::vector<int32_t> Tokenizer::ids(std::string_view utf8, int context_length) const {
  if (context_length < 2)
    throw InputError("tokenizer", "context length must be at least 2 (SOT and EOT), got " +
                                      std::to_string(context_length));
  std::vector<int> bpe = encode(utf8);
  std::vector<int32_t> out;
  out.reserve(bpe.size() + 2);
  out.push_back(sot());
  out.insert(out.end(), bpe.begin(), bpe.end());
  out.push_back(eot());
  if (out.size() > size_t(context_length)) {
    out.resize(size_t(context_length));
    out.back() = eot();
  }
  return out;
}

std::vector<int32_t> Tokenizer::tokenize(std::string_view utf8, int context_length) const {
  std::vector<int32_t> out = ids(utf8, context_length);
  out.resize(size_t(context_length), 0);
  return out;
}

int Tokenizer::eot_index(std::span<const int32_t> tokens) {
  if (tokens.empty()) throw InputError("tokenizer", "eot_index of an empty token row");
  return int(std::max_element(tokens.begin(), tokens.end()) - tokens.begin());
}

// ------------------------------------------------------------ free API -----

std::string clean_text(std::string_view utf8) { return encode_utf8(clean(decode_utf8(utf8, "prompt"))); }
std::string html_unescape(std::string_view utf8) { return encode_utf8(unescape(decode_utf8(utf8, "text"))); }
std::string unicode_lower(std::string_view utf8) { return encode_utf8(lower(decode_utf8(utf8, "text"))); }

std::vector<std::string> split_words(std::string_view cleaned_utf8) {
  std::vector<std::string> out;
  for (const auto& w : split(decode_utf8(cleaned_utf8, "text"))) out.push_back(encode_utf8(w));
  return out;
}

char32_t byte_to_unicode(uint8_t byte) { return byte_table().to_unicode[byte]; }
const char* unicode_version() { return U::kUnicodeVersion; }

}  // namespace bpc::text
