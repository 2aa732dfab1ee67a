#pragma once
// Private to the tokenizer: Unicode and HTML tables generated from CPython by
// scripts/gen_unicode_tables.py into unicode_tables.cpp, and lookups over them.
#include <cstddef>
#include <cstdint>

namespace bpc::text::unicode {

struct CodeRange {
  char32_t lo, hi;  // inclusive
};
// Code points lo, lo+stride, ..., <= hi lower to cp + delta.
struct LowerRun {
  char32_t lo, hi;
  int32_t delta;
  int32_t stride;
};
struct LowerSpecial {
  char32_t cp;
  char32_t lower[3];
  int n;
};
struct HtmlEntity {
  const char* name;   // without the leading '&', with ';' where the table has it
  const char* value;  // UTF-8
};
struct CharrefFix {
  char32_t num, replacement;
};

extern const char* const kUnicodeVersion;
extern const CodeRange kLetterRanges[];
extern const size_t kLetterRanges_size;
extern const CodeRange kNumberRanges[];
extern const size_t kNumberRanges_size;
extern const CodeRange kPythonSpaceRanges[];
extern const size_t kPythonSpaceRanges_size;
extern const CodeRange kCasedRanges[];
extern const size_t kCasedRanges_size;
extern const CodeRange kCaseIgnorableRanges[];
extern const size_t kCaseIgnorableRanges_size;
extern const LowerRun kLowerRuns[];
extern const size_t kLowerRuns_size;
extern const LowerSpecial kLowerSpecials[];
extern const size_t kLowerSpecials_size;
extern const HtmlEntity kHtmlEntities[];
extern const size_t kHtmlEntities_size;
extern const CharrefFix kInvalidCharrefs[];
extern const size_t kInvalidCharrefs_size;
extern const char32_t kInvalidCodepoints[];
extern const size_t kInvalidCodepoints_size;

}  // namespace bpc::text::unicode
