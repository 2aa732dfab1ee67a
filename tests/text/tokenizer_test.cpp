// Unit tests of the CLIP BPE tokenizer: a tiny hand-made merges list with
// hand-computed ids, Python's html.unescape / str.lower() / str.strip()
// behaviour (expected values taken from CPython 3.11), the splitting regex,
// and test vectors checked against openai/CLIP on the real merges file (skipped when
// the shared fixtures are absent).
#include "blendedpc/text/tokenizer.hpp"

#include <algorithm>
#include <thread>

#include "blendedpc/core/error.hpp"
#include "testing/errors.hpp"
#include "testing/testing.hpp"

using bpc::text::Tokenizer;
namespace fs = std::filesystem;

namespace {

// Byte-char ids: printable bytes first, so for '!'..'~' id = byte - 0x21.
constexpr int id_of(char c) { return int(c) - 0x21; }
constexpr int id_end(char c) { return 256 + id_of(c); }

// 512 + 6 merges + 2 specials: ids 512.. are the merges in order.
const char* kTinyMerges =
    "h e\n"         // 512 he
    "l l\n"         // 513 ll
    "he ll\n"       // 514 hell
    "hell o</w>\n"  // 515 hello</w>
    "a b\n"         // 516 ab
    "b c\n";        // 517 bc

Tokenizer tiny() { return Tokenizer::from_merges_text(kTinyMerges); }

fs::path real_merges() { return bpc::testing::fixtures_dir() / "tokenizer" / "bpe_simple_vocab_16e6.txt.gz"; }

#define REQUIRE_REAL_MERGES()                                                   \
  do {                                                                          \
    if (!fs::is_regular_file(real_merges()))                                    \
      GTEST_SKIP() << "not present: " << real_merges().string();                \
  } while (0)

const Tokenizer& real() {
  static Tokenizer t = Tokenizer::from_merges_gz(real_merges());
  return t;
}

}  // namespace

TEST(Tokenizer, TinyVocabularyLayoutAndSpecialIds) {
  Tokenizer t = tiny();
  EXPECT_EQ(t.n_merges(), 6);
  EXPECT_EQ(t.vocab_size(), 512 + 6 + 2);
  EXPECT_EQ(t.sot(), 518);
  EXPECT_EQ(t.eot(), 519);
  EXPECT_EQ(t.token_string(0), "!");
  EXPECT_EQ(t.token_string(93), "~");
  EXPECT_EQ(t.token_string(94), "\u00a1");
  EXPECT_EQ(t.token_string(188), "\u0100");   // byte 0x00
  EXPECT_EQ(t.token_string(220), "\u0120");   // byte 0x20 (space) 'Ġ'
  EXPECT_EQ(t.token_string(id_end('a')), "a</w>");
  EXPECT_EQ(id_end('a'), 320);
  EXPECT_EQ(t.token_string(514), "hell");
  EXPECT_EQ(t.token_string(518), "<|startoftext|>");
  EXPECT_THROW(t.token_string(520), bpc::InputError);
}

TEST(Tokenizer, TinyMergesGiveHandComputedIds) {
  Tokenizer t = tiny();
  // h e l l o</w> -> he l l o</w> -> he ll o</w> -> hell o</w> -> hello</w>
  EXPECT_EQ(t.encode("hello"), (std::vector<int>{515}));
  EXPECT_EQ(t.pieces("hello"), (std::vector<std::string>{"hello</w>"}));
  // a b c</w> -> ab c</w>; 'b c' does not merge with the word-final c</w>
  EXPECT_EQ(t.encode("abc"), (std::vector<int>{516, id_end('c')}));
  EXPECT_EQ(t.encode("bc"), (std::vector<int>{id_of('b'), id_end('c')}));
  // every occurrence of the best pair, left to right, non-overlapping
  EXPECT_EQ(t.encode("llll"), (std::vector<int>{513, id_of('l'), id_end('l')}));
  EXPECT_EQ(t.pieces("llll"), (std::vector<std::string>{"ll", "l", "l</w>"}));
  // a one-character word is the char + </w>
  EXPECT_EQ(t.encode("HELLO! x"), (std::vector<int>{515, id_end('!'), id_end('x')}));
  // UTF-8 bytes through bytes_to_unicode: e9 = C3 A9 -> ids 127, 102+256
  EXPECT_EQ(t.encode("\u00e9"), (std::vector<int>{127, 256 + 102}));
}

