// The bad-input catalogue: crafted inputs for every parser and option, through the real
// CLI on tiny generated weights (label tiny). Each case asserts the exit code (2 for bad
// input or usage, 1 for a runtime failure such as a model producing NaN), the message form
// `blendedpc: error: <subject>: <what>`, words of the message, that no output (and no
// temporary file) is left behind, and that the run stays within a time bound (timeout) and
// a memory bound (ulimit -v; under ASan, whose shadow memory needs the address space, the
// allocator's max_allocation_size_mb instead), with no sanitizer report.
#include <sys/stat.h>
#include <unistd.h>
#include <zlib.h>

#include <cmath>
#include <cstring>
#include <fstream>
#include <functional>
#include <nlohmann/json.hpp>
#include <random>

#include "blendedpc/core/fileutil.hpp"
#include "blendedpc/weights/safetensors.hpp"
#include "cli_helpers.hpp"
#include "testing/testing.hpp"

namespace fs = std::filesystem;
using namespace bpc::testing::cli;

namespace {

#if defined(__SANITIZE_ADDRESS__)
constexpr bool kAsan = true;
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
constexpr bool kAsan = true;
#else
constexpr bool kAsan = false;
#endif
#else
constexpr bool kAsan = false;
#endif

constexpr int kTimeoutS = 120;             // generous: sanitizer builds on a loaded machine
constexpr long kVirtualLimitKb = 6L << 20;  // 6 GiB of address space (OpenMP/BLAS reserve some)



void write_bytes(const fs::path& p, const std::string& bytes) {
  std::ofstream f(p, std::ios::binary);
  f.write(bytes.data(), std::streamsize(bytes.size()));
}

template <typename T>
std::string le(T v) {
  std::string s(sizeof(T), '\0');
  std::memcpy(s.data(), &v, sizeof(T));
  return s;
}

// A safetensors file from a header JSON text and a data section.
std::string safetensors(const std::string& header, const std::string& data = "") {
  return le<uint64_t>(header.size()) + header + data;
}

std::string nested(const std::string& open, const std::string& close, size_t depth) {
  std::string s;
  s.reserve(depth * (open.size() + close.size()));
  for (size_t i = 0; i < depth; ++i) s += open;
  for (size_t i = 0; i < depth; ++i) s += close;
  return s;
}

// A chair-like cloud of n points (seat, back, legs), Y up, scaled by `scale`, as ascii PLY.
std::string chair_ply(int n, double scale = 1.0) {
  std::mt19937 g(3);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::string s = "ply\nformat ascii 1.0\nelement vertex " + std::to_string(n) +
                  "\nproperty float x\nproperty float y\nproperty float z\nend_header\n";
  char buf[128];
  for (int i = 0; i < n; ++i) {
    const int part = i % 3;
    const double x = -0.25 + 0.5 * u(g), z = -0.25 + 0.5 * u(g);
    const double y = part == 0 ? 0.4 + 0.06 * u(g) : part == 1 ? 0.46 + 0.5 * u(g) : 0.4 * u(g);
    std::snprintf(buf, sizeof buf, "%.9g %.9g %.9g\n", x * scale, y * scale, (part == 1 ? -0.25 + 0.05 * u(g) : z) * scale);
    s += buf;
  }
  return s;
}
std::string chair_mask(int n) {
  std::string s;
  for (int i = 0; i < n; ++i) s += (i % 3 == 2) ? "1\n" : "0\n";
  return s;
}

const std::string kCloud =  // a valid tiny cloud (4 points)
    "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\nend_header\n"
    "0 0 0\n1 0 0\n0 1 0\n0 0 1\n";

std::string npy(const std::string& descr, const std::string& shape, const std::string& payload) {
  std::string h = "{'descr': '" + descr + "', 'fortran_order': False, 'shape': " + shape + ", }";
  h.append((64 - (10 + h.size() + 1) % 64) % 64, ' ');
  h += '\n';
  return std::string("\x93NUMPY\x01\x00", 8) + le<uint16_t>(uint16_t(h.size())) + h + payload;
}
std::string f32s(std::initializer_list<float> v) {
  std::string s;
  for (float f : v) s += le(f);
  return s;
}

// A one-member zip: method 0 (stored) or 8 (deflate, with `comp` as the compressed bytes).
std::string zip1(const std::string& name, const std::string& data, uint16_t method, uint32_t crc, uint32_t comp_size,
                 uint32_t uncomp_size) {
  std::string out = le<uint32_t>(0x04034b50) + le<uint16_t>(20) + le<uint16_t>(0) + le<uint16_t>(method) +
                    le<uint16_t>(0) + le<uint16_t>(0x21) + le(crc) + le(comp_size) + le(uncomp_size) +
                    le<uint16_t>(uint16_t(name.size())) + le<uint16_t>(0) + name + data;
  const uint32_t cd_off = uint32_t(out.size());
  std::string cd = le<uint32_t>(0x02014b50) + le<uint16_t>(0x0314) + le<uint16_t>(20) + le<uint16_t>(0) +
                   le<uint16_t>(method) + le<uint16_t>(0) + le<uint16_t>(0x21) + le(crc) + le(comp_size) +
                   le(uncomp_size) + le<uint16_t>(uint16_t(name.size())) + le<uint16_t>(0) + le<uint16_t>(0) +
                   le<uint16_t>(0) + le<uint16_t>(0) + le<uint32_t>(0) + le<uint32_t>(0) + name;
  out += cd + le<uint32_t>(0x06054b50) + le<uint16_t>(0) + le<uint16_t>(0) + le<uint16_t>(1) + le<uint16_t>(1) +
         le<uint32_t>(uint32_t(cd.size())) + le(cd_off) + le<uint16_t>(0);
  return out;
}

// A copy of a model file with `edit` applied to its config, or with every float tensor
// replaced by NaN (nan_weights).
void rewrite_model(const fs::path& from, const fs::path& to, const std::function<void(nlohmann::json&)>& edit,
                   bool nan_weights = false) {
  auto f = bpc::weights::SafeTensorsFile::open(from);
  bpc::weights::SafeTensorsWriter w;
  for (const auto& [k, v] : f->metadata())
    if (k != "config") w.set_metadata(k, v);
  nlohmann::json cfg = f->config();
  if (edit) edit(cfg);
  w.set_metadata("config", cfg.dump());
  for (const auto& name : f->names()) {
    const auto& ti = f->info(name);
    size_t n = 0;
    const uint8_t* b = f->bytes(name, &n);
    if (nan_weights && ti.dtype == bpc::weights::DType::F32) {
      std::vector<float> v(size_t(ti.numel()), std::nanf(""));
      w.add_f32(name, ti.shape, v.data());
    } else {
      w.add(name, ti.dtype, ti.shape, b);
    }
  }
  w.write(to);
}

// A models folder: links to the tiny models, less `drop`, with `replace` files.
fs::path models_copy(const fs::path& dir, const std::vector<std::string>& drop = {}) {
  fs::path m = dir / "models";
  fs::create_directories(m);
  for (const auto& e : fs::directory_iterator(tiny_models())) {
    const std::string name = e.path().filename().string();
    if (std::find(drop.begin(), drop.end(), name) != drop.end()) continue;
    fs::create_symlink(e.path(), m / name);
  }
  return m;
}

struct Case {
  std::string name;
  std::function<void(const fs::path& dir)> setup;
  std::string args;                    // {d} = the case's folder, {m} = the tiny models
  int code = 2;
  std::vector<std::string> expect;     // words the message must contain
  std::vector<std::string> no_output;  // paths (relative to {d}) that must not exist afterwards
};

std::string expand(std::string s, const fs::path& d) {
  for (size_t p; (p = s.find("{d}")) != std::string::npos;) s.replace(p, 3, d.string());
  for (size_t p; (p = s.find("{m}")) != std::string::npos;) s.replace(p, 3, tiny_models().string());
  return s;
}

std::string render_in(const std::string& file) { return "render --quiet --size 16 --in {d}/" + file + " --out {d}/o.png"; }
std::string edit_in(const std::string& file, const std::string& extra = "") {
  return "edit --quiet --in {d}/" + file + " --category chair --prompt 'shorter legs' --models {m} --out {d}/out "
         "--steps 2 --t-r 1 --upsample-steps 2 " + extra;
}

std::vector<Case> catalogue() {
  std::vector<Case> c;
  auto file = [](const std::string& name, std::string bytes) {
    return [name, bytes = std::move(bytes)](const fs::path& d) { write_bytes(d / name, bytes); };
  };
  auto both = [](std::function<void(const fs::path&)> a, std::function<void(const fs::path&)> b) {
    return [a, b](const fs::path& d) { a(d); b(d); };
  };
  const std::string ply_head = "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n";
  const std::string ply_bin_head =
      "ply\nformat binary_little_endian 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\n";
  const std::string pts_bin = f32s({0, 0, 0, 1, 1, 1});
  const std::string out_png = "o.png";

  // ---- PLY
  c.push_back({"ply_empty", file("a.ply", ""), render_in("a.ply"), 2, {"a.ply", "not a PLY"}, {out_png}});
  c.push_back({"ply_no_end_header", file("a.ply", ply_head), render_in("a.ply"), 2, {"end_header"}, {out_png}});
  c.push_back({"ply_count_lies", file("a.ply", "ply\nformat ascii 1.0\nelement vertex 1000000\nproperty float x\n"
                                                "property float y\nproperty float z\nend_header\n0 0 0\n"),
               render_in("a.ply"), 2, {"1000000"}, {out_png}});
  c.push_back({"ply_negative_count", file("a.ply", "ply\nformat ascii 1.0\nelement vertex -5\nproperty float x\nend_header\n"),
               render_in("a.ply"), 2, {"negative"}, {out_png}});
  c.push_back({"ply_nan", file("a.ply", ply_head + "end_header\n0 0 0\nnan 0 0\n1 1 1\n0 1 0\n"), render_in("a.ply"), 2,
               {"not finite"}, {out_png}});
  c.push_back({"ply_inf_binary", file("a.ply", ply_bin_head + "end_header\n" + f32s({0, 0, 0, INFINITY, 1, 1})),
               render_in("a.ply"), 2, {"not finite"}, {out_png}});
  c.push_back({"ply_truncated_binary", file("a.ply", ply_bin_head + "end_header\n" + pts_bin.substr(0, 17)),
               render_in("a.ply"), 2, {"a.ply"}, {out_png}});
  c.push_back({"ply_no_xyz", file("a.ply", "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nend_header\n0\n"),
               render_in("a.ply"), 2, {"'y'"}, {out_png}});
  c.push_back({"ply_list_count_lies",
               file("a.ply", "ply\nformat binary_little_endian 1.0\nelement vertex 2\nproperty float x\nproperty float y\n"
                             "property float z\nelement face 1\nproperty list uchar int vi\nend_header\n" + pts_bin + "\xff"),
               render_in("a.ply"), 2, {"face"}, {out_png}});
  c.push_back({"ply_unknown_format", file("a.ply", "ply\nformat binary_middle_endian 1.0\nend_header\n"), render_in("a.ply"),
               2, {"unknown format"}, {out_png}});
  c.push_back({"ply_label_1e300", file("a.ply", ply_head + "property float label\nend_header\n0 0 0 1e300\n1 0 0 0\n0 1 0 0\n0 0 1 0\n"),
               render_in("a.ply"), 2, {"label"}, {out_png}});
  // An element of 2^62 entries without properties holds no data: read in bounded time.
  c.push_back({"ply_huge_empty_element", file("a.ply", ply_bin_head + "element junk 4611686018427387904\nend_header\n" + pts_bin),
               render_in("a.ply"), 0, {}, {}});
  c.push_back({"ply_huge_element_count", file("a.ply", ply_bin_head + "element junk 4611686018427387904\nproperty uchar v\n"
                                                                         "end_header\n" + pts_bin),
               render_in("a.ply"), 2, {"junk", "4611686018427387904"}, {out_png}});
  c.push_back({"ply_duplicate_points", file("a.ply", ply_head + "end_header\n1 1 1\n1 1 1\n1 1 1\n1 1 1\n"),
               "render --quiet --size 16 --fit 0.4 --in {d}/a.ply --out {d}/o.png", 0, {}, {}});

  // ---- PCD
  const std::string pcd_head = "VERSION .7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 2\nHEIGHT 1\nPOINTS 2\n";
  c.push_back({"pcd_size_wraps", file("a.pcd", "VERSION .7\nFIELDS x y z\nSIZE 4294967300 4 4\nTYPE F F F\nWIDTH 2\n"
                                               "POINTS 2\nDATA binary\n" + pts_bin),
               render_in("a.pcd"), 2, {"4294967300", "out of range"}, {out_png}});
  {
    std::string h = "VERSION .7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1048576 1048576 1048576\nWIDTH 341\nPOINTS 341\n"
                    "DATA binary_compressed\n";
    const uint32_t usize = uint32_t(uint64_t(341) * 12 * 1048576);
    std::string body = le<uint32_t>(100) + le<uint32_t>(usize) + std::string(100, '\x1f');
    body.resize(std::max<size_t>(body.size(), 500 - h.size()), '\0');
    c.push_back({"pcd_lzf_bomb", file("a.pcd", h + body), render_in("a.pcd"), 2, {"binary_compressed"}, {out_png}});
  }
  c.push_back({"pcd_points_lie", file("a.pcd", "VERSION .7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 100000\nPOINTS 100000\n"
                                               "DATA binary\n" + pts_bin),
               render_in("a.pcd"), 2, {"100000"}, {out_png}});
  c.push_back({"pcd_no_data", file("a.pcd", pcd_head), render_in("a.pcd"), 2, {"DATA"}, {out_png}});
  c.push_back({"pcd_lzf_corrupt", file("a.pcd", pcd_head + "DATA binary_compressed\n" + le<uint32_t>(2) + le<uint32_t>(24) +
                                                    "\xe0\x05"),
               render_in("a.pcd"), 2, {"corrupt"}, {out_png}});
  c.push_back({"pcd_width_height_mismatch", file("a.pcd", "VERSION .7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 3\nHEIGHT 1\n"
                                                          "POINTS 2\nDATA ascii\n0 0 0\n1 1 1\n"),
               render_in("a.pcd"), 2, {"WIDTH"}, {out_png}});
  c.push_back({"pcd_nan", file("a.pcd", pcd_head + "DATA ascii\n0 0 0\n0 nan 0\n"), render_in("a.pcd"), 2, {"not finite"},
               {out_png}});
  c.push_back({"pcd_bad_type", file("a.pcd", "VERSION .7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F Q F\nPOINTS 1\nDATA ascii\n0 0 0\n"),
               render_in("a.pcd"), 2, {"TYPE"}, {out_png}});

  // ---- XYZ / TXT
  c.push_back({"xyz_empty", file("a.xyz", ""), render_in("a.xyz"), 2, {"a.xyz"}, {out_png}});
  c.push_back({"xyz_garbage", file("a.xyz", "zero one two\n"), render_in("a.xyz"), 2, {"a.xyz"}, {out_png}});
  c.push_back({"xyz_two_columns", file("a.txt", "0 0\n1 1\n"), render_in("a.txt"), 2, {"a.txt", "columns"}, {out_png}});
  c.push_back({"xyz_inf", file("a.xyz", "0 0 0\ninf 1 1\n"), render_in("a.xyz"), 2, {"not finite"}, {out_png}});
  c.push_back({"xyz_overflow_1e39", file("a.xyz", "0 0 0\n1e39 1 1\n"), render_in("a.xyz"), 2, {"not finite"}, {out_png}});

  // ---- NPY / NPZ
  c.push_back({"npy_bad_magic", file("a.npy", "NUMPY not really"), render_in("a.npy"), 2, {"magic"}, {out_png}});
  c.push_back({"npy_header_len_lies", file("a.npy", std::string("\x93NUMPY\x01\x00\xff\xff{'descr'", 17)), render_in("a.npy"),
               2, {"header truncated"}, {out_png}});
  c.push_back({"npy_data_truncated", file("a.npy", npy("<f4", "(100, 3)", f32s({0, 0, 0}))), render_in("a.npy"), 2,
               {"truncated"}, {out_png}});
  c.push_back({"npy_int_dtype", file("a.npy", npy("<i4", "(1, 3)", std::string(12, '\0'))), render_in("a.npy"), 2,
               {"float32 or float64"}, {out_png}});
  c.push_back({"npy_wrong_shape", file("a.npy", npy("<f4", "(3, 2)", f32s({0, 0, 0, 0, 0, 0}))), render_in("a.npy"), 2,
               {"[N,3]"}, {out_png}});
  c.push_back({"npy_huge_shape", file("a.npy", npy("<f4", "(1099511627776, 3)", "")), render_in("a.npy"), 2, {"a.npy"},
               {out_png}});
  c.push_back({"npy_nan", file("a.npy", npy("<f4", "(2, 3)", f32s({0, 0, 0, 0, NAN, 0}))), render_in("a.npy"), 2,
               {"not finite"}, {out_png}});
  c.push_back({"npy_complex_dtype", file("a.npy", npy("<c8", "(1, 3)", std::string(24, '\0'))), render_in("a.npy"), 2,
               {"not supported"}, {out_png}});
  const std::string member = npy("<f4", "(2, 3)", pts_bin);
  c.push_back({"npz_not_zip", file("a.npz", "PK but not a zip"), render_in("a.npz"), 2, {"zip"}, {out_png}});
  c.push_back({"npz_deflate_bomb", file("a.npz", zip1("pointcloud.npy", std::string(64, '\x03'), 8, 0, 64, 0xFFFFFFFEu)),
               render_in("a.npz"), 2, {"pointcloud.npy"}, {out_png}});
  c.push_back({"npz_crc_mismatch", file("a.npz", zip1("pointcloud.npy", member, 0, 0x12345678u, uint32_t(member.size()),
                                                      uint32_t(member.size()))),
               render_in("a.npz"), 2, {"CRC"}, {out_png}});
  {
    std::string z = zip1("pointcloud.npy", member, 0, 0, uint32_t(member.size()), uint32_t(member.size()));
    c.push_back({"npz_truncated", file("a.npz", z.substr(0, z.size() / 2)), render_in("a.npz"), 2, {"a.npz"}, {out_png}});
  }
  c.push_back({"npz_unknown_method", file("a.npz", zip1("pointcloud.npy", member, 12, 0, uint32_t(member.size()),
                                                        uint32_t(member.size()))),
               render_in("a.npz"), 2, {"compression method"}, {out_png}});
  const uint32_t member_crc = uint32_t(crc32(0L, reinterpret_cast<const Bytef*>(member.data()), uInt(member.size())));
  c.push_back({"npz_wrong_keys", file("a.npz", zip1("points.npy", member, 0, member_crc, uint32_t(member.size()),
                                                    uint32_t(member.size()))),
               render_in("a.npz"), 2, {"pointcloud", "points"}, {out_png}});

  // ---- OBJ
  c.push_back({"obj_index_out_of_range", file("a.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n"), render_in("a.obj"), 2,
               {"a.obj"}, {out_png}});
  c.push_back({"obj_index_zero", file("a.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n"), render_in("a.obj"), 2,
               {"index 0"}, {out_png}});
  c.push_back({"obj_relative_before_first", file("a.obj", "v 0 0 0\nf -1 -2 -3\n"), render_in("a.obj"), 2, {"relative"},
               {out_png}});
  c.push_back({"obj_nan_vertex", file("a.obj", "v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n"), render_in("a.obj"), 2, {"a.obj"},
               {out_png}});
  c.push_back({"obj_empty", file("a.obj", ""), render_in("a.obj"), 2, {"a.obj"}, {out_png}});
  c.push_back({"obj_huge_index", file("a.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 99999999999999999999\n"), render_in("a.obj"),
               2, {"a.obj"}, {out_png}});

  // ---- the kind of file
  c.push_back({"in_directory", [](const fs::path& d) { fs::create_directories(d / "dir.ply"); }, render_in("dir.ply"), 2,
               {"dir.ply", "is a directory"}, {out_png}});
  c.push_back({"in_fifo", [](const fs::path& d) { ::mkfifo((d / "f.ply").c_str(), 0600); }, render_in("f.ply"), 2,
               {"f.ply", "FIFO"}, {out_png}});
  c.push_back({"in_device", [](const fs::path& d) { fs::create_symlink("/dev/zero", d / "z.ply"); }, render_in("z.ply"), 2,
               {"z.ply", "device"}, {out_png}});
  c.push_back({"in_missing", nullptr, render_in("absent.ply"), 2, {"absent.ply", "not found"}, {out_png}});
  c.push_back({"in_unknown_extension", file("a.stl", "solid"), render_in("a.stl"), 2, {"extension"}, {out_png}});

  // ---- safetensors through info
  c.push_back({"info_deep_config", file("a.safetensors", safetensors("{\"__metadata__\":{\"config\":\"" +
                                                                         nested("[", "]", 200000) + "\"}}")),
               "info {d}/a.safetensors", 2, {"a.safetensors", "nested deeper"}, {}});
  c.push_back({"info_deep_header", file("a.safetensors", safetensors("{\"x\":" + nested("[", "]", 200000) + "}")),
               "info {d}/a.safetensors", 2, {"nested deeper"}, {}});
  c.push_back({"info_shape_wraps_f32", file("a.safetensors", safetensors(
                                                                 "{\"t\":{\"dtype\":\"F32\",\"shape\":[4611686018427387904],"
                                                                 "\"data_offsets\":[0,0]}}")),
               "info {d}/a.safetensors", 2, {"'t'", "2^64"}, {}});
  c.push_back({"info_shape_wraps_f64", file("a.safetensors", safetensors(
                                                                 "{\"t\":{\"dtype\":\"F64\",\"shape\":[2305843009213693953],"
                                                                 "\"data_offsets\":[0,8]}}",
                                                                 std::string(8, '\0'))),
               "info {d}/a.safetensors", 2, {"'t'", "needs"}, {}});
  c.push_back({"info_header_len_lies", file("a.safetensors", le<uint64_t>(1000) + "{}"), "info {d}/a.safetensors", 2,
               {"longer than the file"}, {}});
  c.push_back({"info_bad_dtype", file("a.safetensors", safetensors("{\"t\":{\"dtype\":\"F8\",\"shape\":[1],\"data_offsets\":[0,1]}}", "x")),
               "info {d}/a.safetensors", 2, {"dtype"}, {}});
  c.push_back({"info_overlap", file("a.safetensors", safetensors("{\"a\":{\"dtype\":\"U8\",\"shape\":[2],\"data_offsets\":[0,2]},"
                                                                 "\"b\":{\"dtype\":\"U8\",\"shape\":[2],\"data_offsets\":[1,3]}}",
                                                                 "xyz")),
               "info {d}/a.safetensors", 2, {"overlaps"}, {}});
  c.push_back({"info_span_outside", file("a.safetensors", safetensors("{\"a\":{\"dtype\":\"U8\",\"shape\":[9],\"data_offsets\":[0,9]}}", "x")),
               "info {d}/a.safetensors", 2, {"outside the data section"}, {}});
  c.push_back({"info_header_not_json", file("a.safetensors", safetensors("{\"a\":")), "info {d}/a.safetensors", 2,
               {"not valid JSON"}, {}});
  c.push_back({"info_config_not_object", file("a.safetensors", safetensors("{\"__metadata__\":{\"config\":\"[1,2]\"}}")),
               "info {d}/a.safetensors", 2, {"config must be a JSON object"}, {}});
  c.push_back({"info_metadata_not_string", file("a.safetensors", safetensors("{\"__metadata__\":{\"kind\":3}}")),
               "info {d}/a.safetensors", 2, {"must be a string"}, {}});
  c.push_back({"info_negative_shape", file("a.safetensors", safetensors("{\"t\":{\"dtype\":\"U8\",\"shape\":[-1],\"data_offsets\":[0,0]}}")),
               "info {d}/a.safetensors", 2, {"non-negative"}, {}});
  c.push_back({"info_empty_file", file("a.safetensors", ""), "info {d}/a.safetensors", 2, {"8-byte"}, {}});
  c.push_back({"info_fifo", [](const fs::path& d) { ::mkfifo((d / "f.safetensors").c_str(), 0600); },
               "info {d}/f.safetensors", 2, {"FIFO"}, {}});
  c.push_back({"info_directory", [](const fs::path& d) { fs::create_directories(d / "x.safetensors"); },
               "info {d}/x.safetensors", 2, {"is a directory"}, {}});

  // ---- model files through edit (tiny models; a chair the test writes, labels for the mask)
  const int n = 2048;
  auto chair = file("chair.ply", chair_ply(n));
  auto mask = file("mask.txt", chair_mask(n));
  c.push_back({"edit_config_wrong_type",
               both(both(chair, mask), [](const fs::path& d) {
                 fs::path m = models_copy(d, {"clip-vit-l14-text.safetensors"});
                 rewrite_model(tiny_models() / "clip-vit-l14-text.safetensors", m / "clip-vit-l14-text.safetensors",
                               [](nlohmann::json& c) { c["heads"] = "eight"; });
               }),
               "edit --quiet --in {d}/chair.ply --mask {d}/mask.txt --category chair --prompt 'shorter legs' --models {d}/models"
               " --out {d}/out --steps 2 --t-r 1 --upsample-steps 2",
               2, {"clip-vit-l14-text.safetensors", "heads", "expected an integer"}, {"out"}});
  c.push_back({"edit_missing_segmenter", both(chair, [](const fs::path& d) { models_copy(d, {"pointnet-seg-chair.safetensors"}); }),
               "edit --quiet --in {d}/chair.ply --category chair --prompt 'shorter legs' --models {d}/models --out {d}/out "
               "--steps 2 --t-r 1 --upsample-steps 2",
               2, {"pointnet-seg-chair.safetensors"}, {"out"}});
  c.push_back({"edit_wrong_kind_model",
               both(both(chair, mask), [](const fs::path& d) {
                 fs::path m = models_copy(d, {"inpaint-e-chair.safetensors"});
                 fs::create_symlink(tiny_models() / "pointnet-seg-chair.safetensors", m / "inpaint-e-chair.safetensors");
               }),
               "edit --quiet --in {d}/chair.ply --mask {d}/mask.txt --category chair --prompt 'shorter legs' --models {d}/models"
               " --out {d}/out --steps 2 --t-r 1 --upsample-steps 2",
               2, {"inpaint-e-chair.safetensors"}, {"out"}});
  c.push_back({"edit_nan_weights",
               both(both(chair, mask), [](const fs::path& d) {
                 fs::path m = models_copy(d, {"inpaint-e-chair.safetensors"});
                 rewrite_model(tiny_models() / "inpaint-e-chair.safetensors", m / "inpaint-e-chair.safetensors", nullptr, true);
               }),
               "edit --quiet --in {d}/chair.ply --mask {d}/mask.txt --category chair --prompt 'shorter legs' --models {d}/models"
               " --out {d}/out --steps 2 --t-r 1 --upsample-steps 2",
               1, {"NaN or Inf", "pass"}, {"out"}});
  c.push_back({"edit_guidance_extreme", both(chair, mask), edit_in("chair.ply", "--mask {d}/mask.txt --guidance -1e308"), 1,
               {"NaN or Inf"}, {"out"}});
  c.push_back({"edit_mask_1e300", both(chair, file("mask.txt", "1e300\n" + chair_mask(n - 1))),
               edit_in("chair.ply", "--mask {d}/mask.txt"), 2, {"mask.txt"}, {"out"}});
  c.push_back({"edit_mask_directory", both(chair, [](const fs::path& d) { fs::create_directories(d / "mask.txt"); }),
               edit_in("chair.ply", "--mask {d}/mask.txt"), 2, {"mask.txt", "is a directory"}, {"out"}});
  c.push_back({"edit_mask_fifo", both(chair, [](const fs::path& d) { ::mkfifo((d / "mask.txt").c_str(), 0600); }),
               edit_in("chair.ply", "--mask {d}/mask.txt"), 2, {"mask.txt", "FIFO"}, {"out"}});
  c.push_back({"edit_in_directory", [](const fs::path& d) { fs::create_directories(d / "chair.ply"); }, edit_in("chair.ply"), 2,
               {"chair.ply", "is a directory"}, {"out"}});
  c.push_back({"edit_in_fifo", [](const fs::path& d) { ::mkfifo((d / "chair.ply").c_str(), 0600); }, edit_in("chair.ply"), 2,
               {"chair.ply", "FIFO"}, {"out"}});
  c.push_back({"edit_coords_1e37", both(file("chair.ply", chair_ply(n, 1e37)), mask), edit_in("chair.ply", "--mask {d}/mask.txt"),
               2, {"overflow", "rescale"}, {"out"}});
  c.push_back({"edit_coords_1e-42", both(file("chair.ply", chair_ply(n, 1e-42)), mask),
               edit_in("chair.ply", "--mask {d}/mask.txt"), 2, {"rescale"}, {"out"}});
  {
    std::string s = "ply\nformat ascii 1.0\nelement vertex " + std::to_string(n) +
                    "\nproperty float x\nproperty float y\nproperty float z\nend_header\n";
    for (int i = 0; i < n; ++i) s += (i % 2 ? "3e38 -3e38 3e38\n" : "-3e38 3e38 -3e38\n");
    c.push_back({"edit_coords_3e38", both(file("chair.ply", s), mask), edit_in("chair.ply", "--mask {d}/mask.txt"), 2,
                 {"overflow", "rescale"}, {"out"}});
  }
  {
    std::string s = "ply\nformat ascii 1.0\nelement vertex " + std::to_string(n) +
                    "\nproperty float x\nproperty float y\nproperty float z\nend_header\n";
    for (int i = 0; i < n; ++i) s += "0.5 0.5 0.5\n";
    c.push_back({"edit_duplicate_points", both(file("chair.ply", s), mask), edit_in("chair.ply", "--mask {d}/mask.txt"), 2,
                 {"same point"}, {"out"}});
  }
  c.push_back({"edit_too_few_points", both(file("chair.ply", chair_ply(10)), mask), edit_in("chair.ply", "--mask {d}/mask.txt"),
               2, {"points"}, {"out"}});
  c.push_back({"edit_mask_wrong_count", both(chair, file("mask.txt", "0 1 0\n")), edit_in("chair.ply", "--mask {d}/mask.txt"),
               2, {"mask.txt", "values"}, {"out"}});

  // ---- usage
  c.push_back({"usage_threads_huge", file("a.ply", kCloud), "render --threads 100000 --in {d}/a.ply --out {d}/o.png", 2,
               {"--threads"}, {out_png}});
  c.push_back({"usage_threads_negative", file("a.ply", kCloud), "--threads -3 render --in {d}/a.ply --out {d}/o.png", 2,
               {"--threads"}, {out_png}});
  c.push_back({"usage_bench_steps_0", nullptr, "bench --steps 0", 2, {"--steps"}, {}});
  c.push_back({"usage_bench_edit_steps_0", nullptr, "bench --edit --steps 0", 2, {"--steps"}, {}});
  c.push_back({"usage_unknown_flag", nullptr, "info --no-such-flag x", 2, {"no-such-flag"}, {}});
  c.push_back({"usage_unknown_subcommand", nullptr, "frobnicate", 2, {"subcommand"}, {}});
  c.push_back({"usage_not_a_number", file("a.ply", kCloud), "render --size big --in {d}/a.ply --out {d}/o.png", 2, {"--size"},
               {out_png}});
  c.push_back({"render_image_too_large", file("a.ply", kCloud), "render --size 16384 --supersample 8 --in {d}/a.ply --out {d}/o.png",
               2, {"--size", "memory"}, {out_png}});
  c.push_back({"render_size_zero", file("a.ply", kCloud), "render --size 0 --in {d}/a.ply --out {d}/o.png", 2, {"--size"},
               {out_png}});

  // ---- outputs that cannot be written
  c.push_back({"out_is_directory", both(file("a.ply", kCloud), [](const fs::path& d) { fs::create_directories(d / "o.png"); }),
               "render --quiet --size 16 --in {d}/a.ply --out {d}/o.png", 2, {"o.png", "is a directory"}, {}});
  c.push_back({"out_under_a_file", both(file("a.ply", kCloud), file("f", "x")),
               "render --quiet --size 16 --in {d}/a.ply --out {d}/f/o.png", 2, {"f/o.png", "not a folder"}, {}});
  c.push_back({"out_dev_null", both(file("a.ply", kCloud), [](const fs::path& d) { fs::create_symlink("/dev/null", d / "o.png"); }),
               "render --quiet --size 16 --in {d}/a.ply --out {d}/o.png", 2, {"o.png", "device"}, {}});
  c.push_back({"out_dangling_symlink",
               both(file("a.ply", kCloud), [](const fs::path& d) { fs::create_symlink(d / "nowhere" / "x.png", d / "o.png"); }),
               "render --quiet --size 16 --in {d}/a.ply --out {d}/o.png", 2, {"o.png", "missing"}, {"nowhere"}});
  c.push_back({"out_read_only_fs", file("a.ply", kCloud), "render --quiet --size 16 --in {d}/a.ply --out /proc/bpc-test.png", 2,
               {"/proc/bpc-test.png"}, {}});
  c.push_back({"segment_out_is_directory", both(file("a.ply", chair_ply(3000)), [](const fs::path& d) { fs::create_directories(d / "s.ply"); }),
               "segment --quiet --in {d}/a.ply --category chair --models {m} --out {d}/s.ply", 2, {"s.ply"}, {}});

  // ---- prompts
  c.push_back({"edit_prompt_invalid_utf8", both(chair, mask),
               "edit --quiet --in {d}/chair.ply --mask {d}/mask.txt --category chair --prompt $'legs \\xff\\xfe\\xc3' "
               "--models {m} --out {d}/out --steps 2 --t-r 1 --upsample-steps 2",
               2, {"prompt", "UTF-8"}, {"out"}});
  return c;
}

int run_case(const Case& k, const fs::path& d, std::string* out) {
  std::string env = "ASAN_OPTIONS=detect_leaks=0:max_allocation_size_mb=3072:allocator_may_return_null=0 "
                    "UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 ";
  std::string limit = kAsan ? "" : "ulimit -v " + std::to_string(kVirtualLimitKb) + "; ";
  std::string cmd = "bash -c \"" + limit + "cd " + d.string() + " && " + env + "exec timeout " + std::to_string(kTimeoutS) +
                    " " + bin() + " " + expand(k.args, d) + " </dev/null\"";
  // The argument text may hold single quotes and $'...'; the outer bash -c uses double quotes.
  return run_command(cmd, out);
}

}  // namespace

