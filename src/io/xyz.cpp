#include "blendedpc/io/xyz.hpp"

#include <algorithm>

#include "blendedpc/core/error.hpp"
#include "blendedpc/core/fileutil.hpp"
#include "parse_util.hpp"

namespace bpc::io {

PointCloud parse_xyz(std::string_view text, const std::string& subject, const std::string& columns) {
  std::vector<float> xyz, rgb;
  std::vector<int32_t> labels;
  std::string layout = columns;
  for (char c : layout)
    if (std::string_view("xyzrgbl_").find(c) == std::string_view::npos)
      throw InputError(subject, "column layout '" + layout + "': expected only the letters x y z r g b l _");
  size_t ncol = 0;
  int col_of[7] = {-1, -1, -1, -1, -1, -1, -1};  // x y z r g b l
  auto set_layout = [&](const std::string& l) {
    layout = l;
    ncol = l.size();
    const std::string_view names = "xyzrgbl";
    for (size_t i = 0; i < l.size(); ++i) {
      const size_t r = names.find(l[i]);
      if (r != std::string_view::npos) col_of[r] = int(i);
    }
    if (col_of[0] < 0 || col_of[1] < 0 || col_of[2] < 0)
      throw InputError(subject, "column layout '" + l + "' has no x, y and z columns");
    const int rgb_cols = (col_of[3] >= 0) + (col_of[4] >= 0) + (col_of[5] >= 0);
    if (rgb_cols != 0 && rgb_cols != 3)
      throw InputError(subject, "column layout '" + l + "': colour needs all of r, g, b");
  };
  if (!layout.empty()) set_layout(layout);

  detail::LineReader lines(text);
  std::string_view line;
  double max_colour = 0;
  while (lines.next(&line)) {
    const size_t hash = line.find('#');
    if (hash != std::string_view::npos) line = line.substr(0, hash);
    std::vector<std::string_view> tok = detail::split_ws(line);
    // some exports separate with commas: treat "1,2,3" like "1 2 3"
    if (tok.size() == 1 && tok[0].find(',') != std::string_view::npos) {
      std::vector<std::string_view> parts;
      std::string_view t = tok[0];
      size_t s = 0;
      while (s <= t.size()) {
        size_t e = t.find(',', s);
        if (e == std::string_view::npos) e = t.size();
        parts.push_back(t.substr(s, e - s));
        s = e + 1;
      }
      tok = parts;
    }
    if (tok.empty()) continue;
    const size_t line_no = lines.line_no();
    auto where_s = [&] { return "line " + std::to_string(line_no); };
    if (ncol == 0) {
      switch (tok.size()) {
        case 3: set_layout("xyz"); break;
        case 4: set_layout("xyzl"); break;
        case 6: set_layout("xyzrgb"); break;
        case 7: set_layout("xyzrgbl"); break;
        default:
          throw InputError(subject, where_s() + ": " + std::to_string(tok.size()) +
                                        " columns; expected x y z [r g b] [label] (3, 4, 6 or 7)");
      }
    }
    if (tok.size() != ncol)
      throw InputError(subject, where_s() + ": " + std::to_string(tok.size()) + " columns, expected " +
                                    std::to_string(ncol) + " like the first line");
    for (int a = 0; a < 3; ++a)
      xyz.push_back(float(detail::parse_double(tok[size_t(col_of[a])], subject, [&] { return where_s() + " column " + "xyz"[a]; })));
    if (col_of[3] >= 0)
      for (int a = 0; a < 3; ++a) {
        const double v = detail::parse_double(tok[size_t(col_of[3 + a])], subject, [&] { return where_s() + " column " + "rgb"[a]; });
        max_colour = std::max(max_colour, v);
        rgb.push_back(float(v));
      }
    if (col_of[6] >= 0) {
      auto w = [&] { return where_s() + " column label"; };
      labels.push_back(detail::to_label(detail::parse_double(tok[size_t(col_of[6])], subject, w), subject, w));
    }
  }
  PointCloud pc;
  const int64_t n = int64_t(xyz.size() / 3);
  pc.coords = Eigen::Map<Coords>(xyz.data(), n, 3);
  if (!rgb.empty()) {
    pc.rgb = Eigen::Map<Colors>(rgb.data(), n, 3);
    if (max_colour > 1.0) pc.rgb /= 255.0f;  // 0..255 integers
  }
  pc.labels = std::move(labels);
  validate(pc, subject);
  return pc;
}

PointCloud read_xyz(const std::filesystem::path& path, const std::string& columns) {
  const std::string text = read_file_text(path);
  return parse_xyz(text, path.string(), columns);
}

}  // namespace bpc::io