TEST(Tokenizer, TokenizeFramesPadsAndFindsEot) {
  Tokenizer t = tiny();
  EXPECT_EQ(t.tokenize("hello", 5), (std::vector<int32_t>{518, 515, 519, 0, 0}));
  EXPECT_EQ(t.ids("hello", 5), (std::vector<int32_t>{518, 515, 519}));
  auto row = t.tokenize("hello");
  ASSERT_EQ(row.size(), 77u);
  EXPECT_EQ(Tokenizer::eot_index(row), 2);
}

TEST(Tokenizer, EmptyStringIsStartAndEndOnly) {
  Tokenizer t = tiny();
  EXPECT_TRUE(t.encode("").empty());
  EXPECT_TRUE(t.encode(" \t\n ").empty());
  auto row = t.tokenize("");
  ASSERT_EQ(row.size(), 77u);
  EXPECT_EQ(row[0], 518);
  EXPECT_EQ(row[1], 519);
  for (size_t i = 2; i < row.size(); ++i) EXPECT_EQ(row[i], 0);
  EXPECT_EQ(Tokenizer::eot_index(row), 1);
}

TEST(Tokenizer, TruncatesAtContextKeepingEndToken) {
  Tokenizer t = tiny();
  EXPECT_EQ(t.tokenize("hello hello hello hello", 4), (std::vector<int32_t>{518, 515, 515, 519}));
  std::string long_text;
  for (int i = 0; i < 100; ++i) long_text += "hello ";
  auto row = t.tokenize(long_text);
  ASSERT_EQ(row.size(), 77u);
  EXPECT_EQ(row[0], 518);
  for (size_t i = 1; i < 76; ++i) EXPECT_EQ(row[i], 515);
  EXPECT_EQ(row[76], 519);
  EXPECT_EQ(Tokenizer::eot_index(row), 76);
  // exactly full: no truncation, EOT already last
  auto full = t.tokenize("hello hello hello", 5);
  EXPECT_EQ(full, (std::vector<int32_t>{518, 515, 515, 515, 519}));
  EXPECT_THROW(t.tokenize("x", 1), bpc::InputError);
}

TEST(Tokenizer, SpecialStringsMapToTheirIdsAndEotIndexIsTheFirst) {
  Tokenizer t = tiny();
  EXPECT_EQ(t.encode("a <|endoftext|> b"), (std::vector<int>{id_end('a'), 519, id_end('b')}));
  EXPECT_EQ(t.encode("<|STARTOFTEXT|>"), (std::vector<int>{518}));  // lowercased first
  auto row = t.tokenize("a <|endoftext|> b");
  EXPECT_EQ(Tokenizer::eot_index(row), 2);
}

TEST(Tokenizer, MergesTextHeaderCapAndErrors) {
  Tokenizer h = Tokenizer::from_merges_text("\"bpe_simple_vocab_16e6.txt#version: 0.2\nh e\nl l\n");
  EXPECT_EQ(h.n_merges(), 2);
  EXPECT_EQ(h.token_string(512), "he");
  Tokenizer capped = Tokenizer::from_merges_text(kTinyMerges, 2);
  EXPECT_EQ(capped.n_merges(), 2);
  EXPECT_EQ(capped.vocab_size(), 516);
  EXPECT_EQ(capped.eot(), 515);
  EXPECT_EQ(capped.encode("hello"), (std::vector<int>{512, 513, id_end('o')}));
  Tokenizer none = Tokenizer::from_merges_text("");
  EXPECT_EQ(none.vocab_size(), 514);
  EXPECT_EQ(none.encode("ab"), (std::vector<int>{id_of('a'), id_end('b')}));
  {
    const std::string msg =
        bpc::testing::error_message([&] { Tokenizer::from_merges_text("h e\nl l x\n", -1, "merges.txt"); });
    EXPECT_NE(msg.find("merges.txt: line 2"), std::string::npos) << msg;
  }
  EXPECT_THROW(Tokenizer::from_merges_gz("/nonexistent/bpe.txt.gz"), bpc::InputError);
}

