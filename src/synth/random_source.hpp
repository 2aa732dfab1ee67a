#pragma once
// A model::detail::TensorSource that generates each requested tensor
// deterministically (synth/random_weights.hpp conventions) and keeps it.
#include <cstdint>
#include <deque>
#include <string>
#include <vector>

#include "blendedpc/model/tensor_source.hpp"

namespace bpc::synth {

class RandomSource final : public model::detail::TensorSource {
 public:
  struct Entry {
    std::string name;
    weights::Shape shape;
    std::vector<float> data;
  };
  // has() is false for names starting with one of `absent_prefixes` (the
  // optional tensors not to generate), true otherwise.
  explicit RandomSource(uint64_t seed, std::vector<std::string> absent_prefixes = {})
      : seed_(seed), absent_(std::move(absent_prefixes)) {}
  bool has(const std::string& name) const override;
  const float* get(const std::string& name, const weights::Shape& shape) override;
  const std::deque<Entry>& entries() const { return entries_; }

 private:
  uint64_t seed_;
  std::vector<std::string> absent_;
  std::deque<Entry> entries_;  // deque: pointers stay valid as it grows
};

}  // namespace bpc::synth
