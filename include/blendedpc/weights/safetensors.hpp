#pragma once
// safetensors files: the weight-file convention of the project
// (docs/architecture.md "Weight files").
//
// Layout: u64 little-endian header length N, N bytes of JSON
//   {name: {"dtype", "shape", "data_offsets": [begin, end]}, "__metadata__": {str: str}},
// then the data section; offsets are relative to its first byte.
//
// SafeTensorsFile mmaps the file and validates everything before any tensor is
// read: header length against the file size, the JSON, each dtype, that
// shape x element size equals the byte span, that spans lie inside the data
// section and do not overlap. Errors name the file and the tensor.
#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <set>
#include <string>
#include <vector>

namespace bpc::weights {

enum class DType { F32, F16, BF16, F64, I64, I32, I16, I8, U8, BOOL };

const char* dtype_name(DType d);
size_t dtype_size(DType d);
// Parses "F32", "BF16", ...; throws InputError naming `subject` on an unknown one.
DType parse_dtype(const std::string& s, const std::string& subject);

using Shape = std::vector<int64_t>;
std::string shape_str(const Shape& s);
int64_t shape_numel(const Shape& s);

struct TensorInfo {
  std::string name;
  DType dtype;
  Shape shape;
  uint64_t begin = 0, end = 0;  // byte offsets in the data section
  const uint8_t* data = nullptr;
  int64_t numel() const { return shape_numel(shape); }
};

// A float32 view of a tensor: points into the mapping when the tensor is
// stored as aligned F32, else into a converted copy owned by the file object.
struct FloatTensor {
  const float* data = nullptr;
  Shape shape;
  int64_t numel() const { return shape_numel(shape); }
  int64_t dim(size_t i) const { return shape.at(i); }
};

class SafeTensorsFile {
 public:
  // Opens and validates; throws InputError naming the file on any problem.
  static std::shared_ptr<SafeTensorsFile> open(const std::filesystem::path& path);
  ~SafeTensorsFile();
  SafeTensorsFile(const SafeTensorsFile&) = delete;
  SafeTensorsFile& operator=(const SafeTensorsFile&) = delete;

  const std::filesystem::path& path() const { return path_; }
  uint64_t file_size() const { return size_; }

  // __metadata__ (string -> string); empty when absent.
  const std::map<std::string, std::string>& metadata() const { return metadata_; }
  // metadata "kind" ("" when absent).
  std::string kind() const;
  // metadata "config" parsed as JSON (an empty object when absent).
  const nlohmann::json& config() const { return config_; }
  // Typed config values: `fallback` when the key is absent; InputError naming the file and
  // the key when the value has another type (or, for ints, lies outside int's range).
  int config_int(const std::string& key, int fallback) const;
  std::string config_string(const std::string& key, const std::string& fallback) const;
  std::vector<std::string> config_strings(const std::string& key) const;  // empty when absent

  // Tensor names in data-offset order.
  const std::vector<std::string>& names() const { return order_; }
  bool has(const std::string& name) const { return tensors_.count(name) != 0; }
  const TensorInfo& info(const std::string& name) const;
  int64_t parameter_count() const;  // total elements over all tensors

  // Float view with an expected shape (empty = any). Accepts F32/F16/BF16/F64;
  // checks the shape; marks the name as used.
  FloatTensor floats(const std::string& name, const Shape& expected = {}) const;
  // Integer data (I64/I32/I16/I8/U8/BOOL) as int64.
  std::vector<int64_t> ints(const std::string& name, const Shape& expected = {}) const;
  // Float64 data (any float dtype) as double.
  std::vector<double> doubles(const std::string& name, const Shape& expected = {}) const;
  // Raw bytes of a tensor (any dtype).
  const uint8_t* bytes(const std::string& name, size_t* size) const;

  // Names never requested through floats/ints/doubles/bytes.
  std::vector<std::string> unused_names() const;
  // Throws InputError listing unexpected tensors (those not requested), except
  // names starting with one of `ignored_prefixes`.
  void require_all_used(const std::vector<std::string>& ignored_prefixes = {}) const;

 private:
  SafeTensorsFile() = default;
  void parse();
  [[noreturn]] void fail(const std::string& what) const;

  std::filesystem::path path_;
  const uint8_t* map_ = nullptr;
  uint64_t size_ = 0;
  uint64_t data_start_ = 0;
  std::map<std::string, TensorInfo> tensors_;
  std::vector<std::string> order_;
  std::map<std::string, std::string> metadata_;
  nlohmann::json config_ = nlohmann::json::object();
  mutable std::set<std::string> used_;
  mutable std::map<std::string, std::vector<float>> converted_;
};

// Writes safetensors in the fixtures' byte layout: tensors in insertion order,
// contiguous, header JSON padded with spaces to a multiple of 8. Atomic.
class SafeTensorsWriter {
 public:
  void add(const std::string& name, DType dtype, const Shape& shape, const void* data);
  void add_f32(const std::string& name, const Shape& shape, const float* data);
  void add_i64(const std::string& name, const Shape& shape, const int64_t* data);
  // float32 values stored as F32, F16 or BF16 (rounded to nearest even).
  void add_floats(const std::string& name, const Shape& shape, const float* data, DType stored);
  void set_metadata(const std::string& key, const std::string& value);
  // Sets format=blendedpc, kind and config (serialised JSON).
  void set_model(const std::string& kind, const nlohmann::json& config);
  void write(const std::filesystem::path& path) const;
  std::vector<uint8_t> serialize() const;

 private:
  struct Entry {
    std::string name;
    DType dtype;
    Shape shape;
    std::vector<uint8_t> bytes;
  };
  std::vector<Entry> entries_;
  std::map<std::string, std::string> metadata_;
};

// Half-precision conversions.
float f16_to_f32(uint16_t h);
float bf16_to_f32(uint16_t b);
uint16_t f32_to_f16(float f);
uint16_t f32_to_bf16(float f);

}  // namespace bpc::weights
