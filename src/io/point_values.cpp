#include "blendedpc/io/point_values.hpp"

#include <cctype>
#include <cmath>
#include <cstdlib>

#include "blendedpc/core/error.hpp"
#include "blendedpc/core/fileutil.hpp"
#include "blendedpc/io/npy.hpp"

namespace bpc::io {

namespace {
constexpr double kMaxValue = 2147483647.0;

int64_t checked(double d, const std::filesystem::path& p, const std::string& where, const std::string& tok,
                const std::string& what) {
  if (!std::isfinite(d) || d != std::floor(d) || std::fabs(d) > kMaxValue)
    throw InputError(p.string(), where + ": '" + tok + "' is not an integer " + what);
  return int64_t(d);
}
}  // namespace

std::vector<int64_t> read_point_values(const std::filesystem::path& p, const std::string& what) {
  std::vector<int64_t> v;
  if (p.extension() == ".npy") {
    auto bytes = read_file_bytes(p);
    auto arr = parse_npy(bytes, p.string());
    v.reserve(arr.values.size());
    for (size_t i = 0; i < arr.values.size(); ++i)
      v.push_back(checked(arr.values[i], p, "element " + std::to_string(i), std::to_string(arr.values[i]), what));
  } else {
    const std::string text = read_file_text(p);
    size_t line = 1;
    for (size_t i = 0; i < text.size();) {
      while (i < text.size() && std::isspace((unsigned char)text[i])) {
        if (text[i] == '\n') ++line;
        ++i;
      }
      if (i >= text.size()) break;
      size_t j = i;
      while (j < text.size() && !std::isspace((unsigned char)text[j])) ++j;
      const std::string tok = text.substr(i, j - i);
      char* end = nullptr;
      double d = std::strtod(tok.c_str(), &end);
      if (end != tok.c_str() + tok.size())
        throw InputError(p.string(), "line " + std::to_string(line) + ": '" + tok + "' is not an integer " + what);
      v.push_back(checked(d, p, "line " + std::to_string(line), tok, what));
      i = j;
    }
  }
  if (v.empty()) throw InputError(p.string(), "no values: expected one " + what + " per point");
  return v;
}

}  // namespace bpc::io
