#include "blendedpc/weights/safetensors.hpp"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cstring>
#include <sstream>

#include "blendedpc/core/error.hpp"
#include "blendedpc/core/fileutil.hpp"
#include "blendedpc/core/json.hpp"

namespace bpc::weights {

namespace {
constexpr uint64_t kMaxHeader = 100ull << 20;  // 100 MiB: far beyond any real header
}

const char* dtype_name(DType d) {
  switch (d) {
    case DType::F32: return "F32";
    case DType::F16: return "F16";
    case DType::BF16: return "BF16";
    case DType::F64: return "F64";
    case DType::I64: return "I64";
    case DType::I32: return "I32";
    case DType::I16: return "I16";
    case DType::I8: return "I8";
    case DType::U8: return "U8";
    case DType::BOOL: return "BOOL";
  }
  return "?";
}

size_t dtype_size(DType d) {
  switch (d) {
    case DType::F64: case DType::I64: return 8;
    case DType::F32: case DType::I32: return 4;
    case DType::F16: case DType::BF16: case DType::I16: return 2;
    case DType::I8: case DType::U8: case DType::BOOL: return 1;
  }
  return 0;
}

DType parse_dtype(const std::string& s, const std::string& subject) {
  static const std::pair<const char*, DType> table[] = {
      {"F32", DType::F32}, {"F16", DType::F16}, {"BF16", DType::BF16}, {"F64", DType::F64},
      {"I64", DType::I64}, {"I32", DType::I32}, {"I16", DType::I16},   {"I8", DType::I8},
      {"U8", DType::U8},   {"BOOL", DType::BOOL}};
  for (auto& [n, d] : table)
    if (s == n) return d;
  throw InputError(subject, "unknown dtype '" + s +
                                "' (expected one of F32, F16, BF16, F64, I64, I32, I16, I8, U8, BOOL)");
}

std::string shape_str(const Shape& s) {
  std::string r = "[";
  for (size_t i = 0; i < s.size(); ++i) r += (i ? "," : "") + std::to_string(s[i]);
  return r + "]";
}

int64_t shape_numel(const Shape& s) {
  int64_t n = 1;
  for (auto d : s) n *= d;
  return n;
}

float f16_to_f32(uint16_t h) {
  uint32_t sign = uint32_t(h & 0x8000) << 16;
  uint32_t exp = (h >> 10) & 0x1f;
  uint32_t man = h & 0x3ff;
  uint32_t bits;
  if (exp == 0) {
    if (man == 0) {
      bits = sign;
    } else {  // subnormal
      int e = -1;
      do { ++e; man <<= 1; } while (!(man & 0x400));
      bits = sign | uint32_t(127 - 15 - e) << 23 | (man & 0x3ff) << 13;
    }
  } else if (exp == 31) {
    bits = sign | 0x7f800000u | man << 13;
  } else {
    bits = sign | (exp + 127 - 15) << 23 | man << 13;
  }
  float f;
  std::memcpy(&f, &bits, 4);
  return f;
}

float bf16_to_f32(uint16_t b) {
  uint32_t bits = uint32_t(b) << 16;
  float f;
  std::memcpy(&f, &bits, 4);
  return f;
}

uint16_t f32_to_bf16(float f) {
  uint32_t x;
  std::memcpy(&x, &f, 4);
  if ((x & 0x7fffffff) > 0x7f800000) return uint16_t((x >> 16) | 0x40);  // NaN
  uint32_t rounding = 0x7fff + ((x >> 16) & 1);  // round to nearest even
  return uint16_t((x + rounding) >> 16);
}

uint16_t f32_to_f16(float f) {
  uint32_t x;
  std::memcpy(&x, &f, 4);
  uint32_t sign = (x >> 16) & 0x8000;
  int32_t exp = int32_t((x >> 23) & 0xff);
  uint32_t man = x & 0x7fffff;
  if (exp == 255) return uint16_t(sign | 0x7c00 | (man ? 0x200 : 0));
  int32_t e = exp - 127 + 15;
  if (e >= 31) return uint16_t(sign | 0x7c00);
  if (e <= 0) {
    if (e < -10) return uint16_t(sign);
    man |= 0x800000;
    int shift = 14 - e;
    uint32_t half = man >> shift;
    uint32_t rem = man & ((1u << shift) - 1);
    uint32_t mid = 1u << (shift - 1);
    if (rem > mid || (rem == mid && (half & 1))) ++half;
    return uint16_t(sign | half);
  }
  uint32_t half = sign | uint32_t(e) << 10 | (man >> 13);
  uint32_t rem = man & 0x1fff;
  if (rem > 0x1000 || (rem == 0x1000 && (half & 1))) ++half;
  return uint16_t(half);
}

// ---------------------------------------------------------------- reading

SafeTensorsFile::~SafeTensorsFile() {
  if (map_) ::munmap(const_cast<uint8_t*>(map_), size_);
}

void SafeTensorsFile::fail(const std::string& what) const { throw InputError(path_.string(), what); }

std::shared_ptr<SafeTensorsFile> SafeTensorsFile::open(const std::filesystem::path& path) {
  std::shared_ptr<SafeTensorsFile> f(new SafeTensorsFile());
  f->path_ = path;
  require_regular_file(path);  // a FIFO would block open(), a directory has no data
  int fd = ::open(path.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) throw InputError(path.string(), std::string("cannot open: ") + std::strerror(errno));
  struct stat st;
  if (::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
    ::close(fd);
    throw InputError(path.string(), "not a regular file");
  }
  f->size_ = uint64_t(st.st_size);
  if (f->size_ < 8) {
    ::close(fd);
    throw InputError(path.string(), "not a safetensors file: shorter than the 8-byte header length");
  }
  void* m = ::mmap(nullptr, f->size_, PROT_READ, MAP_PRIVATE, fd, 0);
  ::close(fd);
  if (m == MAP_FAILED) throw InputError(path.string(), "mmap failed");
  f->map_ = static_cast<const uint8_t*>(m);
  f->parse();
  return f;
}

void SafeTensorsFile::parse() {
  uint64_t n = 0;
  for (int i = 0; i < 8; ++i) n |= uint64_t(map_[i]) << (8 * i);
  if (n > kMaxHeader)
    fail("not a safetensors file: header length " + std::to_string(n) + " exceeds the sane bound");
  if (n > size_ - 8)
    fail("truncated or corrupt: header length " + std::to_string(n) + " is longer than the file (" +
         std::to_string(size_) + " bytes)");
  if (n < 2) fail("not a safetensors file: header of " + std::to_string(n) + " bytes");
  data_start_ = 8 + n;
  const char* hb = reinterpret_cast<const char*>(map_ + 8);
  const nlohmann::json h = parse_json(std::string_view(hb, n), path_.string(), "not a safetensors file: header");
  if (!h.is_object()) fail("not a safetensors file: header JSON is not an object");
  uint64_t data_size = size_ - data_start_;
  std::vector<std::pair<uint64_t, uint64_t>> spans;
  for (auto it = h.begin(); it != h.end(); ++it) {
    const std::string& name = it.key();
    if (name == "__metadata__") {
      if (!it->is_object()) fail("__metadata__ must be an object of strings");
      for (auto m = it->begin(); m != it->end(); ++m) {
        if (!m->is_string()) fail("__metadata__." + m.key() + " must be a string");
        metadata_[m.key()] = m->get<std::string>();
      }
      continue;
    }
    const auto& t = *it;
    std::string subj = "tensor '" + name + "'";
    if (!t.is_object() || !t.contains("dtype") || !t.contains("shape") || !t.contains("data_offsets"))
      fail(subj + ": expected an object with dtype, shape and data_offsets");
    if (!t["dtype"].is_string()) fail(subj + ": dtype must be a string");
    TensorInfo info;
    info.name = name;
    try {
      info.dtype = parse_dtype(t["dtype"].get<std::string>(), subj);
    } catch (const InputError& e) {
      fail(e.what());
    }
    if (!t["shape"].is_array()) fail(subj + ": shape must be an array");
    for (auto& d : t["shape"]) {
      if (!d.is_number_integer() || d.get<int64_t>() < 0)
        fail(subj + ": shape entries must be non-negative integers");
      info.shape.push_back(d.get<int64_t>());
    }
    const auto& off = t["data_offsets"];
    if (!off.is_array() || off.size() != 2 || !off[0].is_number_unsigned() ||
        !off[1].is_number_unsigned())
      fail(subj + ": data_offsets must be two non-negative integers");
    info.begin = off[0].get<uint64_t>();
    info.end = off[1].get<uint64_t>();
    if (info.end < info.begin) fail(subj + ": data_offsets end before begin");
    if (info.end > data_size)
      fail(subj + ": data span [" + std::to_string(info.begin) + ", " + std::to_string(info.end) +
           ") lies outside the data section (" + std::to_string(data_size) + " bytes): truncated file?");
    // numel with overflow guard
    __int128 numel = 1;
    for (auto d : info.shape) {
      numel *= d;
      if (numel > (__int128(1) << 62)) fail(subj + ": shape too large");
    }
    // In 128 bits: numel (<= 2^62) x element size (<= 8) cannot wrap there.
    const unsigned __int128 want = (unsigned __int128)numel * dtype_size(info.dtype);
    if (want != info.end - info.begin)
      fail(subj + ": shape " + shape_str(info.shape) + " of " + dtype_name(info.dtype) + " needs " +
           (want > ~uint64_t(0) ? std::string("more than 2^64") : std::to_string(uint64_t(want))) +
           " bytes but its span has " + std::to_string(info.end - info.begin));
    info.data = map_ + data_start_ + info.begin;
    spans.emplace_back(info.begin, info.end);
    tensors_.emplace(name, std::move(info));
  }
  // Spans must not overlap (zero-length spans are harmless).
  std::vector<std::pair<uint64_t, std::string>> by_off;
  for (auto& [k, v] : tensors_) by_off.emplace_back(v.begin, k);
  std::sort(by_off.begin(), by_off.end());
  uint64_t prev_end = 0;
  std::string prev_name;
  for (auto& [b, k] : by_off) {
    const auto& ti = tensors_.at(k);
    if (ti.end == ti.begin) continue;
    if (ti.begin < prev_end)
      fail("tensor '" + k + "' overlaps tensor '" + prev_name + "' in the data section");
    prev_end = ti.end;
    prev_name = k;
  }
  for (auto& [b, k] : by_off) order_.push_back(k);
  auto c = metadata_.find("config");
  if (c != metadata_.end()) {
    config_ = parse_json(c->second, path_.string(), "__metadata__.config");
    if (!config_.is_object())
      fail("__metadata__.config must be a JSON object, got " + std::string(config_.type_name()));
  }
}

std::string SafeTensorsFile::kind() const {
  auto it = metadata_.find("kind");
  return it == metadata_.end() ? std::string() : it->second;
}

int SafeTensorsFile::config_int(const std::string& key, int fallback) const {
  if (!config_.contains(key)) return fallback;
  const auto& v = config_[key];
  if (!v.is_number_integer() || v.get<int64_t>() < INT32_MIN || v.get<int64_t>() > INT32_MAX ||
      (v.is_number_unsigned() && v.get<uint64_t>() > uint64_t(INT32_MAX)))
    fail("config \"" + key + "\" = " + v.dump().substr(0, 60) + ", expected an integer");
  return int(v.get<int64_t>());
}

std::string SafeTensorsFile::config_string(const std::string& key, const std::string& fallback) const {
  if (!config_.contains(key)) return fallback;
  const auto& v = config_[key];
  if (!v.is_string()) fail("config \"" + key + "\" = " + v.dump().substr(0, 60) + ", expected a string");
  return v.get<std::string>();
}

std::vector<std::string> SafeTensorsFile::config_strings(const std::string& key) const {
  std::vector<std::string> r;
  if (!config_.contains(key)) return r;
  const auto& v = config_[key];
  if (!v.is_array()) fail("config \"" + key + "\" = " + v.dump().substr(0, 60) + ", expected an array of strings");
  for (const auto& e : v) {
    if (!e.is_string()) fail("config \"" + key + "\": entry " + e.dump().substr(0, 60) + ", expected a string");
    r.push_back(e.get<std::string>());
  }
  return r;
}

const TensorInfo& SafeTensorsFile::info(const std::string& name) const {
  auto it = tensors_.find(name);
  if (it == tensors_.end()) fail("missing tensor '" + name + "'");
  return it->second;
}

int64_t SafeTensorsFile::parameter_count() const {
  int64_t n = 0;
  for (auto& [k, v] : tensors_) n += v.numel();
  return n;
}

static void check_shape(const SafeTensorsFile& f, const TensorInfo& ti, const Shape& expected) {
  if (expected.empty()) return;
  if (ti.shape != expected)
    throw InputError(f.path().string(), "tensor '" + ti.name + "' has shape " + shape_str(ti.shape) +
                                            ", expected " + shape_str(expected));
}

FloatTensor SafeTensorsFile::floats(const std::string& name, const Shape& expected) const {
  const TensorInfo& ti = info(name);
  check_shape(*this, ti, expected);
  used_.insert(name);
  FloatTensor out;
  out.shape = ti.shape;
  size_t n = size_t(ti.numel());
  if (ti.dtype == DType::F32 && reinterpret_cast<uintptr_t>(ti.data) % alignof(float) == 0) {
    out.data = reinterpret_cast<const float*>(ti.data);
    return out;
  }
  auto it = converted_.find(name);
  if (it == converted_.end()) {
    std::vector<float> v(n);
    const uint8_t* p = ti.data;
    switch (ti.dtype) {
      case DType::F32:
        if (n) std::memcpy(v.data(), p, n * 4);  // memcpy from/to null is UB even for 0 bytes
        break;
      case DType::F16:
        for (size_t i = 0; i < n; ++i) { uint16_t h; std::memcpy(&h, p + 2 * i, 2); v[i] = f16_to_f32(h); }
        break;
      case DType::BF16:
        for (size_t i = 0; i < n; ++i) { uint16_t h; std::memcpy(&h, p + 2 * i, 2); v[i] = bf16_to_f32(h); }
        break;
      case DType::F64:
        for (size_t i = 0; i < n; ++i) { double d; std::memcpy(&d, p + 8 * i, 8); v[i] = float(d); }
        break;
      default:
        fail("tensor '" + name + "' has dtype " + dtype_name(ti.dtype) + ", expected a float type (F32, F16, BF16, F64)");
    }
    it = converted_.emplace(name, std::move(v)).first;
  }
  out.data = it->second.data();
  return out;
}

std::vector<int64_t> SafeTensorsFile::ints(const std::string& name, const Shape& expected) const {
  const TensorInfo& ti = info(name);
  check_shape(*this, ti, expected);
  used_.insert(name);
  size_t n = size_t(ti.numel());
  std::vector<int64_t> v(n);
  const uint8_t* p = ti.data;
  for (size_t i = 0; i < n; ++i) {
    switch (ti.dtype) {
      case DType::I64: { int64_t x; std::memcpy(&x, p + 8 * i, 8); v[i] = x; break; }
      case DType::I32: { int32_t x; std::memcpy(&x, p + 4 * i, 4); v[i] = x; break; }
      case DType::I16: { int16_t x; std::memcpy(&x, p + 2 * i, 2); v[i] = x; break; }
      case DType::I8: v[i] = int8_t(p[i]); break;
      case DType::U8: case DType::BOOL: v[i] = p[i]; break;
      default:
        fail("tensor '" + name + "' has dtype " + dtype_name(ti.dtype) + ", expected an integer type");
    }
  }
  return v;
}

std::vector<double> SafeTensorsFile::doubles(const std::string& name, const Shape& expected) const {
  const TensorInfo& ti = info(name);
  check_shape(*this, ti, expected);
  size_t n = size_t(ti.numel());
  std::vector<double> v(n);
  if (ti.dtype == DType::F64) {
    used_.insert(name);
    if (n) std::memcpy(v.data(), ti.data, n * 8);
    return v;
  }
  FloatTensor f = floats(name);
  for (size_t i = 0; i < n; ++i) v[i] = f.data[i];
  return v;
}

const uint8_t* SafeTensorsFile::bytes(const std::string& name, size_t* size) const {
  const TensorInfo& ti = info(name);
  used_.insert(name);
  if (size) *size = ti.end - ti.begin;
  return ti.data;
}

std::vector<std::string> SafeTensorsFile::unused_names() const {
  std::vector<std::string> r;
  for (auto& n : order_)
    if (!used_.count(n)) r.push_back(n);
  return r;
}

void SafeTensorsFile::require_all_used(const std::vector<std::string>& ignored_prefixes) const {
  std::vector<std::string> extra;
  for (auto& n : unused_names()) {
    bool ign = false;
    for (auto& p : ignored_prefixes)
      if (n.rfind(p, 0) == 0) ign = true;
    if (!ign) extra.push_back(n);
  }
  if (extra.empty()) return;
  std::string list;
  for (size_t i = 0; i < extra.size() && i < 8; ++i) list += (i ? ", " : "") + extra[i];
  if (extra.size() > 8) list += ", ... (" + std::to_string(extra.size()) + " in all)";
  fail("unexpected tensor(s) for kind '" + kind() + "': " + list);
}

// ---------------------------------------------------------------- writing

void SafeTensorsWriter::add(const std::string& name, DType dtype, const Shape& shape, const void* data) {
  for (auto& e : entries_)
    if (e.name == name) throw Error("safetensors writer", "duplicate tensor '" + name + "'");
  Entry e{name, dtype, shape, {}};
  size_t nb = size_t(shape_numel(shape)) * dtype_size(dtype);
  e.bytes.resize(nb);
  if (nb) std::memcpy(e.bytes.data(), data, nb);
  entries_.push_back(std::move(e));
}

void SafeTensorsWriter::add_f32(const std::string& name, const Shape& shape, const float* data) {
  add(name, DType::F32, shape, data);
}

void SafeTensorsWriter::add_i64(const std::string& name, const Shape& shape, const int64_t* data) {
  add(name, DType::I64, shape, data);
}

void SafeTensorsWriter::add_floats(const std::string& name, const Shape& shape, const float* data, DType stored) {
  const size_t n = size_t(shape_numel(shape));
  if (stored == DType::F32) return add_f32(name, shape, data);
  if (stored != DType::F16 && stored != DType::BF16)
    throw Error("safetensors writer", std::string("cannot store floats as ") + dtype_name(stored));
  std::vector<uint16_t> h(n);
  for (size_t i = 0; i < n; ++i) h[i] = stored == DType::F16 ? f32_to_f16(data[i]) : f32_to_bf16(data[i]);
  add(name, stored, shape, h.data());
}

void SafeTensorsWriter::set_metadata(const std::string& key, const std::string& value) {
  metadata_[key] = value;
}

void SafeTensorsWriter::set_model(const std::string& kind, const nlohmann::json& config) {
  metadata_["format"] = "blendedpc";
  metadata_["kind"] = kind;
  metadata_["config"] = config.dump();
}

std::vector<uint8_t> SafeTensorsWriter::serialize() const {
  // Header in insertion order (nlohmann::ordered_json keeps it).
  nlohmann::ordered_json h = nlohmann::ordered_json::object();
  if (!metadata_.empty()) {
    nlohmann::ordered_json m = nlohmann::ordered_json::object();
    for (auto& [k, v] : metadata_) m[k] = v;
    h["__metadata__"] = m;
  }
  uint64_t off = 0;
  for (auto& e : entries_) {
    nlohmann::ordered_json t;
    t["dtype"] = dtype_name(e.dtype);
    t["shape"] = e.shape;
    t["data_offsets"] = {off, off + e.bytes.size()};
    off += e.bytes.size();
    h[e.name] = t;
  }
  std::string js = h.dump();
  while (js.size() % 8) js += ' ';
  std::vector<uint8_t> out(8 + js.size() + off);
  uint64_t n = js.size();
  for (int i = 0; i < 8; ++i) out[i] = uint8_t(n >> (8 * i));
  std::memcpy(out.data() + 8, js.data(), js.size());
  uint8_t* p = out.data() + 8 + js.size();
  for (auto& e : entries_) {
    if (!e.bytes.empty()) std::memcpy(p, e.bytes.data(), e.bytes.size());
    p += e.bytes.size();
  }
  return out;
}

void SafeTensorsWriter::write(const std::filesystem::path& path) const {
  auto b = serialize();
  write_file_atomically(path, b.data(), b.size());
}

}  // namespace bpc::weights
