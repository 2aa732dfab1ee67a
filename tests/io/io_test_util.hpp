#pragma once
// Helpers shared by the io tests: write bytes to a scratch file, catch the InputError a
// bad file must raise.
#include <gtest/gtest.h>

#include <fstream>
#include <functional>
#include <string>
#include <vector>

#include "blendedpc/core/error.hpp"
#include "testing/errors.hpp"

namespace bpc::io::test {

inline void write_bytes(const std::filesystem::path& p, const std::string& bytes) {
  std::ofstream f(p, std::ios::binary);
  f.write(bytes.data(), std::streamsize(bytes.size()));
}
inline void write_bytes(const std::filesystem::path& p, const std::vector<uint8_t>& bytes) {
  std::ofstream f(p, std::ios::binary);
  f.write(reinterpret_cast<const char*>(bytes.data()), std::streamsize(bytes.size()));
}
inline std::vector<uint8_t> file_bytes(const std::filesystem::path& p) {
  std::ifstream f(p, std::ios::binary);
  return std::vector<uint8_t>(std::istreambuf_iterator<char>(f), {});
}

template <typename T>
void append_le(std::string& s, T v) {
  char b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));
  s.append(b, sizeof(T));
}
template <typename T>
void append_be(std::string& s, T v) {
  char b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));
  for (size_t i = sizeof(T); i-- > 0;) s.push_back(b[i]);
}

// The message of the bpc::InputError that f raises ("" and a test failure if none).
inline std::string input_error(const std::function<void()>& f) {
  std::string msg = bpc::testing::error_message(f);
  if (msg.empty()) ADD_FAILURE() << "expected a bpc::InputError";
  return msg;
}

}  // namespace bpc::io::test
