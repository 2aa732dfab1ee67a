#include "blendedpc/io/pcd.hpp"

#include <algorithm>
#include <cstring>

#include "blendedpc/core/error.hpp"
#include "blendedpc/core/fileutil.hpp"
#include "parse_util.hpp"

namespace bpc::io {

namespace {
constexpr uint64_t kMaxLzfRatio = 88;
}

// liblzf format (lzf_d.c's description): a control byte c < 32 starts a literal run of c+1
// bytes; otherwise a back reference of length (c >> 5) + 2 (c >> 5 == 7: plus the next
// byte) at distance ((c & 31) << 8) + next byte + 1.
//
// One control byte plus two bytes yield at most 264 output bytes, so no valid stream
// expands more than 88 times (kMaxLzfRatio); a declared size beyond that is refused
// before any allocation, and the output buffer grows with what is actually produced.
std::vector<uint8_t> lzf_decompress(std::span<const uint8_t> in, size_t expected_size,
                                    const std::string& subject) {
  const size_t n = in.size();
  auto corrupt = [&](const std::string& why) {
    return InputError(subject, "binary_compressed data is corrupt (" + why + ")");
  };
  if (uint64_t(expected_size) > uint64_t(n) * kMaxLzfRatio + 264)
    throw corrupt("the header declares " + std::to_string(expected_size) + " bytes, more than " +
                  std::to_string(n) + " compressed bytes can expand to");
  std::vector<uint8_t> out(std::min<size_t>(expected_size, 4 * n + 4096));
  size_t ip = 0, op = 0;
  auto reserve = [&](size_t len) {  // grow (doubling, capped at the declared size) to hold len more
    if (op + len <= out.size()) return;
    size_t cap = out.size();
    while (cap < op + len) cap = std::min(expected_size, std::max<size_t>(cap * 2, 4096));
    out.resize(cap);
  };
  while (ip < n) {
    const unsigned ctrl = in[ip++];
    if (ctrl < 32) {
      const size_t len = ctrl + 1;
      if (ip + len > n) throw corrupt("literal run past the end of the input");
      if (op + len > expected_size) throw corrupt("expands beyond the declared size");
      reserve(len);
      std::memcpy(out.data() + op, in.data() + ip, len);
      ip += len;
      op += len;
    } else {
      size_t len = ctrl >> 5;
      if (len == 7) {
        if (ip >= n) throw corrupt("truncated back reference");
        len += in[ip++];
      }
      len += 2;
      if (ip >= n) throw corrupt("truncated back reference");
      const size_t dist = ((ctrl & 31u) << 8) + in[ip++] + 1;
      if (dist > op) throw corrupt("back reference before the start of the output");
      if (op + len > expected_size) throw corrupt("expands beyond the declared size");
      reserve(len);
      for (size_t k = 0; k < len; ++k, ++op) out[op] = out[op - dist];  // may overlap
    }
  }
  if (op != expected_size)
    throw corrupt("expanded to " + std::to_string(op) + " bytes, header says " + std::to_string(expected_size));
  out.resize(op);
  return out;
}

namespace {

struct Field {
  std::string name;
  int size = 4;
  char type = 'F';
  int count = 1;
  size_t offset = 0;  // byte offset inside one point (binary)
};

double read_value(const uint8_t* p, const Field& f) {
  using detail::load_scalar;
  if (f.type == 'F') return f.size == 8 ? load_scalar<double>(p, true) : load_scalar<float>(p, true);
  if (f.type == 'U') {
    switch (f.size) {
      case 1: return *p;
      case 2: return load_scalar<uint16_t>(p, true);
      case 4: return load_scalar<uint32_t>(p, true);
      default: return double(load_scalar<uint64_t>(p, true));
    }
  }
  switch (f.size) {
    case 1: return int8_t(*p);
    case 2: return load_scalar<int16_t>(p, true);
    case 4: return load_scalar<int32_t>(p, true);
    default: return double(load_scalar<int64_t>(p, true));
  }
}

// PCL packs colour as 0x00RRGGBB in the bits of a 4-byte field (F or U).
uint32_t packed_rgb_bits(const uint8_t* p, const Field& f) {
  uint32_t bits;
  std::memcpy(&bits, p, 4);
  if (!detail::host_is_little()) bits = __builtin_bswap32(bits);
  return bits;
}

template <typename What>
uint32_t packed_rgb_from_text(std::string_view tok, const Field& f, const std::string& subject,
                              const What& where) {
  if (f.type == 'F') {  // the float whose bit pattern is the colour
    const float v = float(detail::parse_double(tok, subject, where));
    uint32_t bits;
    std::memcpy(&bits, &v, 4);
    return bits;
  }
  const int64_t v = detail::parse_int(tok, subject, where);
  return uint32_t(v);
}

// SIZE and COUNT entries: range-checked before narrowing (SIZE 4294967300 is not 4).
int header_small_int(std::string_view tok, const std::string& subject, const std::string& where) {
  const int64_t v = detail::parse_int(tok, subject, where);
  if (v < 0 || v > (int64_t(1) << 20))
    throw InputError(subject, where + ": " + std::to_string(v) + " is out of range (expected 1 .. 1048576)");
  return int(v);
}

}  // namespace

PointCloud parse_pcd(std::span<const uint8_t> bytes, const std::string& subject) {
  const std::string_view text = detail::as_text(bytes);
  detail::LineReader lines(text);
  std::string_view line;
  std::vector<Field> fields;
  std::vector<int> sizes, counts;
  std::vector<char> types;
  int64_t width = -1, height = 1, points = -1;
  std::string data;
  while (lines.next(&line)) {
    const auto tok = detail::split_ws(line);
    if (tok.empty() || tok[0][0] == '#') continue;
    const std::string key(tok[0]);
    const std::string where = "header " + key;
    if (key == "VERSION" || key == "VIEWPOINT") continue;
    if (key == "FIELDS" || key == "COLUMNS") {
      fields.clear();
      for (size_t i = 1; i < tok.size(); ++i) fields.push_back(Field{std::string(tok[i])});
    } else if (key == "SIZE") {
      for (size_t i = 1; i < tok.size(); ++i) sizes.push_back(header_small_int(tok[i], subject, where));
    } else if (key == "TYPE") {
      for (size_t i = 1; i < tok.size(); ++i) {
        if (tok[i].size() != 1 || std::string_view("FUI").find(tok[i][0]) == std::string_view::npos)
          throw InputError(subject, "header TYPE: expected F, U or I, got '" + std::string(tok[i]) + "'");
        types.push_back(tok[i][0]);
      }
    } else if (key == "COUNT") {
      for (size_t i = 1; i < tok.size(); ++i) counts.push_back(header_small_int(tok[i], subject, where));
    } else if (key == "WIDTH") {
      if (tok.size() < 2) throw InputError(subject, "header WIDTH: missing value");
      width = detail::parse_int(tok[1], subject, where);
    } else if (key == "HEIGHT") {
      if (tok.size() < 2) throw InputError(subject, "header HEIGHT: missing value");
      height = detail::parse_int(tok[1], subject, where);
    } else if (key == "POINTS") {
      if (tok.size() < 2) throw InputError(subject, "header POINTS: missing value");
      points = detail::parse_int(tok[1], subject, where);
    } else if (key == "DATA") {
      if (tok.size() < 2) throw InputError(subject, "header DATA: missing value");
      data = std::string(tok[1]);
      break;
    } else {
      throw InputError(subject, "unexpected PCD header line '" + std::string(line.substr(0, 40)) + "'");
    }
  }
  if (data.empty()) throw InputError(subject, "PCD header has no DATA line (not a PCD file, or truncated)");
  if (fields.empty()) throw InputError(subject, "PCD header has no FIELDS");
  if (sizes.size() != fields.size() || types.size() != fields.size())
    throw InputError(subject, "header SIZE/TYPE: expected one entry per field (" + std::to_string(fields.size()) + ")");
  if (!counts.empty() && counts.size() != fields.size())
    throw InputError(subject, "header COUNT: expected one entry per field (" + std::to_string(fields.size()) + ")");
  size_t stride = 0;
  int ix = -1, iy = -1, iz = -1, irgb = -1, ilabel = -1;
  for (size_t i = 0; i < fields.size(); ++i) {
    Field& f = fields[i];
    f.size = sizes[i];
    f.type = types[i];
    f.count = counts.empty() ? 1 : counts[i];
    const bool size_ok = f.type == 'F' ? (f.size == 4 || f.size == 8)
                                       : (f.size == 1 || f.size == 2 || f.size == 4 || f.size == 8);
    if (!size_ok || f.count < 1 || f.count > (1 << 20))
      throw InputError(subject, "field '" + f.name + "': unsupported SIZE " + std::to_string(f.size) + " / COUNT " +
                                    std::to_string(f.count) + " for TYPE " + f.type);
    f.offset = stride;
    stride += size_t(f.size) * size_t(f.count);
    const int k = int(i);
    if (f.name == "x") ix = k;
    else if (f.name == "y") iy = k;
    else if (f.name == "z") iz = k;
    else if ((f.name == "rgb" || f.name == "rgba") && f.size == 4 && irgb < 0) irgb = k;
    else if (f.name == "label" && ilabel < 0) ilabel = k;
  }
  if (ix < 0 || iy < 0 || iz < 0) throw InputError(subject, "FIELDS has no x, y, z (expected fields x y z ...)");
  constexpr int64_t kMaxDim = int64_t(1) << 31;
  if (width > kMaxDim || height > kMaxDim || points > (int64_t(1) << 40) || height < 0)
    throw InputError(subject, "header WIDTH/HEIGHT/POINTS: implausibly large or negative");
  if (points < 0) {
    if (width < 0) throw InputError(subject, "header has neither POINTS nor WIDTH");
    points = width * height;
  }
  if (points < 0) throw InputError(subject, "header POINTS is negative");
  if (width >= 0 && height >= 0 && width * height != points)
    throw InputError(subject, "header WIDTH*HEIGHT (" + std::to_string(width * height) + ") != POINTS (" +
                                  std::to_string(points) + ")");
  const size_t body = lines.pos();
  const size_t remaining = bytes.size() - body;
  if (uint64_t(points) > remaining && points > 0)
    throw InputError(subject, "header says " + std::to_string(points) + " points but only " +
                                  std::to_string(remaining) + " bytes follow (truncated file?)");

  PointCloud pc;
  const int64_t n = points;
  pc.coords.resize(n, 3);
  if (irgb >= 0) pc.rgb.resize(n, 3);
  if (ilabel >= 0) pc.labels.resize(n);
  auto set_rgb = [&](int64_t i, uint32_t bits) {
    pc.rgb(i, 0) = float((bits >> 16) & 255) / 255.0f;
    pc.rgb(i, 1) = float((bits >> 8) & 255) / 255.0f;
    pc.rgb(i, 2) = float(bits & 255) / 255.0f;
  };
  const int xyz[3] = {ix, iy, iz};

  if (data == "ascii") {
    for (int64_t i = 0; i < n; ++i) {
      std::string_view l;
      bool got = false;
      while (lines.next(&l)) {
        const auto t = detail::trim(l);
        if (!t.empty() && t[0] != '#') { got = true; break; }
      }
      if (!got)
        throw InputError(subject, "header says " + std::to_string(n) + " points, file ends after " +
                                      std::to_string(i) + " (truncated?)");
      const auto tok = detail::split_ws(l);
      const size_t line_no = lines.line_no();
      auto where_s = [&] { return "line " + std::to_string(line_no); };
      size_t need = 0;
      for (const auto& f : fields) need += size_t(f.count);
      if (tok.size() < need)
throw InputError(subject, where_s() + ": " + std::to_string(tok.size()) + " values, expected " + std::to_string(need));
      size_t col = 0;
      for (size_t k = 0; k < fields.size(); ++k) {
        const Field& f = fields[k];
        const int kk = int(k);
        if (kk == ix || kk == iy || kk == iz) {
          const int a = kk == ix ? 0 : (kk == iy ? 1 : 2);
          pc.coords(i, a) = float(detail::parse_double(tok[col], subject, [&] { return where_s() + " field '" + f.name + "'"; }));
        } else if (kk == irgb) {
          set_rgb(i, packed_rgb_from_text(tok[col], f, subject, [&] { return where_s() + " field '" + f.name + "'"; }));
        } else if (kk == ilabel) {
          auto w = [&] { return where_s() + " field 'label'"; };
          pc.labels[i] = detail::to_label(detail::parse_double(tok[col], subject, w), subject, w);
        }
        col += size_t(f.count);
      }
    }
  } else if (data == "binary" || data == "binary_compressed") {
    std::vector<uint8_t> soa;
    const uint8_t* base = bytes.data() + body;
    const bool compressed = data == "binary_compressed";
    if (compressed) {
      if (remaining < 8) throw InputError(subject, "binary_compressed: missing the size words (truncated file)");
      const uint32_t csize = detail::le32(base), usize = detail::le32(base + 4);
      if (csize > remaining - 8)
        throw InputError(subject, "binary_compressed: compressed size " + std::to_string(csize) +
                                      " exceeds the file (truncated file?)");
      if ((unsigned __int128)usize != (unsigned __int128)stride * uint64_t(n))
        throw InputError(subject, "binary_compressed: uncompressed size " + std::to_string(usize) +
                                      " != POINTS x point size (" + std::to_string(stride * size_t(n)) + ")");
      soa = lzf_decompress({base + 8, csize}, usize, subject);
    } else if ((unsigned __int128)stride * uint64_t(n) > remaining) {
      throw InputError(subject, "binary data truncated: " + std::to_string(n) + " points of " +
                                    std::to_string(stride) + " bytes need " + std::to_string(stride * size_t(n)) +
                                    ", file has " + std::to_string(remaining));
    }
    // binary is point-major; binary_compressed is field-major (all x, then all y, ...)
    std::vector<size_t> field_start(fields.size());
    size_t acc = 0;
    for (size_t k = 0; k < fields.size(); ++k) {
      field_start[k] = acc;
      acc += size_t(fields[k].size) * size_t(fields[k].count) * size_t(n);
    }
    auto at = [&](int64_t i, int k) -> const uint8_t* {
      const Field& f = fields[size_t(k)];
      if (compressed) return soa.data() + field_start[size_t(k)] + size_t(i) * size_t(f.size) * size_t(f.count);
      return base + size_t(i) * stride + f.offset;
    };
    for (int64_t i = 0; i < n; ++i) {
      for (int a = 0; a < 3; ++a) pc.coords(i, a) = float(read_value(at(i, xyz[a]), fields[size_t(xyz[a])]));
      if (irgb >= 0) set_rgb(i, packed_rgb_bits(at(i, irgb), fields[size_t(irgb)]));
      if (ilabel >= 0)
        pc.labels[i] = detail::to_label(read_value(at(i, ilabel), fields[size_t(ilabel)]), subject, "field 'label'");
    }
  } else {
    throw InputError(subject, "header DATA: expected ascii, binary or binary_compressed, got '" + data + "'");
  }
  validate(pc, subject);
  return pc;
}

PointCloud read_pcd(const std::filesystem::path& path) {
  const std::vector<uint8_t> bytes = read_file_bytes(path);
  return parse_pcd(bytes, path.string());
}

}  // namespace bpc::io
