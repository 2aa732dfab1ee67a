#pragma once
// Helpers of the model tests: reading fixture tensors into vectors.
#include <fstream>
#include <nlohmann/json.hpp>
#include <regex>
#include <set>
#include <string>
#include <vector>

#include "blendedpc/weights/safetensors.hpp"

namespace bpc::model::test {

inline std::vector<float> floats(const weights::SafeTensorsFile& f, const std::string& name) {
  auto t = f.floats(name);
  return std::vector<float>(t.data, t.data + t.numel());
}

inline std::vector<int> ints(const weights::SafeTensorsFile& f, const std::string& name) {
  auto v = f.ints(name);
  return std::vector<int>(v.begin(), v.end());
}

// The k of every "case{k}.<probe>" tensor, ascending.
inline std::vector<int> case_indices(const weights::SafeTensorsFile& f, const std::string& probe = "x") {
  std::set<int> ks;
  const std::regex re("case([0-9]+)\\." + probe);
  std::smatch m;
  for (auto& n : f.names())
    if (std::regex_match(n, m, re)) ks.insert(std::stoi(m[1]));
  return {ks.begin(), ks.end()};
}

inline nlohmann::json read_json(const std::filesystem::path& p) {
  std::ifstream in(p);
  return nlohmann::json::parse(in);
}

}  // namespace bpc::model::test
