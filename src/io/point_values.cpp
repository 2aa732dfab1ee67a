#include "blendedpc/io/point_values.hpp"

#include <cctype>
#include <cmath>
#include <cstdlib>

#include "blendedpc/core/error.hpp"
#include "blendedpc/core/fileutil.hpp"
#include "blendedpc/io/npy.hpp"

namespace bpc::io {

std::vector<int64_t> parse_point_ints(std::string_view text, const std::string& subject, const std::string& what,
                                      PointValueRange range) {
  std::vector<int64_t> v;
  size_t line = 1;
  std::string tok;
  for (size_t i = 0; i < text.size();) {
    while (i < text.size() && std::isspace(static_cast<unsigned char>(text[i]))) {
      if (text[i] == '\n') ++line;
      ++i;
    }
    if (i >= text.size()) break;
    size_t j = i;
    while (j < text.size() && !std::isspace(static_cast<unsigned char>(text[j]))) ++j;
    tok.assign(text.substr(i, j - i));
    const std::string shown = tok.size() > 40 ? tok.substr(0, 40) + "..." : tok;
    char* end = nullptr;
    const double d = std::strtod(tok.c_str(), &end);
    if (end != tok.c_str() + tok.size() || tok.find('\0') != std::string::npos || !std::isfinite(d) ||
        d != std::floor(d))
      throw InputError(subject, "line " + std::to_string(line) + ": '" + shown + "' is not an integer " + what);
    if (!(d >= double(range.min) && d <= double(range.max)) || std::fabs(d) >= 9.2e18)
      throw InputError(subject, "line " + std::to_string(line) + ": " + what + " '" + shown + "' is out of range (" +
                                    std::to_string(range.min) + " .. " + std::to_string(range.max) + ")");
    v.push_back(int64_t(d));
    i = j;
  }
  if (v.empty()) throw InputError(subject, "no values: expected one " + what + " per point");
  return v;
}

std::vector<int64_t> read_point_ints(const std::filesystem::path& path, const std::string& what,
                                     PointValueRange range) {
  if (path.extension() == ".npy") {
    // A numpy array of any numeric dtype: the same whole-number and range rule per element.
    const auto bytes = read_file_bytes(path);
    const NpyArray a = parse_npy(bytes, path.string());
    std::vector<int64_t> v;
    v.reserve(a.values.size());
    for (size_t i = 0; i < a.values.size(); ++i) {
      const double d = a.values[i];
      if (!std::isfinite(d) || d != std::floor(d) || !(d >= double(range.min) && d <= double(range.max)))
        throw InputError(path.string(), "element " + std::to_string(i) + ": " + std::to_string(d) + " is not an integer " +
                                            what + " in " + std::to_string(range.min) + " .. " + std::to_string(range.max));
      v.push_back(int64_t(d));
    }
    if (v.empty()) throw InputError(path.string(), "no values: expected one " + what + " per point");
    return v;
  }
  return parse_point_ints(read_file_text(path), path.string(), what, range);
}

std::vector<uint8_t> read_point_mask(const std::filesystem::path& path) {
  const std::vector<int64_t> v = read_point_ints(path, "0/1 mask value (1 = in the edited part)", {0, 1});
  return std::vector<uint8_t>(v.begin(), v.end());
}

}  // namespace bpc::io