TEST(Tokenizer, RejectsInvalidUtf8) {
  Tokenizer t = tiny();
  EXPECT_THROW(t.encode("a\xff"), bpc::InputError);
  EXPECT_THROW(t.encode("\xc3"), bpc::InputError);
  EXPECT_THROW(t.encode("\xc0\xaf"), bpc::InputError);      // overlong '/'
  EXPECT_THROW(t.encode("\xed\xa0\x80"), bpc::InputError);  // surrogate
}

TEST(TextNormalisation, HtmlUnescapeFollowsPython) {
  using bpc::text::html_unescape;
  EXPECT_EQ(html_unescape("&amp;amp;"), "&amp;");
  EXPECT_EQ(html_unescape("&ampfoo"), "&foo");          // legacy name as longest prefix
  EXPECT_EQ(html_unescape("&notit;"), "\u00acit;");
  EXPECT_EQ(html_unescape("&eacutex"), "\u00e9x");
  EXPECT_EQ(html_unescape("&AMP;"), "&");
  EXPECT_EQ(html_unescape("&lt3"), "<3");
  EXPECT_EQ(html_unescape("&&amp;"), "&&");
  EXPECT_EQ(html_unescape("&unknown;"), "&unknown;");
  EXPECT_EQ(html_unescape("&amp\u00e9;"), "&\u00e9;");
  std::string long_name = "&" + std::string(40, 'a') + ";";
  EXPECT_EQ(html_unescape(long_name), long_name);
  EXPECT_EQ(html_unescape("&#65;&#x42&#X43;"), "ABC");
  EXPECT_EQ(html_unescape("&#128;"), "\u20ac");          // Windows-1252 remap
  EXPECT_EQ(html_unescape("&#x9d;"), "\u009d");
  EXPECT_EQ(html_unescape("&#13;"), "\r");
  EXPECT_EQ(html_unescape("&#0;"), "\ufffd");
  EXPECT_EQ(html_unescape("&#xD800;"), "\ufffd");
  EXPECT_EQ(html_unescape("&#99999999999;"), "\ufffd");
  EXPECT_EQ(html_unescape("a&#1;b"), "ab");              // invalid code point: dropped
  EXPECT_EQ(html_unescape("&#;&#x;"), "&#;&#x;");
  EXPECT_EQ(html_unescape("&#x1F4A1;"), "\U0001F4A1");
  EXPECT_EQ(html_unescape("&NotNestedGreaterGreater;"), "\u2aa2\u0338");  // two code points
}

TEST(TextNormalisation, LowerFollowsPythonIncludingFinalSigma) {
  using bpc::text::unicode_lower;
  EXPECT_EQ(unicode_lower("COPY Straße \u00c0\u00c9\u00ce"), "copy straße \u00e0\u00e9\u00ee");
  EXPECT_EQ(unicode_lower("\u041f\u0420\u0418\u0412\u0415\u0422"), "\u043f\u0440\u0438\u0432\u0435\u0442");
  EXPECT_EQ(unicode_lower("\u039f\u0394\u039f\u03a3"), "\u03bf\u03b4\u03bf\u03c2");  // ΟΔΟΣ -> οδος
  EXPECT_EQ(unicode_lower("\u03a3\u0391"), "\u03c3\u03b1");
  EXPECT_EQ(unicode_lower("\u03a3"), "\u03c3");
  EXPECT_EQ(unicode_lower("\u0391\u03a3."), "\u03b1\u03c2.");
  EXPECT_EQ(unicode_lower("\u0391\u03a3'\u0392"), "\u03b1\u03c3'\u03b2");  // ' is case-ignorable
  EXPECT_EQ(unicode_lower("\u0130"), "i\u0307");
  EXPECT_EQ(unicode_lower("\u01c5"), "\u01c6");
  EXPECT_EQ(unicode_lower("\u1c90"), "\u10d0");          // Georgian Mtavruli
  EXPECT_EQ(unicode_lower("\U00010400"), "\U00010428");  // Deseret
  EXPECT_EQ(unicode_lower("\u1e9e\u212a"), "\u00dfk");
  EXPECT_EQ(unicode_lower("\u0100\u0101\u0102"), "\u0101\u0101\u0103");  // stride-2 run
}

