// NPY/NPZ point clouds: ShapeTalk (`pointcloud`) and Point-E (`coords` + R,G,B) layouts.
#include <algorithm>

#include "blendedpc/core/error.hpp"
#include "blendedpc/core/fileutil.hpp"
#include "blendedpc/io/npy.hpp"
#include "blendedpc/io/zip.hpp"

namespace bpc::io {
namespace {

// [N,3] or [N,>=6] (columns 3..5 = RGB, divided by 255 when any exceeds 1).
PointCloud cloud_from_array(const NpyArray& a, const std::string& subject, const std::string& key) {
  if (a.shape.size() != 2 || (a.shape[1] != 3 && a.shape[1] < 6))
    throw InputError(subject, "array '" + key + "': expected shape [N,3] or [N,6+], got " +
                                  std::to_string(a.shape.size()) + "-d array" +
                                  (a.shape.size() == 2 ? " [" + std::to_string(a.shape[0]) + "," +
                                                             std::to_string(a.shape[1]) + "]"
                                                       : ""));
  if (a.descr.size() < 2 || a.descr[1] != 'f')
    throw InputError(subject, "array '" + key + "': expected float32 or float64, got dtype " + a.descr);
  const int64_t n = a.shape[0], c = a.shape[1];
  PointCloud pc;
  pc.coords.resize(n, 3);
  for (int64_t i = 0; i < n; ++i)
    for (int k = 0; k < 3; ++k) pc.coords(i, k) = float(a.values[i * c + k]);
  if (c >= 6) {
    pc.rgb.resize(n, 3);
    double mx = 0;
    for (int64_t i = 0; i < n; ++i)
      for (int k = 0; k < 3; ++k) mx = std::max(mx, a.values[i * c + 3 + k]);
    const double s = mx > 1.0 ? 1.0 / 255.0 : 1.0;
    for (int64_t i = 0; i < n; ++i)
      for (int k = 0; k < 3; ++k) pc.rgb(i, k) = float(a.values[i * c + 3 + k] * s);
  }
  return pc;
}

}  // namespace

namespace {
// True for a member whose dtype is text or objects ('<U4', '|S8', '|O'): such
// arrays (names, labels as strings) sit beside the clouds in some NPZ files and
// are skipped, not a reason to reject the file.
bool is_text_or_object_array(const std::vector<uint8_t>& npy) {
  const size_t n = std::min<size_t>(npy.size(), 512);
  const std::string head(npy.begin(), npy.begin() + std::ptrdiff_t(n));
  const size_t at = head.find("'descr':");
  if (at == std::string::npos) return false;
  const size_t q = head.find('\'', at + 8);
  if (q == std::string::npos || q + 2 >= head.size()) return false;
  const char kind = head[q + 2];  // after the byte-order character
  return kind == 'U' || kind == 'S' || kind == 'O' || kind == 'a';
}
}  // namespace

std::map<std::string, NpyArray> read_npz_arrays(const std::filesystem::path& path) {
  const std::string subject = path.string();
  const std::vector<uint8_t> bytes = read_file_bytes(path);
  std::map<std::string, NpyArray> arrays;
  for (const ZipMember& m : read_zip(bytes, subject)) {
    std::string key = m.name;
    if (key.size() > 4 && key.compare(key.size() - 4, 4, ".npy") == 0) key.resize(key.size() - 4);
    if (is_text_or_object_array(m.data)) continue;
    arrays[key] = parse_npy(m.data, subject + ":" + m.name);
  }
  return arrays;
}

PointCloud read_npy(const std::filesystem::path& path) {
  const std::string subject = path.string();
  const std::vector<uint8_t> bytes = read_file_bytes(path);
  PointCloud pc = cloud_from_array(parse_npy(bytes, subject), subject, "array");
  validate(pc, subject);
  return pc;
}

PointCloud read_npz(const std::filesystem::path& path) {
  const std::string subject = path.string();
  const auto arrays = read_npz_arrays(path);
  PointCloud pc;
  if (auto it = arrays.find("pointcloud"); it != arrays.end()) {  // ShapeTalk
    pc = cloud_from_array(it->second, subject, "pointcloud");
  } else if (auto jt = arrays.find("coords"); jt != arrays.end()) {  // Point-E PointCloud.save
    pc = cloud_from_array(jt->second, subject, "coords");
    const int64_t n = pc.size();
    const char* names[3] = {"R", "G", "B"};
    bool all = true;
    for (const char* ch : names) all = all && arrays.count(ch);
    if (all) {
      pc.rgb.resize(n, 3);
      for (int k = 0; k < 3; ++k) {
        const NpyArray& a = arrays.at(names[k]);
        if (a.shape.size() != 1 || a.shape[0] != n)
          throw InputError(subject, std::string("channel '") + names[k] + "': expected shape [" +
                                        std::to_string(n) + "] like coords");
        for (int64_t i = 0; i < n; ++i) pc.rgb(i, k) = float(a.values[i]);
      }
    }
  } else {
    std::string keys;
    for (const auto& [k, v] : arrays) keys += (keys.empty() ? "" : ", ") + k;
    throw InputError(subject, "npz has no 'pointcloud' (ShapeTalk) or 'coords' (Point-E) array; keys: [" +
                                  keys + "]");
  }
  validate(pc, subject);
  return pc;
}

namespace {

std::vector<uint8_t> coords_npy(const PointCloud& cloud, bool float64, bool with_rgb) {
  const int64_t n = cloud.size();
  const int64_t c = with_rgb ? 6 : 3;
  if (float64) {
    std::vector<double> v(size_t(n * c));
    for (int64_t i = 0; i < n; ++i)
      for (int k = 0; k < c; ++k) v[i * c + k] = k < 3 ? cloud.coords(i, k) : cloud.rgb(i, k - 3);
    return encode_npy_f64(v.data(), {n, c});
  }
  std::vector<float> v(size_t(n * c));
  for (int64_t i = 0; i < n; ++i)
    for (int k = 0; k < c; ++k) v[i * c + k] = k < 3 ? cloud.coords(i, k) : cloud.rgb(i, k - 3);
  return encode_npy_f32(v.data(), {n, c});
}

}  // namespace

void write_npy(const std::filesystem::path& path, const PointCloud& cloud, bool float64) {
  validate(cloud, path.string());
  const auto bytes = coords_npy(cloud, float64, cloud.has_rgb());  // [N,6] with rgb 0..1
  write_file_atomically(path, bytes.data(), bytes.size());
}

void write_npz_shapetalk(const std::filesystem::path& path, const PointCloud& cloud, bool float64) {
  validate(cloud, path.string());
  std::vector<ZipMember> members(1);
  members[0].name = "pointcloud.npy";
  members[0].data = coords_npy(cloud, float64, false);
  const auto bytes = write_zip_stored(members);
  write_file_atomically(path, bytes.data(), bytes.size());
}

}  // namespace bpc::io