TEST(BadInputCatalogue, EveryCaseExitsWithItsCodeAndAPlainMessage) {
  const auto cases = catalogue();
  ASSERT_GE(cases.size(), 60u);
  bpc::testing::ScratchDir root("bad-input");
  int passed = 0;
  for (const auto& k : cases) {
    SCOPED_TRACE(k.name);
    const fs::path d = root / k.name;
    fs::create_directories(d);
    if (k.setup) k.setup(d);
    std::string out;
    const int rc = run_case(k, d, &out);
    bool ok = true;
    auto check = [&](bool cond, const std::string& what) {
      if (!cond) {
        ADD_FAILURE() << k.name << ": " << what << "\n--- output:\n" << out.substr(0, 2000);
        ok = false;
      }
    };
    check(rc != 124, "timed out after " + std::to_string(kTimeoutS) + " s");
    check(rc == k.code, "exit " + std::to_string(rc) + ", expected " + std::to_string(k.code));
    check(out.find("Sanitizer") == std::string::npos && out.find("runtime error:") == std::string::npos,
          "sanitizer report");
    if (k.code != 0) {
      check(out.find("blendedpc: error: ") != std::string::npos, "no 'blendedpc: error: ' prefix");
      check(out.find("json.exception") == std::string::npos && out.find("filesystem error") == std::string::npos,
            "a raw library message");
      for (const auto& w : k.expect) check(out.find(w) != std::string::npos, "message lacks '" + w + "'");
      for (const auto& p : k.no_output) check(!fs::exists(fs::symlink_status(d / p)), "left " + p + " behind");
      for (const auto& e : fs::recursive_directory_iterator(d, fs::directory_options::skip_permission_denied))
        check(e.path().filename().string().find(".tmp-") == std::string::npos, "left a temporary " + e.path().string());
    }
    if (ok) ++passed;
  }
  std::printf("[ catalogue ] %d of %zu bad inputs handled as specified\n", passed, cases.size());
}