TEST(TextNormalisation, CleanStripsCollapsesAndLowercases) {
  using bpc::text::clean_text;
  EXPECT_EQ(clean_text("  A  Red\t\tMOTORCYCLE!!\n"), "a red motorcycle!!");
  EXPECT_EQ(clean_text("tom &amp;amp; jerry"), "tom & jerry");  // unescaped twice
  EXPECT_EQ(clean_text("\u3000a\u2003b\u00a0c\u0085"), "a b c");
  // str.strip() removes U+001C..U+001F at the ends; regex \s does not collapse them inside
  EXPECT_EQ(clean_text("\x1c a\x1c b \x1f"), "a\x1c b");
  EXPECT_EQ(clean_text("&nbsp;x&Tab;y"), "x y");  // entities that unescape to whitespace
}

TEST(TextNormalisation, SplitWordsFollowsClipPattern) {
  using bpc::text::split_words;
  using V = std::vector<std::string>;
  EXPECT_EQ(split_words("it's a corgi's 3d model, 123"),
            (V{"it", "'s", "a", "corgi", "'s", "3", "d", "model", ",", "1", "2", "3"}));
  EXPECT_EQ(split_words("i'll we're they'd i'm you've don't"),
            (V{"i", "'ll", "we", "'re", "they", "'d", "i", "'m", "you", "'ve", "don", "'t"}));
  EXPECT_EQ(split_words("''s 'x"), (V{"''", "s", "'", "x"}));
  EXPECT_EQ(split_words("a<|endoftext|>b!<|startoftext|>"), (V{"a", "<|endoftext|>", "b", "!<|", "startoftext", "|>"}));
  EXPECT_EQ(split_words("x\u00b2 \u00bd\u2167"), (V{"x", "\u00b2", "\u00bd", "\u2167"}));  // No, No, Nl: single numbers
  EXPECT_EQ(split_words("caf\u00e9-na\u00efve"), (V{"caf\u00e9", "-", "na\u00efve"}));
  EXPECT_EQ(split_words("e\u0301"), (V{"e", "\u0301"}));  // a combining mark is not \p{L}
  EXPECT_EQ(split_words("\u65e5\u672c\u8a9e"), (V{"\u65e5\u672c\u8a9e"}));
  EXPECT_EQ(split_words("\U0001F4A1\U0001FA91 x"), (V{"\U0001F4A1\U0001FA91", "x"}));
  EXPECT_EQ(split_words("a\x1c" "b"), (V{"a", "\x1c", "b"}));
  EXPECT_EQ(split_words("'\u017f"), (V{"'\u017f"}));  // long s matches 's case-insensitively
  // U+0345 folds to a letter, so the case-insensitive [^\s\p{L}\p{N}] skips it
  EXPECT_EQ(split_words("a\u0345b !\u0345!"), (V{"a", "b", "!", "!"}));
  EXPECT_TRUE(split_words("").empty());
}

