#pragma once
// JSON read from files, with a nesting limit. nlohmann's parser and its dump/copy/compare
// recurse once per level, so a document nested a few hundred thousand levels deep
// overflows the stack; every JSON the project reads from a file goes through here.
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>

namespace bpc {

// Deepest nesting of arrays/objects accepted; real files (configs, safetensors
// headers, results lines) use at most 3 or 4.
constexpr int kMaxJsonDepth = 64;

// Throws InputError(subject, what + ": nested deeper than 64 levels ...") when the text
// (scanned outside string literals) opens more than kMaxJsonDepth arrays/objects at once.
void check_json_depth(std::string_view text, const std::string& subject, const std::string& what);

// check_json_depth, then nlohmann::json::parse. A syntax error becomes
// InputError(subject, what + " is not valid JSON (<parser message>)").
nlohmann::json parse_json(std::string_view text, const std::string& subject, const std::string& what);
nlohmann::ordered_json parse_ordered_json(std::string_view text, const std::string& subject,
                                          const std::string& what);

// nlohmann's exception text without its "[json.exception.xxx.nnn] " prefix.
std::string json_error_text(const std::exception& e);

}  // namespace bpc
