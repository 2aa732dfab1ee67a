// Oracle: every case of $BLENDEDPC_FIXTURES/tokenizer/tokenizer_cases.json
// (openai/CLIP SimpleTokenizer + clip.tokenize(truncate=True), see the
// docs/fidelity.md) token-exact. Context length, special ids and vocabulary
// size come from fixture.json; the case list from the cases file.
#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>

#include "blendedpc/core/fileutil.hpp"
#include "blendedpc/text/tokenizer.hpp"
#include "testing/testing.hpp"

using bpc::text::Tokenizer;
using nlohmann::json;
namespace fs = std::filesystem;

namespace {

json read_json(const fs::path& p) {
  std::ifstream f(p);
  if (!f) throw std::runtime_error("cannot read " + p.string());
  return json::parse(f);
}

std::string from_hex(const std::string& hex) {
  std::string out;
  for (size_t i = 0; i + 1 < hex.size(); i += 2) out.push_back(char(std::stoi(hex.substr(i, 2), nullptr, 16)));
  return out;
}

// tokenizer_cases.json is a JSON list (one object per line); accept JSON
// lines too.
std::vector<json> read_cases(const fs::path& p) {
  std::string text = bpc::read_file_text(p);
  size_t first = text.find_first_not_of(" \t\r\n");
  if (first != std::string::npos && text[first] == '[') return json::parse(text).get<std::vector<json>>();
  std::vector<json> cases;
  size_t b = 0;
  while (b < text.size()) {
    size_t e = text.find('\n', b);
    if (e == std::string::npos) e = text.size();
    std::string line = text.substr(b, e - b);
    if (line.find_first_not_of(" \t\r") != std::string::npos) cases.push_back(json::parse(line));
    b = e + 1;
  }
  return cases;
}

template <class T>
std::string show(const std::vector<T>& v) {
  std::string s = "[";
  for (size_t i = 0; i < v.size(); ++i) s += (i ? ", " : "") + std::to_string(v[i]);
  return s + "]";
}

}  // namespace

TEST(TokenizerOracle, EveryFixtureCaseTokenExact) {
  const fs::path dir = bpc::testing::fixtures_dir() / "tokenizer";
  BPC_REQUIRE_DIR(dir);
  const json fx = read_json(dir / "fixture.json");
  const int context = fx.at("context_length").get<int>();
  const fs::path merges = dir / "bpe_simple_vocab_16e6.txt.gz";
  if (fx.contains("bpe_file_sha256")) {
    EXPECT_EQ(bpc::sha256_file(merges), fx["bpe_file_sha256"].get<std::string>()) << merges;
  }

  const Tokenizer tok = Tokenizer::from_merges_gz(merges);
  EXPECT_EQ(tok.sot(), fx.at("sot").get<int>());
  EXPECT_EQ(tok.eot(), fx.at("eot").get<int>());
  if (fx.contains("vocab_size")) {
    EXPECT_EQ(tok.vocab_size(), fx["vocab_size"].get<int>());
  }
  const int32_t pad = fx.value("pad", 0);

  const std::vector<json> cases = read_cases(dir / "tokenizer_cases.json");
  if (fx.contains("n_cases")) {
    EXPECT_EQ(int(cases.size()), fx["n_cases"].get<int>());
  }
  ASSERT_FALSE(cases.empty());

  int passed = 0;
  for (size_t i = 0; i < cases.size(); ++i) {
    const json& c = cases[i];
    const std::string text =
        c.contains("text_utf8_hex") ? from_hex(c["text_utf8_hex"].get<std::string>()) : c.at("text").get<std::string>();
    SCOPED_TRACE("case " + std::to_string(i) + ": " + c.at("text").dump());
    bool ok = true;

    if (c.contains("cleaned")) {
      std::string cleaned = bpc::text::clean_text(text);
      ok &= cleaned == c["cleaned"].get<std::string>();
      EXPECT_EQ(cleaned, c["cleaned"].get<std::string>());
    }
    const auto bpe = tok.encode(text);
    const auto bpe_ref = c.at("bpe_ids").get<std::vector<int>>();
    ok &= bpe == bpe_ref;
    EXPECT_EQ(bpe, bpe_ref) << show(bpe) << " vs " << show(bpe_ref);

    const auto ids = tok.ids(text, context);
    const auto ids_ref = c.at("ids").get<std::vector<int32_t>>();
    ok &= ids == ids_ref;
    EXPECT_EQ(ids, ids_ref);

    auto row = tok.tokenize(text, context);
    if (pad != 0)  // tokenize() pads with 0 as clip.tokenize does; honour another pad value
      for (size_t k = ids.size(); k < row.size(); ++k) row[k] = pad;
    const auto row_ref = c.at("tokens77").get<std::vector<int32_t>>();
    ok &= row == row_ref;
    EXPECT_EQ(row, row_ref);

    const int eot_ref = c.at("eot_index").get<int>();
    ok &= Tokenizer::eot_index(row) == eot_ref;
    EXPECT_EQ(Tokenizer::eot_index(row), eot_ref);

    if (c.contains("truncated")) {
      const bool truncated = bpe.size() + 2 > size_t(context);
      ok &= truncated == c["truncated"].get<bool>();
      EXPECT_EQ(truncated, c["truncated"].get<bool>());
    }
    if (c.contains("pieces")) {
      const auto pieces = tok.pieces(text);
      const auto pieces_ref = c["pieces"].get<std::vector<std::string>>();
      ok &= pieces == pieces_ref;
      EXPECT_EQ(pieces, pieces_ref);
    }
    passed += ok ? 1 : 0;
  }
  std::printf("[ oracle ] tokenizer: %d / %zu cases token-exact (context %d, sot %d, eot %d)\n", passed,
              cases.size(), context, tok.sot(), tok.eot());
  EXPECT_EQ(passed, int(cases.size()));
}
