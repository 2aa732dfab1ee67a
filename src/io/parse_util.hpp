#pragma once
// Private helpers of the io readers: bounds-checked byte access, number parsing,
// tokenising. Every failure is an InputError naming the subject (file) and the field.
#include <bit>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <span>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

#include "blendedpc/core/error.hpp"

namespace bpc::io::detail {

inline bool host_is_little() { return std::endian::native == std::endian::little; }

// Reads a scalar of sizeof(T) bytes at p, swapping when the file's byte order differs.
template <typename T>
T load_scalar(const uint8_t* p, bool little_endian) {
  uint8_t b[sizeof(T)];
  std::memcpy(b, p, sizeof(T));
  if (little_endian != host_is_little())
    for (size_t i = 0; i < sizeof(T) / 2; ++i) std::swap(b[i], b[sizeof(T) - 1 - i]);
  T v;
  std::memcpy(&v, b, sizeof(T));
  return v;
}

inline uint16_t le16(const uint8_t* p) { return load_scalar<uint16_t>(p, true); }
inline uint32_t le32(const uint8_t* p) { return load_scalar<uint32_t>(p, true); }
inline uint64_t le64(const uint8_t* p) { return load_scalar<uint64_t>(p, true); }

inline void put_le16(std::vector<uint8_t>& out, uint16_t v) {
  for (int i = 0; i < 2; ++i) out.push_back(uint8_t(v >> (8 * i)));
}
inline void put_le32(std::vector<uint8_t>& out, uint32_t v) {
  for (int i = 0; i < 4; ++i) out.push_back(uint8_t(v >> (8 * i)));
}

inline std::string_view trim(std::string_view s) {
  size_t b = 0, e = s.size();
  while (b < e && (s[b] == ' ' || s[b] == '\t' || s[b] == '\r' || s[b] == '\n')) ++b;
  while (e > b && (s[e - 1] == ' ' || s[e - 1] == '\t' || s[e - 1] == '\r' || s[e - 1] == '\n')) --e;
  return s.substr(b, e - b);
}

// Splits on spaces/tabs (and stray \r).
inline std::vector<std::string_view> split_ws(std::string_view s) {
  std::vector<std::string_view> out;
  size_t i = 0;
  while (i < s.size()) {
    while (i < s.size() && (s[i] == ' ' || s[i] == '\t' || s[i] == '\r')) ++i;
    size_t j = i;
    while (j < s.size() && !(s[j] == ' ' || s[j] == '\t' || s[j] == '\r')) ++j;
    if (j > i) out.push_back(s.substr(i, j - i));
    i = j;
  }
  return out;
}

// `what` names the field in an error message: a string, or a callable returning one (so
// the hot loops build the text only when something is wrong).
template <typename What>
std::string describe(const What& what) {
  if constexpr (std::is_invocable_v<const What&>) return what();
  else return std::string(what);
}

// Parses a whole token as a double (accepts nan/inf spellings, which validate() rejects
// later with a clearer message). `what` names the field for the error.
template <typename What>
double parse_double(std::string_view tok, const std::string& subject, const What& what) {
  double v = 0;
  const char* b = tok.data();
  const char* e = b + tok.size();
  if (b != e && *b == '+') ++b;  // from_chars rejects a leading '+'
  auto [ptr, ec] = std::from_chars(b, e, v);
  if (ec == std::errc::result_out_of_range) return std::signbit(v) ? -HUGE_VAL : HUGE_VAL;
  if (ec != std::errc() || ptr != e || b == e)
throw InputError(subject, describe(what) + ": expected a number, got '" + std::string(tok.substr(0, 40)) + "'");
  return v;
}

template <typename What>
int64_t parse_int(std::string_view tok, const std::string& subject, const What& what) {
  int64_t v = 0;
  const char* b = tok.data();
  const char* e = b + tok.size();
  if (b != e && *b == '+') ++b;
  auto [ptr, ec] = std::from_chars(b, e, v);
  if (ec != std::errc() || ptr != e || b == e)
throw InputError(subject, describe(what) + ": expected an integer, got '" + std::string(tok.substr(0, 40)) + "'");
  return v;
}

// A label value read as a number: must be an integer representable as int32.
template <typename What>
int32_t to_label(double v, const std::string& subject, const What& what) {
  if (!(v >= -2147483648.0 && v <= 2147483647.0) || v != std::floor(v))
throw InputError(subject, describe(what) + ": expected an integer label, got " + std::to_string(v));
  return int32_t(v);
}

// Line iterator over a text buffer (\n, \r\n or \r line ends).
class LineReader {
 public:
  explicit LineReader(std::string_view text) : text_(text) {}
  bool next(std::string_view* line) {
    if (pos_ >= text_.size()) return false;
    size_t e = pos_;
    while (e < text_.size() && text_[e] != '\n' && text_[e] != '\r') ++e;
    *line = text_.substr(pos_, e - pos_);
    if (e < text_.size()) {
      if (text_[e] == '\r' && e + 1 < text_.size() && text_[e + 1] == '\n') ++e;
      ++e;
    }
    pos_ = e;
    ++line_no_;
    return true;
  }
  size_t line_no() const { return line_no_; }
  size_t pos() const { return pos_; }

 private:
  std::string_view text_;
  size_t pos_ = 0;
  size_t line_no_ = 0;
};

inline std::string_view as_text(std::span<const uint8_t> bytes) {
  return {reinterpret_cast<const char*>(bytes.data()), bytes.size()};
}

}  // namespace bpc::io::detail
