// Fuzz targets of the text inputs: the ShapeTalk CSV reader (src/io/csv.cpp,
// src/eval/shapetalk.cpp) and the prompt tokenizer (src/text/tokenizer.cpp).
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <string>
#include <string_view>

#include "blendedpc/eval/shapetalk.hpp"
#include "blendedpc/io/csv.hpp"
#include "blendedpc/text/tokenizer.hpp"
#include "fuzz_target.hpp"

namespace {
std::string_view text_of(const uint8_t* data, size_t size) { return {reinterpret_cast<const char*>(data), size}; }
}  // namespace

BPC_FUZZ_TARGET(csv) {
  const auto t = bpc::io::parse_csv(std::string(text_of(data, size)), "fuzz.csv");
  for (const char* c : {"source_uid", "utterance"})
    if (t.has_column(c))
      for (size_t r = 0; r < t.rows.size(); ++r) (void)t.at(r, c);
}

// Rows of a ShapeTalk CSV (read from a scratch file, as eval does) and each row's part.
BPC_FUZZ_TARGET(shapetalk) {
  static const std::filesystem::path path = [] {
    const char* dir = std::getenv("TMPDIR");
    std::filesystem::path d = dir && *dir ? dir : (std::filesystem::exists("/dev/shm") ? "/dev/shm" : "/tmp");
    return d / ("bpc-fuzz-" + std::to_string(::getpid()) + ".csv");
  }();
  {
    std::FILE* f = std::fopen(path.c_str(), "wb");
    if (!f) return;
    if (size) std::fwrite(data, 1, size, f);
    std::fclose(f);
  }
  std::vector<bpc::eval::ShapeTalkRow> rows;
  try {
    rows = bpc::eval::read_shapetalk_csv(path);
  } catch (...) {
    std::error_code ec;
    std::filesystem::remove(path, ec);
    throw;
  }
  std::error_code ec;
  std::filesystem::remove(path, ec);
  for (const auto& row : rows) {
    try {
      (void)bpc::eval::csv_part(row);
    } catch (const bpc::Error&) {
    }
  }
}

// A prompt (any bytes: invalid UTF-8 included) through a small BPE vocabulary.
BPC_FUZZ_TARGET(tokenizer) {
  static const bpc::text::Tokenizer tok = bpc::text::Tokenizer::from_merges_text(
      "t h\nth e</w>\nc h\na i\nai r</w>\nch air</w>\nl e\nle g\nleg s</w>\na r\nar m\narm s</w>\n");
  const std::string_view prompt = text_of(data, size);
  (void)bpc::text::clean_text(prompt);
  const auto ids = tok.tokenize(prompt, 77);
  (void)bpc::text::Tokenizer::eot_index(ids);
  for (const auto id : tok.encode(prompt)) (void)tok.token_string(id);
}
