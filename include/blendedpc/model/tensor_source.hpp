#pragma once
// Where a model's weight views come from: a mapped safetensors file, or an
// arena of generated values (synth/random_weights.hpp). The loaders request
// every tensor by name and shape through this interface, so the random
// generators produce exactly the names and order the loaders expect (one list
// of names, in the loaders).
#include <deque>
#include <memory>
#include <string>
#include <vector>

#include "blendedpc/nn/transformer.hpp"
#include "blendedpc/weights/safetensors.hpp"

namespace bpc::model::detail {

class TensorSource {
 public:
  virtual ~TensorSource() = default;
  virtual bool has(const std::string& name) const = 0;
  // The float32 data of `name`, which must have exactly `shape`.
  virtual const float* get(const std::string& name, const weights::Shape& shape) = 0;

  nn::Linear linear(const std::string& prefix, int in, int out) {
    nn::Linear l;
    l.in = in;
    l.out = out;
    l.weight = get(prefix + ".weight", {out, in});
    l.bias = get(prefix + ".bias", {out});
    return l;
  }
  nn::LayerNorm layer_norm(const std::string& prefix, int dim) {
    nn::LayerNorm n;
    n.dim = dim;
    n.weight = get(prefix + ".weight", {dim});
    n.bias = get(prefix + ".bias", {dim});
    return n;
  }
};

class FileSource final : public TensorSource {
 public:
  explicit FileSource(std::shared_ptr<weights::SafeTensorsFile> f) : f_(std::move(f)) {}
  bool has(const std::string& name) const override { return f_->has(name); }
  const float* get(const std::string& name, const weights::Shape& shape) override {
    return f_->floats(name, shape).data;
  }
  const weights::SafeTensorsFile& file() const { return *f_; }

 private:
  std::shared_ptr<weights::SafeTensorsFile> f_;
};

}  // namespace bpc::model::detail