TEST(TextNormalisation, ByteToUnicodeTable) {
  EXPECT_EQ(bpc::text::byte_to_unicode('!'), U'!');
  EXPECT_EQ(bpc::text::byte_to_unicode(0x00), char32_t(0x100));
  EXPECT_EQ(bpc::text::byte_to_unicode(0x20), char32_t(0x120));
  EXPECT_EQ(bpc::text::byte_to_unicode(0x7F), char32_t(0x121));
  EXPECT_EQ(bpc::text::byte_to_unicode(0xAD), char32_t(0x143));
  EXPECT_EQ(bpc::text::byte_to_unicode(0xAE), char32_t(0xAE));
}

// Test vectors checked against openai/CLIP simple_tokenizer.py.
TEST(Tokenizer, SpecTestVectorsOnRealMerges) {
  REQUIRE_REAL_MERGES();
  const Tokenizer& t = real();
  EXPECT_EQ(t.vocab_size(), 49408);
  EXPECT_EQ(t.n_merges(), 48894);
  EXPECT_EQ(t.sot(), 49406);
  EXPECT_EQ(t.eot(), 49407);
  EXPECT_EQ(t.token_string(512), "in");
  EXPECT_EQ(t.token_string(513), "th");
  EXPECT_EQ(t.token_string(514), "an");
  EXPECT_EQ(t.ids("a red motorcycle"), (std::vector<int32_t>{49406, 320, 736, 10297, 49407}));
  EXPECT_EQ(t.ids(""), (std::vector<int32_t>{49406, 49407}));
  EXPECT_EQ(t.ids("A  Red   MOTORCYCLE!!"), (std::vector<int32_t>{49406, 320, 736, 10297, 748, 49407}));
  EXPECT_EQ(t.ids("a corgi's 3d model, 123"),
            (std::vector<int32_t>{49406, 320, 31320, 568, 274, 323, 2863, 267, 272, 273, 274, 49407}));
  EXPECT_EQ(t.ids("a &amp; b"), (std::vector<int32_t>{49406, 320, 261, 321, 49407}));
}

TEST(Tokenizer, RealMergesTruncateLongPromptKeepingEot) {
  REQUIRE_REAL_MERGES();
  const Tokenizer& t = real();
  std::string text;
  for (int i = 0; i < 100; ++i) text += "legs ";
  auto row = t.tokenize(text);
  ASSERT_EQ(row.size(), 77u);
  EXPECT_EQ(row.front(), 49406);
  EXPECT_EQ(row.back(), 49407);
  EXPECT_EQ(Tokenizer::eot_index(row), 76);
  EXPECT_EQ(t.encode(text).size(), 100u);
}

TEST(Tokenizer, EmbeddedMergesTextRoundTrips) {
  REQUIRE_REAL_MERGES();
  std::string text = Tokenizer::merges_text_from_gz(real_merges());
  EXPECT_EQ(std::count(text.begin(), text.end(), '\n'), 48894);
  EXPECT_EQ(text.substr(0, 4), "i n\n");
  Tokenizer t = Tokenizer::from_merges_text(text);
  EXPECT_EQ(t.vocab_size(), 49408);
  const char* prompts[] = {"the target has thicker, more curved armrests", "caf\u00e9 \U0001FA91 \u041f\u0440\u0438\u0432\u0435\u0442"};
  for (const char* p : prompts) EXPECT_EQ(t.tokenize(p), real().tokenize(p)) << p;
}

TEST(Tokenizer, ConcurrentEncodeAgrees) {
  REQUIRE_REAL_MERGES();
  const Tokenizer& t = real();
  const std::string p = "a chair with thinner legs and a rounded base, 1234";
  auto ref = t.encode(p);
  std::vector<std::thread> threads;
  std::vector<int> ok(4, 0);
  for (int k = 0; k < 4; ++k)
    threads.emplace_back([&, k] {
      int good = 1;
      for (int r = 0; r < 200; ++r) good &= int(t.encode(p + " " + std::to_string(r % 7)).size() >= ref.size());
      good &= int(t.encode(p) == ref);
      ok[size_t(k)] = good;
    });
  for (auto& th : threads) th.join();
  for (int k = 0; k < 4; ++k) EXPECT_EQ(ok[size_t(k)], 1);
}
