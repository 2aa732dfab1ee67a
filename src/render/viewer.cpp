#include "blendedpc/render/viewer.hpp"

#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <nlohmann/json.hpp>
#include <regex>

#include "blendedpc/core/error.hpp"
#include "blendedpc/core/fileutil.hpp"
#include "blendedpc/geometry/frames.hpp"
#include "blendedpc/io/read.hpp"
#include "blendedpc/render/render.hpp"
#include "embed/viewer_template.hpp"

namespace bpc::render {

namespace fs = std::filesystem;

namespace {

constexpr float kFitRadius = 0.4f;  // ShapeTalk's scale, as the edit's PNG renders

std::string base64(const void* data, size_t n) {
  static const char* k = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  const auto* p = static_cast<const uint8_t*>(data);
  std::string s;
  s.reserve((n + 2) / 3 * 4);
  for (size_t i = 0; i < n; i += 3) {
    const uint32_t v = uint32_t(p[i]) << 16 | (i + 1 < n ? uint32_t(p[i + 1]) << 8 : 0) | (i + 2 < n ? p[i + 2] : 0);
    s += k[v >> 18 & 63];
    s += k[v >> 12 & 63];
    s += i + 1 < n ? k[v >> 6 & 63] : '=';
    s += i + 2 < n ? k[v & 63] : '=';
  }
  return s;
}

io::Coords to_pointe(const io::Coords& c, const std::string& up) {
  return up == "z" ? c : geometry::shapetalk_to_pointe(c);
}

// The index of each point of `pts` in `input`: i itself for the first
// input.rows() points when `pts` has at least that many (the model's points keep
// their index), else that of the nearest of `pts`'s first rows (upsampled points:
// their nearest base point). Brute force: N x M with N <= 4096 is fast enough.
std::vector<int32_t> source_index(const io::Coords& pts, const io::Coords& input) {
  const Eigen::Index n = input.rows(), m = pts.rows();
  std::vector<int32_t> src(size_t(m), 0);
  const bool paired = m >= n;
  const io::Coords& ref = paired ? pts : input;  // nearest among the base points, or the input itself
  for (Eigen::Index j = 0; j < m; ++j) {
    if (paired && j < n) {
      src[size_t(j)] = int32_t(j);
      continue;
    }
    float best = std::numeric_limits<float>::infinity();
    int32_t bi = 0;
    for (Eigen::Index i = 0; i < n; ++i) {
      const float d = (ref.row(i) - pts.row(j)).squaredNorm();
      if (d < best) {
        best = d;
        bi = int32_t(i);
      }
    }
    src[size_t(j)] = bi;
  }
  return src;
}

nlohmann::json cloud_json(const io::Coords& pointe, const Fit& fit, const io::Coords* input) {
  io::Coords p = pointe;
  apply_fit(p, fit);
  std::vector<float> pos(size_t(p.rows()) * 3);
  std::vector<uint8_t> col(pos.size());
  for (Eigen::Index i = 0; i < p.rows(); ++i) {
    const Eigen::Vector3f v = p.row(i).transpose();
    const Eigen::Vector3f c = blendedpc_color(v);
    for (int k = 0; k < 3; ++k) {
      pos[size_t(i) * 3 + k] = v[k];
      col[size_t(i) * 3 + k] = uint8_t(std::lround(std::clamp(c[k], 0.f, 1.f) * 255.f));
    }
  }
  nlohmann::json j;
  j["n"] = p.rows();
  j["pos"] = base64(pos.data(), pos.size() * sizeof(float));  // little-endian float32 (x86, ARM)
  j["col"] = base64(col.data(), col.size());
  if (input) {
    const auto src = source_index(pointe, *input);
    j["src"] = base64(src.data(), src.size() * sizeof(int32_t));
  }
  return j;
}

std::string read_text(const fs::path& p) {
  try {
    return read_file_text(p);
  } catch (const InputError&) {
    throw;
  } catch (const std::exception& e) {
    throw InputError(p.string(), std::string("cannot read: ") + e.what());
  }
}

// The template with each marker replaced, in one pass over the template (so that
// inserted text is never searched for markers). Every marker must occur.
std::string fill_template(const std::string& t, const std::vector<std::pair<std::string, const std::string*>>& subs) {
  std::string out;
  std::vector<bool> seen(subs.size(), false);
  size_t i = 0;
  while (i < t.size()) {
    size_t best = std::string::npos, which = 0;
    for (size_t k = 0; k < subs.size(); ++k) {
      const size_t at = t.find(subs[k].first, i);
      if (at < best) {
        best = at;
        which = k;
      }
    }
    if (best == std::string::npos) {
      out.append(t, i, std::string::npos);
      break;
    }
    out.append(t, i, best - i);
    out += *subs[which].second;
    seen[which] = true;
    i = best + subs[which].first.size();
  }
  for (size_t k = 0; k < subs.size(); ++k)
    if (!seen[k]) throw Error("viewer template", "has no " + subs[k].first);
  return out;
}

}  // namespace

EditView load_edit_folder(const fs::path& dir) {
  if (!fs::is_directory(dir)) throw InputError(dir.string(), "not a folder (expected an edit's output folder)");
  EditView v;
  v.name = dir.filename().string();
  if (v.name.empty() || v.name == ".") v.name = fs::absolute(dir).lexically_normal().parent_path().filename().string();
  const fs::path out = dir / "output.ply";
  if (!fs::exists(out)) throw InputError(dir.string(), "has no output.ply (expected an edit's output folder)");
  v.output = io::read_point_cloud(out);
  // input_<N>.ply: the model's points (the largest N when there are several)
  fs::path input;
  int best = -1;
  for (const auto& e : fs::directory_iterator(dir)) {
    static const std::regex re("input_([0-9]{1,6})\\.ply");
    std::smatch m;
    const std::string f = e.path().filename().string();
    if (std::regex_match(f, m, re) && std::stoi(m[1]) > best) {
      best = std::stoi(m[1]);
      input = e.path();
    }
  }
  if (input.empty()) throw InputError(dir.string(), "has no input_<N>.ply (the model's input points)");
  v.input = io::read_point_cloud(input);
  if (fs::exists(dir / "copy.ply")) v.copy = io::read_point_cloud(dir / "copy.ply");
  if (fs::exists(dir / "masked.ply")) {
    io::PointCloud masked = io::read_point_cloud(dir / "masked.ply");
    if (masked.size() != v.input.size())
      throw InputError((dir / "masked.ply").string(), "has " + std::to_string(masked.size()) + " points; expected " +
                                                          std::to_string(v.input.size()) + " as " + input.filename().string());
    if (masked.has_labels()) v.edited = masked.labels;
  }
  if (fs::exists(dir / "metadata.json")) {
    v.metadata_json = read_text(dir / "metadata.json");
    nlohmann::json meta;
    try {
      meta = nlohmann::json::parse(v.metadata_json);
    } catch (const std::exception& e) {
      throw InputError((dir / "metadata.json").string(), std::string("not valid JSON: ") + e.what());
    }
    if (!meta.is_object()) throw InputError((dir / "metadata.json").string(), "expected a JSON object");
    if (meta.contains("frame") && meta["frame"].is_string() && meta["frame"].get<std::string>().rfind("Z up", 0) == 0)
      v.up = "z";
  }
  return v;
}

std::vector<fs::path> edit_folders(const fs::path& dir) {
  if (!fs::is_directory(dir)) throw InputError(dir.string(), "not a folder (expected an edit's output folder or its parent)");
  if (fs::exists(dir / "output.ply")) return {dir};
  std::vector<fs::path> r;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.is_directory() && fs::exists(e.path() / "output.ply")) r.push_back(e.path());
  std::sort(r.begin(), r.end());
  if (r.empty()) throw InputError(dir.string(), "holds no output.ply, nor any sub-folder with one (expected edit output folders)");
  return r;
}

