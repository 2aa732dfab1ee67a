#include "blendedpc/io/npy.hpp"

#include <cstring>

#include "blendedpc/core/error.hpp"
#include "blendedpc/core/fileutil.hpp"
#include "parse_util.hpp"

namespace bpc::io {
namespace {

using detail::le16;
using detail::le32;
using detail::load_scalar;

// Value of `'key': ...` in the header dict (the text after the colon, up to the next
// top-level comma or closing brace).
std::string dict_value(std::string_view header, const std::string& key, const std::string& subject) {
  size_t k = header.find("'" + key + "'");
  if (k == std::string_view::npos) k = header.find("\"" + key + "\"");
  if (k == std::string_view::npos) throw InputError(subject, "npy header has no '" + key + "' field");
  size_t c = header.find(':', k);
  if (c == std::string_view::npos) throw InputError(subject, "npy header field '" + key + "' has no value");
  size_t i = c + 1, depth = 0;
  std::string v;
  for (; i < header.size(); ++i) {
    const char ch = header[i];
    if (ch == '(' || ch == '[') ++depth;
    if (ch == ')' || ch == ']') {
      if (depth == 0) break;
      --depth;
    }
    if ((ch == ',' || ch == '}') && depth == 0) break;
    v.push_back(ch);
  }
  return std::string(detail::trim(v));
}

}  // namespace

NpyArray parse_npy(std::span<const uint8_t> bytes, const std::string& subject) {
  const uint8_t* b = bytes.data();
  if (bytes.size() < 10 || std::memcmp(b, "\x93NUMPY", 6) != 0)
    throw InputError(subject, "not an npy array (missing the \\x93NUMPY magic)");
  const int major = b[6];
  size_t header_len, header_start;
  if (major == 1) {
    header_len = le16(b + 8);
    header_start = 10;
  } else if (major == 2 || major == 3) {
    if (bytes.size() < 12) throw InputError(subject, "npy header truncated");
    header_len = le32(b + 8);
    header_start = 12;
  } else {
    throw InputError(subject, "npy format version " + std::to_string(major) + " is not supported (expected 1..3)");
  }
  if (header_len > bytes.size() - header_start)
    throw InputError(subject, "npy header truncated (header says " + std::to_string(header_len) +
                                  " bytes, file has " + std::to_string(bytes.size() - header_start) + ")");
  const std::string_view header(reinterpret_cast<const char*>(b + header_start), header_len);

  NpyArray a;
  std::string descr = dict_value(header, "descr", subject);
  if (descr.size() < 2 || (descr.front() != '\'' && descr.front() != '"'))
    throw InputError(subject, "npy field 'descr': expected a dtype string such as '<f4', got " + descr);
  a.descr = descr.substr(1, descr.size() - 2);
  const std::string fortran = dict_value(header, "fortran_order", subject);
  const bool fortran_order = fortran == "True";
  if (!fortran_order && fortran != "False")
    throw InputError(subject, "npy field 'fortran_order': expected True or False, got " + fortran);
  std::string shape = dict_value(header, "shape", subject);
  if (shape.size() < 2 || shape.front() != '(' || shape.back() != ')')
    throw InputError(subject, "npy field 'shape': expected a tuple, got " + shape);
  {
    const std::string inner = shape.substr(1, shape.size() - 2);
    size_t start = 0;
    while (start <= inner.size()) {
      size_t comma = inner.find(',', start);
      if (comma == std::string::npos) comma = inner.size();
      const std::string_view tok = detail::trim(std::string_view(inner).substr(start, comma - start));
      if (!tok.empty()) {
        const int64_t dim = detail::parse_int(tok, subject, "npy field 'shape'");
        if (dim < 0) throw InputError(subject, "npy field 'shape': negative dimension");
        a.shape.push_back(dim);
      }
      start = comma + 1;
    }
  }

  const std::string& d = a.descr;
  if (d.size() < 3) throw InputError(subject, "npy field 'descr': unsupported dtype '" + d + "'");
  const char order = d[0], kind = d[1];
  int64_t item = 0;
  try {
    item = std::stoi(d.substr(2));
  } catch (...) {
    throw InputError(subject, "npy field 'descr': unsupported dtype '" + d + "'");
  }
  const bool little = order == '<' || (order == '|' || order == '=' ? detail::host_is_little() : false);
  if (order != '<' && order != '>' && order != '|' && order != '=')
    throw InputError(subject, "npy field 'descr': unknown byte order in '" + d + "'");
  const bool ok = (kind == 'f' && (item == 2 || item == 4 || item == 8)) ||
                  ((kind == 'i' || kind == 'u') && (item == 1 || item == 2 || item == 4 || item == 8)) ||
                  (kind == 'b' && item == 1);
  if (!ok)
    throw InputError(subject, "npy field 'descr': dtype '" + d +
                                  "' is not supported (expected float, integer or bool)");

  uint64_t count = 1;
  for (int64_t s : a.shape) {
    if (s != 0 && count > (uint64_t(1) << 40) / uint64_t(s))
      throw InputError(subject, "npy field 'shape': implausibly large array");
    count *= uint64_t(s);
  }
  const size_t data_start = header_start + header_len;
  const size_t avail = bytes.size() - data_start;
  if (count * uint64_t(item) > avail)
    throw InputError(subject, "npy data truncated: shape needs " + std::to_string(count * item) +
                                  " bytes, file has " + std::to_string(avail));
  a.values.resize(count);
  const uint8_t* p = b + data_start;
  for (uint64_t i = 0; i < count; ++i, p += item) {
    double v = 0;
    if (kind == 'f') {
      if (item == 8) v = load_scalar<double>(p, little);
      else if (item == 4) v = load_scalar<float>(p, little);
      else {  // IEEE half
        const uint16_t h = load_scalar<uint16_t>(p, little);
        const int e = (h >> 10) & 31, m = h & 1023;
        const double s = (h & 0x8000) ? -1.0 : 1.0;
        if (e == 0) v = s * std::ldexp(double(m), -24);
        else if (e == 31) v = m ? NAN : s * HUGE_VAL;
        else v = s * std::ldexp(double(m | 1024), e - 25);
      }
    } else if (kind == 'i') {
      if (item == 1) v = int8_t(*p);
      else if (item == 2) v = load_scalar<int16_t>(p, little);
      else if (item == 4) v = load_scalar<int32_t>(p, little);
      else v = double(load_scalar<int64_t>(p, little));
    } else if (kind == 'u') {
      if (item == 1) v = *p;
      else if (item == 2) v = load_scalar<uint16_t>(p, little);
      else if (item == 4) v = load_scalar<uint32_t>(p, little);
      else v = double(load_scalar<uint64_t>(p, little));
    } else {
      v = *p ? 1.0 : 0.0;
    }
    a.values[i] = v;
  }
  if (fortran_order && a.shape.size() >= 2) {  // reorder to C order
    std::vector<double> c(count);
    const size_t nd = a.shape.size();
    std::vector<int64_t> idx(nd, 0);
    for (uint64_t f = 0; f < count; ++f) {
      // f walks Fortran order: first index fastest
      uint64_t off = 0;
      for (size_t k = 0; k < nd; ++k) off = off * uint64_t(a.shape[k]) + uint64_t(idx[k]);
      c[off] = a.values[f];
      for (size_t k = 0; k < nd; ++k) {
        if (++idx[k] < a.shape[k]) break;
        idx[k] = 0;
      }
    }
    a.values.swap(c);
  }
  return a;
}

namespace {

std::vector<uint8_t> encode_npy(const void* data, size_t item, const char* descr,
                                const std::vector<int64_t>& shape) {
  std::string dims;
  uint64_t count = 1;
  for (size_t i = 0; i < shape.size(); ++i) {
    dims += std::to_string(shape[i]) + (shape.size() == 1 ? "," : (i + 1 < shape.size() ? ", " : ""));
    count *= uint64_t(shape[i]);
  }
  // np.lib.format's layout: dict, spaces, '\n', total header a multiple of 64 bytes
  std::string header = std::string("{'descr': '") + descr + "', 'fortran_order': False, 'shape': (" + dims + "), }";
  const size_t total = 10 + header.size() + 1;
  header.append((64 - total % 64) % 64, ' ');
  header.push_back('\n');
  if (!detail::host_is_little()) throw Error("npy", "big-endian hosts are not supported by the npy writer");
  static const uint8_t magic[8] = {0x93, 'N', 'U', 'M', 'P', 'Y', 1, 0};
  const size_t n = size_t(count) * item;
  std::vector<uint8_t> out(10 + header.size() + n);
  std::memcpy(out.data(), magic, 8);
  out[8] = uint8_t(header.size() & 0xFF);
  out[9] = uint8_t(header.size() >> 8);
  std::memcpy(out.data() + 10, header.data(), header.size());
  if (n) std::memcpy(out.data() + 10 + header.size(), data, n);
  return out;
}

}  // namespace

std::vector<uint8_t> encode_npy_f32(const float* data, const std::vector<int64_t>& shape) {
  return encode_npy(data, 4, "<f4", shape);
}
std::vector<uint8_t> encode_npy_f64(const double* data, const std::vector<int64_t>& shape) {
  return encode_npy(data, 8, "<f8", shape);
}

}  // namespace bpc::io
