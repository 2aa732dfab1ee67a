#pragma once
// Helpers shared by the safetensors suites.
#include <filesystem>
#include <string>

#include "blendedpc/weights/safetensors.hpp"
#include "testing/errors.hpp"

namespace bpc::weights::test {

// The InputError message of opening `p`, or "" when it opens.
inline std::string open_error(const std::filesystem::path& p) {
  return bpc::testing::error_message([&] { SafeTensorsFile::open(p); });
}

}  // namespace bpc::weights::test