fs::path find_three_js(const ViewerOptions& o) {
  fs::path dir = o.three_dir;
  if (dir.empty()) {
    const char* e = std::getenv("BLENDEDPC_THREE_JS_DIR");
    dir = e && *e ? fs::path(e) : fs::path("/usr/share/javascript/three");
  }
  for (const char* f : {"three.min.js", "examples/js/controls/OrbitControls.js"})
    if (!fs::exists(dir / f))
      throw InputError((dir / f).string(), "not found: the viewer inlines three.js from Debian's libjs-three "
                                           "(install it with: apt-get install libjs-three)");
  return dir;
}

std::string viewer_html(const std::vector<EditView>& edits, const ViewerOptions& o) {
  if (edits.empty()) throw InputError("viewer", "no edits to show");
  const fs::path three = find_three_js(o);
  nlohmann::json entries = nlohmann::json::array();
  for (const auto& v : edits) {
    const std::string subject = v.name.empty() ? "viewer" : v.name;
    if (v.input.size() == 0) throw InputError(subject, "no input points");
    if (v.output.size() == 0) throw InputError(subject, "no output points");
    if (v.up != "y" && v.up != "z") throw InputError(subject, "up axis must be y or z, got '" + v.up + "'");
    if (!v.edited.empty() && int64_t(v.edited.size()) != v.input.size())
      throw InputError(subject, "edited flags (" + std::to_string(v.edited.size()) + ") do not match the " +
                                    std::to_string(v.input.size()) + " input points");
    const io::Coords in = to_pointe(v.input.coords, v.up);
    const Fit fit = fit_to_radius(in, kFitRadius);
    nlohmann::json e;
    e["name"] = v.name;
    e["meta"] = nlohmann::json::object();
    if (!v.metadata_json.empty()) {
      try {
        e["meta"] = nlohmann::json::parse(v.metadata_json);
      } catch (const std::exception& ex) {
        throw InputError(subject, std::string("metadata is not valid JSON: ") + ex.what());
      }
    }
    e["input"] = cloud_json(in, fit, nullptr);
    e["output"] = cloud_json(to_pointe(v.output.coords, v.up), fit, &in);
    if (v.copy.size() > 0) e["copy"] = cloud_json(to_pointe(v.copy.coords, v.up), fit, &in);
    if (!v.edited.empty()) {
      std::vector<uint8_t> flags(v.edited.size());
      for (size_t i = 0; i < flags.size(); ++i) flags[i] = v.edited[i] == 1;
      e["edited"] = base64(flags.data(), flags.size());
    }
    if (!v.part_labels.empty()) {
      if (int64_t(v.part_labels.size()) != v.input.size())
        throw InputError(subject, "part labels (" + std::to_string(v.part_labels.size()) + ") do not match the " +
                                      std::to_string(v.input.size()) + " input points");
      std::vector<uint8_t> labels(v.part_labels.size());
      for (size_t i = 0; i < labels.size(); ++i) {
        if (v.part_labels[i] < 0 || v.part_labels[i] > 255) throw InputError(subject, "part label outside 0..255");
        labels[i] = uint8_t(v.part_labels[i]);
      }
      e["parts"] = base64(labels.data(), labels.size());
      e["part_names"] = v.part_names;
    }
    entries.push_back(std::move(e));
  }
  nlohmann::json data;
  data["entries"] = std::move(entries);
  // Inside <script>: "</" must not appear, so every '<' of the JSON is escaped (still the same JSON).
  std::string json = data.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace), safe;
  safe.reserve(json.size());
  for (char c : json) {
    if (c == '<') safe += "\\u003c";
    else safe += c;
  }
  std::string three_js = read_text(three / "three.min.js");
  std::string orbit_js = read_text(three / "examples/js/controls/OrbitControls.js");
  for (const std::string* js : {&three_js, &orbit_js})
    if (js->find("</script") != std::string::npos) throw Error(three.string(), "a script contains '</script' and cannot be inlined");

  const std::string tmpl(reinterpret_cast<const char*>(viewer_template), viewer_template_size);
  std::string title;
  for (char c : o.title) {  // HTML text
    if (c == '<') title += "&lt;";
    else if (c == '>') title += "&gt;";
    else if (c == '&') title += "&amp;";
    else title += c;
  }
  const std::string page = fill_template(
      tmpl, {{"@@TITLE@@", &title}, {"@@DATA@@", &safe}, {"/*@@THREE_JS@@*/", &three_js}, {"/*@@ORBIT_JS@@*/", &orbit_js}});
  return page;
}

void write_viewer_html(const fs::path& out, const std::vector<EditView>& edits, const ViewerOptions& o) {
  write_text_atomically(out, viewer_html(edits, o));
}

void write_viewer_html_from_folders(const fs::path& out, const std::vector<fs::path>& dirs, const ViewerOptions& o) {
  std::vector<EditView> edits;
  for (const auto& d : dirs)
    for (const auto& f : edit_folders(d)) edits.push_back(load_edit_folder(f));
  write_viewer_html(out, edits, o);
}

}  // namespace bpc::render
