#pragma once
// Small string helpers.
#include <cctype>
#include <string>

namespace bpc {

// ASCII lower case: std::tolower on each byte (the "C" locale's letters; other bytes,
// UTF-8 ones included, unchanged).
inline std::string to_lower(std::string s) {
  for (auto& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

}  // namespace bpc
