// libFuzzer entry point of fuzz_<name>: calls the registered target BPC_FUZZ_NAME; an
// InputError (any bpc::Error) is the parser rejecting the input, not a finding.
#include <cstdio>
#include <cstdlib>

#include "fuzz_target.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const bpc::fuzz::TargetFn fn = [] {
    for (const auto& t : bpc::fuzz::registry())
      if (t.name == BPC_FUZZ_NAME) return t.fn;
    std::fprintf(stderr, "no fuzz target named %s\n", BPC_FUZZ_NAME);
    std::abort();
  }();
  try {
    fn(data, size);
  } catch (const bpc::Error&) {
  }
  return 0;
}
