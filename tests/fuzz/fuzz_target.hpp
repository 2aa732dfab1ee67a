#pragma once
// One fuzz target per parser of untrusted bytes. The targets register themselves by name
// (BPC_FUZZ_TARGET) and are used two ways:
//   BLENDEDPC_FUZZ=ON (clang, -fsanitize=fuzzer): one libFuzzer binary per target,
//     fuzz_<name>, whose entry point (fuzz_main.cpp) calls the target of that name;
//   the normal build: tests/fuzz/replay_test.cpp replays every file of
//     tests/fuzz/corpus/<name>/ and tests/fuzz/regressions/<name>/ through each target.
// A target throws nothing but bpc::Error (the parsers' way of rejecting input): any other
// exception, a crash, a sanitizer report, a hang or a memory blow-up is a finding.
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "blendedpc/core/error.hpp"

namespace bpc::fuzz {

using TargetFn = void (*)(const uint8_t* data, size_t size);
struct Target {
  std::string name;
  TargetFn fn;
};
std::vector<Target>& registry();
inline bool register_target(const char* name, TargetFn fn) {
  registry().push_back({name, fn});
  return true;
}

}  // namespace bpc::fuzz

#define BPC_FUZZ_TARGET(name)                                                                       \
  static void bpc_fuzz_##name(const uint8_t* data, size_t size);                                    \
  [[maybe_unused]] static const bool bpc_fuzz_registered_##name =                                   \
      ::bpc::fuzz::register_target(#name, bpc_fuzz_##name);                                         \
  static void bpc_fuzz_##name(const uint8_t* data, size_t size)
