#include "fuzz_target.hpp"

namespace bpc::fuzz {
std::vector<Target>& registry() {
  static std::vector<Target> r;
  return r;
}
}  // namespace bpc::fuzz
