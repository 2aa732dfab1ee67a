#include "blendedpc/io/ply.hpp"

#include <cmath>
#include <fstream>
#include <sstream>

#include "blendedpc/core/error.hpp"
#include "blendedpc/core/fileutil.hpp"
#include "parse_util.hpp"

namespace bpc::io {
namespace {

enum class Type { Int8, UInt8, Int16, UInt16, Int32, UInt32, Float32, Float64 };

bool parse_type(std::string_view s, Type* t) {
  static const std::pair<const char*, Type> names[] = {
      {"char", Type::Int8},     {"int8", Type::Int8},       {"uchar", Type::UInt8},  {"uint8", Type::UInt8},
      {"short", Type::Int16},   {"int16", Type::Int16},     {"ushort", Type::UInt16}, {"uint16", Type::UInt16},
      {"int", Type::Int32},     {"int32", Type::Int32},     {"uint", Type::UInt32},  {"uint32", Type::UInt32},
      {"float", Type::Float32}, {"float32", Type::Float32}, {"double", Type::Float64}, {"float64", Type::Float64}};
  for (const auto& [n, v] : names)
    if (s == n) { *t = v; return true; }
  return false;
}

size_t type_size(Type t) {
  switch (t) {
    case Type::Int8: case Type::UInt8: return 1;
    case Type::Int16: case Type::UInt16: return 2;
    case Type::Int32: case Type::UInt32: case Type::Float32: return 4;
    case Type::Float64: return 8;
  }
  return 1;
}

double read_binary(const uint8_t* p, Type t, bool little) {
  using detail::load_scalar;
  switch (t) {
    case Type::Int8: return int8_t(*p);
    case Type::UInt8: return *p;
    case Type::Int16: return load_scalar<int16_t>(p, little);
    case Type::UInt16: return load_scalar<uint16_t>(p, little);
    case Type::Int32: return load_scalar<int32_t>(p, little);
    case Type::UInt32: return load_scalar<uint32_t>(p, little);
    case Type::Float32: return load_scalar<float>(p, little);
    case Type::Float64: return load_scalar<double>(p, little);
  }
  return 0;
}

struct Property {
  std::string name;
  Type type = Type::Float32;
  bool is_list = false;
  Type count_type = Type::UInt8;
};

struct Element {
  std::string name;
  uint64_t count = 0;
  std::vector<Property> props;
};

enum class Format { Ascii, BinaryLE, BinaryBE };

// Where each vertex property goes: 0..2 xyz, 3..5 rgb, 6 label, -1 ignored.
int role_of(const std::string& name) {
  if (name == "x") return 0;
  if (name == "y") return 1;
  if (name == "z") return 2;
  if (name == "red" || name == "r" || name == "diffuse_red") return 3;
  if (name == "green" || name == "g" || name == "diffuse_green") return 4;
  if (name == "blue" || name == "b" || name == "diffuse_blue") return 5;
  if (name == "label") return 6;
  return -1;
}

double colour_scale(Type t) {
  if (t == Type::UInt8 || t == Type::Int8) return 1.0 / 255.0;
  if (t == Type::UInt16 || t == Type::Int16) return 1.0 / 65535.0;
  return 1.0;  // float colours are taken as 0..1
}

}  // namespace

PointCloud parse_ply(std::span<const uint8_t> bytes, const std::string& subject) {
  const std::string_view text = detail::as_text(bytes);
  detail::LineReader lines(text);
  std::string_view line;
  if (!lines.next(&line) || detail::trim(line) != "ply")
    throw InputError(subject, "not a PLY file (first line must be 'ply')");
  Format format = Format::Ascii;
  bool have_format = false, have_end = false;
  std::vector<Element> elements;
  while (lines.next(&line)) {
    const auto tok = detail::split_ws(line);
    if (tok.empty()) continue;
    const std::string where = "header line " + std::to_string(lines.line_no());
    if (tok[0] == "end_header") { have_end = true; break; }
    if (tok[0] == "comment" || tok[0] == "obj_info") continue;
    if (tok[0] == "format") {
      if (tok.size() < 2) throw InputError(subject, where + ": 'format' needs a value");
      if (tok[1] == "ascii") format = Format::Ascii;
      else if (tok[1] == "binary_little_endian") format = Format::BinaryLE;
      else if (tok[1] == "binary_big_endian") format = Format::BinaryBE;
      else throw InputError(subject, where + ": unknown format '" + std::string(tok[1]) + "'");
      have_format = true;
    } else if (tok[0] == "element") {
      if (tok.size() < 3) throw InputError(subject, where + ": 'element' needs a name and a count");
      Element e;
      e.name = std::string(tok[1]);
      const int64_t c = detail::parse_int(tok[2], subject, where + " element " + e.name + " count");
      if (c < 0) throw InputError(subject, where + ": element " + e.name + " count is negative");
      e.count = uint64_t(c);
      elements.push_back(std::move(e));
    } else if (tok[0] == "property") {
      if (elements.empty()) throw InputError(subject, where + ": 'property' before any 'element'");
      Property p;
      if (tok.size() >= 5 && tok[1] == "list") {
        p.is_list = true;
        if (!parse_type(tok[2], &p.count_type) || !parse_type(tok[3], &p.type))
          throw InputError(subject, where + ": unknown list property type");
        if (p.count_type == Type::Float32 || p.count_type == Type::Float64)
          throw InputError(subject, where + ": list count type must be an integer type");
        p.name = std::string(tok[4]);
      } else if (tok.size() >= 3) {
        if (!parse_type(tok[1], &p.type))
          throw InputError(subject, where + ": unknown property type '" + std::string(tok[1]) + "'");
        p.name = std::string(tok[2]);
      } else {
        throw InputError(subject, where + ": malformed 'property' line");
      }
      elements.back().props.push_back(std::move(p));
    } else {
      throw InputError(subject, where + ": unexpected header keyword '" + std::string(tok[0]) + "'");
    }
  }
  if (!have_end) throw InputError(subject, "PLY header has no 'end_header' (truncated header?)");
  if (!have_format) throw InputError(subject, "PLY header has no 'format' line");

  const Element* vertex = nullptr;
  for (const auto& e : elements)
    if (e.name == "vertex") { vertex = &e; break; }
  if (!vertex) throw InputError(subject, "PLY has no 'vertex' element");
  std::vector<int> roles;
  bool has[7] = {false, false, false, false, false, false, false};
  for (const auto& p : vertex->props) {
    int r = p.is_list ? -1 : role_of(p.name);
    if (r >= 0 && has[r]) r = -1;  // a repeated name: the first one wins
    if (r >= 0) has[r] = true;
    roles.push_back(r);
  }
  for (int a = 0; a < 3; ++a)
    if (!has[a])
      throw InputError(subject, std::string("vertex element has no '") + "xyz"[a] +
                                    "' property (expected float x, y, z)");
  const bool with_rgb = has[3] && has[4] && has[5];
  const bool with_label = has[6];
  const size_t remaining = bytes.size() - lines.pos();
  // Every entry of an element with properties takes at least one byte (binary) or one line
  // (ascii), so a count beyond the bytes that follow lies; checked for every element before
  // anything is allocated or looped over. Elements without properties hold no data.
  for (const auto& e : elements)
    if (!e.props.empty() && e.count > remaining)
      throw InputError(subject, "element " + e.name + ": header says " + std::to_string(e.count) + " entries but only " +
                                    std::to_string(remaining) + " bytes follow the header (truncated file?)");

  PointCloud pc;
  const int64_t n = int64_t(vertex->count);
  pc.coords.resize(n, 3);
  if (with_rgb) pc.rgb.resize(n, 3);
  if (with_label) pc.labels.resize(n);
  auto store = [&](int64_t i, int role, const Property& p, double v) {
    if (role < 0) return;
    if (role < 3) pc.coords(i, role) = float(v);
    else if (role < 6) { if (with_rgb) pc.rgb(i, role - 3) = float(v * colour_scale(p.type)); }
    else pc.labels[i] = detail::to_label(v, subject, [&] { return "vertex " + std::to_string(i) + " property 'label'"; });
  };

  if (format == Format::Ascii) {
    for (const auto& e : elements) {
      const bool is_vertex = &e == vertex;
      if (e.props.empty()) continue;
      for (uint64_t i = 0; i < e.count; ++i) {
        std::string_view l;
        bool got = false;
        while (lines.next(&l))
          if (!detail::trim(l).empty()) { got = true; break; }
        if (!got)
          throw InputError(subject, "element " + e.name + ": header says " + std::to_string(e.count) +
                                        " entries, file ends after " + std::to_string(i) + " (truncated?)");
        const auto tok = detail::split_ws(l);
        size_t t = 0;
        const size_t line_no = lines.line_no();
        auto where_s = [&] { return "line " + std::to_string(line_no) + " (" + e.name + " " + std::to_string(i) + ")"; };
        for (size_t k = 0; k < e.props.size(); ++k) {
          const Property& p = e.props[k];
          if (t >= tok.size())
            throw InputError(subject, where_s() + ": too few values, property '" + p.name + "' missing");
          if (p.is_list) {
            const int64_t c = detail::parse_int(tok[t++], subject, [&] { return where_s() + " list '" + p.name + "' count"; });
            if (c < 0 || uint64_t(c) > tok.size() - t)
              throw InputError(subject, where_s() + ": list '" + p.name + "' count " + std::to_string(c) +
                                            " does not match the values on the line");
            t += size_t(c);
          } else {
            const double v = detail::parse_double(tok[t++], subject, [&] { return where_s() + " property '" + p.name + "'"; });
            if (is_vertex) store(int64_t(i), roles[k], p, v);
          }
        }
      }
    }
    std::string_view l;
    while (lines.next(&l))
      if (!detail::trim(l).empty())
        throw InputError(subject, "line " + std::to_string(lines.line_no()) +
                                      ": data after the last element the header declares (header counts are wrong?)");
  } else {
    const bool little = format == Format::BinaryLE;
    const uint8_t* p = bytes.data() + lines.pos();
    const uint8_t* end = bytes.data() + bytes.size();
    for (const auto& e : elements) {
      const bool is_vertex = &e == vertex;
      if (e.props.empty()) continue;
      for (uint64_t i = 0; i < e.count; ++i) {
        for (size_t k = 0; k < e.props.size(); ++k) {
          const Property& pr = e.props[k];
          auto need = [&](size_t nb) {
            if (size_t(end - p) < nb)
              throw InputError(subject, "element " + e.name + " " + std::to_string(i) + " property '" + pr.name +
                                            "': file ends early (header says " + std::to_string(e.count) +
                                            " " + e.name + " entries; truncated file?)");
          };
          if (pr.is_list) {
            need(type_size(pr.count_type));
            const double c = read_binary(p, pr.count_type, little);
            p += type_size(pr.count_type);
            if (c < 0) throw InputError(subject, "element " + e.name + " " + std::to_string(i) + ": negative list count");
            const double nb = c * double(type_size(pr.type));
            if (nb > double(end - p)) need(size_t(end - p) + 1);
            p += size_t(nb);
          } else {
            need(type_size(pr.type));
            const double v = read_binary(p, pr.type, little);
            p += type_size(pr.type);
            if (is_vertex) store(int64_t(i), roles[k], pr, v);
          }
        }
      }
    }
  }
  validate(pc, subject);
  return pc;
}

PointCloud read_ply(const std::filesystem::path& path) {
  const std::vector<uint8_t> bytes = read_file_bytes(path);
  return parse_ply(bytes, path.string());
}

void write_ply(const std::filesystem::path& path, const PointCloud& cloud, bool ascii) {
  validate(cloud, path.string());
  const int64_t n = cloud.size();
  std::ostringstream h;
  h << "ply\nformat " << (ascii ? "ascii" : "binary_little_endian") << " 1.0\n"
    << "comment written by blendedpc\n"
    << "element vertex " << n << "\n"
    << "property float x\nproperty float y\nproperty float z\n";
  if (cloud.has_rgb()) h << "property uchar red\nproperty uchar green\nproperty uchar blue\n";
  if (cloud.has_labels()) h << "property int label\n";
  h << "end_header\n";
  const std::string header = h.str();
  auto to_u8 = [](float c) {
    const float v = std::round(std::fmin(std::fmax(c, 0.0f), 1.0f) * 255.0f);
    return uint8_t(v);
  };
  std::vector<uint8_t> out(header.begin(), header.end());
  if (ascii) {
    std::ostringstream s;
    s.precision(9);  // float round-trips exactly with 9 significant digits
    for (int64_t i = 0; i < n; ++i) {
      s << cloud.coords(i, 0) << ' ' << cloud.coords(i, 1) << ' ' << cloud.coords(i, 2);
      if (cloud.has_rgb())
        for (int k = 0; k < 3; ++k) s << ' ' << int(to_u8(cloud.rgb(i, k)));
      if (cloud.has_labels()) s << ' ' << cloud.labels[i];
      s << '\n';
    }
    const std::string body = s.str();
    out.insert(out.end(), body.begin(), body.end());
  } else {
    if (!detail::host_is_little()) throw Error(path.string(), "big-endian hosts are not supported by the PLY writer");
    auto put = [&](const void* v, size_t nb) {
      const uint8_t* b = static_cast<const uint8_t*>(v);
      out.insert(out.end(), b, b + nb);
    };
    for (int64_t i = 0; i < n; ++i) {
      for (int k = 0; k < 3; ++k) { const float f = cloud.coords(i, k); put(&f, 4); }
      if (cloud.has_rgb())
        for (int k = 0; k < 3; ++k) out.push_back(to_u8(cloud.rgb(i, k)));
      if (cloud.has_labels()) { const int32_t l = cloud.labels[i]; put(&l, 4); }
    }
  }
  write_file_atomically(path, out.data(), out.size());
}

}  // namespace bpc::io
