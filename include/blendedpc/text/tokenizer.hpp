#pragma once
// CLIP's byte-level BPE tokenizer (openai/CLIP clip/simple_tokenizer.py
// SimpleTokenizer, and clip/clip.py tokenize with truncate=True as Point-E
// calls it).
//
// Inputs:  a UTF-8 prompt (invalid UTF-8 is an InputError).
// Outputs: encode()   -> BPE ids without SOT/EOT, unbounded;
//          tokenize() -> [SOT] + ids + [EOT], cut to the context keeping EOT
//                        last, zero-padded (the row CLIP's encode_text reads).
//
// Text normalisation, in upstream order (clean_text):
//   1. html.unescape twice (the full HTML5 named-entity table of CPython's
//      html.entities.html5, 2231 names, including the legacy names without
//      ';' matched as the longest prefix; numeric &#NN; / &#xHH; with Python's
//      rules: the Windows-1252 remapping of 0x80-0x9F, U+FFFD for 0, for
//      surrogates and above U+10FFFF, nothing for the other invalid code
//      points);
//   2. str.strip() (Python's str.isspace(), which includes U+001C-U+001F);
//   3. every run of `regex` \s (the Unicode White_Space property, which does
//      NOT include U+001C-U+001F) -> one space; strip again;
//   4. str.lower(): full Unicode lowercase including U+0130 -> "i\u0307" and
//      the final-sigma rule (U+03A3 -> U+03C2 at the end of a word).
// Then the splitting regex (CLIP's pattern, case-insensitive)
//   <\|startoftext\|>|<\|endoftext\|>|'s|'t|'re|'ve|'m|'ll|'d|[\p{L}]+|[\p{N}]|[^\s\p{L}\p{N}]+
// is run by a hand-written scanner; the two special strings map straight to
// their ids.
//
// The Unicode tables (letters, numbers, case mapping) are generated from
// CPython's unicodedata by scripts/gen_unicode_tables.py (Unicode version in
// unicode_version()); the `regex` module upstream uses may carry a slightly
// different Unicode version, which only matters for code points assigned in
// between.
//
// What upstream's ftfy.fix_text (step 0, before html.unescape) would change
// and we do NOT: mojibake repair (e.g. "cafÃ©" -> "café"), curly quotes to
// straight ones (’ -> ', so "it’s" would split as it + 's), NFC normalisation
// of decomposed accents, full-width characters to ASCII, ligatures (ﬁ -> fi),
// removal of control characters and terminal escapes, HTML entities when the
// text has no '<' (harmless: unescaped anyway). Prompts that are plain
// precomposed Unicode (ASCII, accents, emoji, CJK, Cyrillic) are unaffected.
//
// IGNORECASE as the `regex` module applies it: literals follow simple case
// folding, so "'ſ" (U+017F long s) matches the 's alternative; the negated set
// [^\s\p{L}\p{N}] is tested on every case variant, so U+0345 (which folds to
// the letter U+03B9) matches no alternative and is dropped like whitespace.
//
// encode() is thread-safe; it caches the BPE of each word, as upstream does.
//
// See also: model/clip_text.hpp (consumes tokenize()).
#include <cstdint>
#include <filesystem>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace bpc::text {

// The number of merges CLIP uses from its merges file: the slice
// [1 : 49152 - 256 - 2 + 1] of the file's lines (line 0 is a header).
inline constexpr int kClipMergeCount = 49152 - 256 - 2;
inline constexpr int kClipContextLength = 77;

// Steps 1-4 above: the string the splitting regex sees (UTF-8).
std::string clean_text(std::string_view utf8);
// Python's html.unescape on UTF-8 text.
std::string html_unescape(std::string_view utf8);
// Python's str.lower() on UTF-8 text.
std::string unicode_lower(std::string_view utf8);
// regex.findall(CLIP's pattern, cleaned): the words, as UTF-8.
std::vector<std::string> split_words(std::string_view cleaned_utf8);
// CLIP's byte-to-unicode map (bytes_to_unicode): byte -> code point.
char32_t byte_to_unicode(uint8_t byte);
// The Unicode version of the generated tables.
const char* unicode_version();

class Tokenizer {
 public:
  // CLIP's bpe_simple_vocab_16e6.txt.gz: header line skipped, the first
  // kClipMergeCount merges used.
  static Tokenizer from_merges_gz(const std::filesystem::path& path);
  // One merge "A B" per line; a first line containing "#version" is the
  // merges file's header and is skipped; a final empty line is ignored. At
  // most max_merges lines are used (-1: all), so a small list gives a tiny
  // vocabulary of 512 + n + 2 entries.
  static Tokenizer from_merges_text(std::string_view text, int max_merges = -1,
                                    const std::string& subject = "bpe merges");
  // The merges CLIP uses, without the header, one per line ("A B\n"): what a
  // converter embeds in a weight file and from_merges_text() reads back.
  static std::string merges_text_from_gz(const std::filesystem::path& path);

  // Vocabulary: [256 byte chars] + [256 byte chars + "</w>"] + [merges
  // joined] + ["<|startoftext|>", "<|endoftext|>"].
  int vocab_size() const;
  int n_merges() const;
  int sot() const;  // 49406 for CLIP
  int eot() const;  // 49407 for CLIP
  // The vocabulary string of an id (byte-unicode alphabet, UTF-8).
  const std::string& token_string(int id) const;

  // SimpleTokenizer.encode: BPE ids without SOT/EOT.
  std::vector<int> encode(std::string_view utf8) const;
  // The BPE pieces of the same (byte-unicode alphabet, "</w>" at word ends).
  std::vector<std::string> pieces(std::string_view utf8) const;
  // [SOT] + encode + [EOT], cut to context_length with the last id forced to
  // EOT when longer (clip.tokenize truncate=True); not padded.
  std::vector<int32_t> ids(std::string_view utf8, int context_length = kClipContextLength) const;
  // ids() zero-padded to context_length: one row of clip.tokenize.
  std::vector<int32_t> tokenize(std::string_view utf8, int context_length = kClipContextLength) const;
  // The position CLIP's encode_text pools: argmax of the row (first on
  // ties), i.e. the first EOT since EOT is the largest id.
  static int eot_index(std::span<const int32_t> tokens);

  Tokenizer(Tokenizer&&) noexcept;
  Tokenizer& operator=(Tokenizer&&) noexcept;
  ~Tokenizer();

 private:
  struct Impl;
  explicit Tokenizer(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace bpc::text
