#include "blendedpc/core/json.hpp"

#include "blendedpc/core/error.hpp"

namespace bpc {

void check_json_depth(std::string_view text, const std::string& subject, const std::string& what) {
  int depth = 0;
  bool in_string = false, escaped = false;
  for (const char c : text) {
    if (in_string) {
      if (escaped) escaped = false;
      else if (c == '\\') escaped = true;
      else if (c == '"') in_string = false;
      continue;
    }
    if (c == '"') {
      in_string = true;
    } else if (c == '[' || c == '{') {
      if (++depth > kMaxJsonDepth)
        throw InputError(subject, what + ": JSON nested deeper than " + std::to_string(kMaxJsonDepth) +
                                      " levels (expected a flat document)");
    } else if (c == ']' || c == '}') {
      if (depth > 0) --depth;  // an unbalanced close is the parser's to report
    }
  }
}

std::string json_error_text(const std::exception& e) {
  std::string s = e.what();
  if (s.rfind("[json.exception.", 0) == 0)
    if (const size_t b = s.find("] "); b != std::string::npos) s = s.substr(b + 2);
  return s;
}

namespace {
template <typename J>
J parse_checked(std::string_view text, const std::string& subject, const std::string& what) {
  check_json_depth(text, subject, what);
  try {
    return J::parse(text.begin(), text.end());
  } catch (const nlohmann::json::exception& e) {
    throw InputError(subject, what + " is not valid JSON (" + json_error_text(e) + ")");
  }
}
}  // namespace

nlohmann::json parse_json(std::string_view text, const std::string& subject, const std::string& what) {
  return parse_checked<nlohmann::json>(text, subject, what);
}

nlohmann::ordered_json parse_ordered_json(std::string_view text, const std::string& subject,
                                          const std::string& what) {
  return parse_checked<nlohmann::ordered_json>(text, subject, what);
}

}  // namespace bpc