// A write that does not fit (ulimit -f: the file-size limit, as a full disk) fails with
// a clear message, exit 1, and leaves neither the output nor a temporary file.
TEST(BadInputCatalogue, WriteBeyondTheFileSizeLimitFailsCleanly) {
  bpc::testing::ScratchDir d("disk-full");
  write_bytes(d / "a.ply", chair_ply(3000));
  struct Run {
    std::string args, out;
  };
  const std::vector<Run> runs = {
      {"render --quiet --size 256 --in " + (d / "a.ply").string() + " --out " + (d / "o.png").string(), "o.png"},
      {"segment --quiet --in " + (d / "a.ply").string() + " --category chair --models " + tiny_models().string() +
           " --out " + (d / "s.ply").string(),
       "s.ply"}};
  for (const auto& r : runs) {
    std::string out;
    const int rc = run_command("bash -c 'ulimit -f 4; exec " + bin() + " " + r.args + "'", &out);
    EXPECT_EQ(rc, 1) << r.args << "\n" << out;
    EXPECT_NE(out.find("blendedpc: error: "), std::string::npos) << out;
    EXPECT_NE(out.find(r.out), std::string::npos) << out;
    EXPECT_NE(out.find("file-size limit"), std::string::npos) << out;
    EXPECT_FALSE(fs::exists(d / r.out)) << r.out;
    for (const auto& e : fs::directory_iterator(d.path()))
      EXPECT_EQ(e.path().filename().string().find(".tmp-"), std::string::npos) << e.path();
  }
}
