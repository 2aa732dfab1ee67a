#pragma once
// The message of the error a call throws, for tests that check what an error names.
#include <string>

#include "blendedpc/core/error.hpp"

namespace bpc::testing {

// What `fn()` throws as E (InputError by default), or "" when it throws nothing.
template <class E = InputError, class Fn>
std::string error_message(Fn fn) {
  try {
    fn();
  } catch (const E& e) {
    return e.what();
  }
  return "";
}

}  // namespace bpc::testing
