// Inputs that once hurt the readers (stack overflow, memory bombs, hangs, wrapping size
// checks, numbers that break arithmetic): each now fails fast with an InputError naming
// the file, or reads in bounded time. test.sh also runs this suite under ASan+UBSan.
#include <sys/stat.h>
#include <unistd.h>
#include <zlib.h>

#include <chrono>
#include <fstream>
#include <cmath>
#include <cstring>

#include "blendedpc/core/fileutil.hpp"
#include "blendedpc/core/json.hpp"
#include "blendedpc/geometry/frames.hpp"
#include "blendedpc/io/pcd.hpp"
#include "blendedpc/io/ply.hpp"
#include "blendedpc/io/point_values.hpp"
#include "blendedpc/io/read.hpp"
#include "blendedpc/io/zip.hpp"
#include "io_test_util.hpp"
#include "testing/testing.hpp"

namespace fs = std::filesystem;
namespace geometry = bpc::geometry;
namespace io = bpc::io;
using bpc::testing::contains;
using bpc::testing::error_message;

namespace {

std::span<const uint8_t> span_of(const std::string& s) { return {reinterpret_cast<const uint8_t*>(s.data()), s.size()}; }

template <typename T>
std::string le(T v) {
  std::string s(sizeof(T), '\0');
  std::memcpy(s.data(), &v, sizeof(T));
  return s;
}

const std::string kBinHead =
    "ply\nformat binary_little_endian 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\n";
std::string two_points() { return le(0.f) + le(0.f) + le(0.f) + le(1.f) + le(2.f) + le(3.f); }

// A one-member zip of raw-deflate data with the sizes the caller declares.
std::string zip_deflate(const std::string& name, const std::string& comp, uint32_t crc, uint32_t uncomp) {
  std::string out = le<uint32_t>(0x04034b50) + le<uint16_t>(20) + le<uint16_t>(0) + le<uint16_t>(8) + le<uint16_t>(0) +
                    le<uint16_t>(0x21) + le(crc) + le(uint32_t(comp.size())) + le(uncomp) +
                    le<uint16_t>(uint16_t(name.size())) + le<uint16_t>(0) + name + comp;
  const uint32_t cd_off = uint32_t(out.size());
  std::string cd = le<uint32_t>(0x02014b50) + le<uint16_t>(0x0314) + le<uint16_t>(20) + le<uint16_t>(0) + le<uint16_t>(8) +
                   le<uint16_t>(0) + le<uint16_t>(0x21) + le(crc) + le(uint32_t(comp.size())) + le(uncomp) +
                   le<uint16_t>(uint16_t(name.size())) + le<uint16_t>(0) + le<uint16_t>(0) + le<uint16_t>(0) +
                   le<uint16_t>(0) + le<uint32_t>(0) + le<uint32_t>(0) + name;
  return out + cd + le<uint32_t>(0x06054b50) + le<uint16_t>(0) + le<uint16_t>(0) + le<uint16_t>(1) + le<uint16_t>(1) +
         le(uint32_t(cd.size())) + le(cd_off) + le<uint16_t>(0);
}

std::string raw_deflate(const std::string& data) {
  z_stream zs{};
  deflateInit2(&zs, 9, Z_DEFLATED, -15, 9, Z_DEFAULT_STRATEGY);
  std::string out(deflateBound(&zs, uLong(data.size())), '\0');
  zs.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(data.data()));
  zs.avail_in = uInt(data.size());
  zs.next_out = reinterpret_cast<Bytef*>(out.data());
  zs.avail_out = uInt(out.size());
  deflate(&zs, Z_FINISH);
  out.resize(zs.total_out);
  deflateEnd(&zs);
  return out;
}

}  // namespace

// ---- PLY: an element of 2^62 entries without properties used to loop until killed.
TEST(Hardening, PlyHugeElementWithoutPropertiesReadsInBoundedTime) {
  const std::string f = kBinHead + "element junk 4611686018427387904\nend_header\n" + two_points();
  const auto t0 = std::chrono::steady_clock::now();
  const io::PointCloud pc = io::parse_ply(span_of(f), "junk.ply");
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 5.0);
  ASSERT_EQ(pc.size(), 2);
  EXPECT_EQ(pc.coords(1, 2), 3.f);
}

TEST(Hardening, PlyElementCountBeyondTheBytesIsRejectedForEveryElement) {
  const std::string f = kBinHead + "element junk 4611686018427387904\nproperty uchar v\nend_header\n" + two_points();
  const std::string msg = error_message([&] { io::parse_ply(span_of(f), "junk.ply"); });
  EXPECT_TRUE(contains(msg, "junk.ply") && contains(msg, "element junk") && contains(msg, "4611686018427387904")) << msg;
}

// ---- PCD: SIZE 4294967300 used to be narrowed to 4; COUNT likewise.
TEST(Hardening, PcdSizeAndCountAreRangeCheckedBeforeNarrowing) {
  const std::string pts = two_points();
  for (const std::string& line : {std::string("SIZE 4294967300 4 4\nTYPE F F F\n"),
                                  std::string("SIZE 4 4 4\nTYPE F F F\nCOUNT 4294967297 1 1\n"),
                                  std::string("SIZE -4 4 4\nTYPE F F F\n")}) {
    const std::string f = "VERSION .7\nFIELDS x y z\n" + line + "WIDTH 2\nPOINTS 2\nDATA binary\n" + pts;
    const std::string msg = error_message([&] { io::parse_pcd(span_of(f), "s.pcd"); });
    EXPECT_TRUE(contains(msg, "s.pcd") && contains(msg, "out of range")) << line << ": " << msg;
  }
}

// ---- PCD/LZF: a 500-byte file declaring 4 GB used to allocate it before reading a byte.
TEST(Hardening, LzfDeclaredSizeBeyondWhatTheInputCanHoldIsRefusedFirst) {
  const std::string comp(100, '\x1f');
  const std::string msg = error_message([&] { io::lzf_decompress(span_of(comp), size_t(4290772992u), "bomb.pcd"); });
  EXPECT_TRUE(contains(msg, "bomb.pcd") && contains(msg, "4290772992")) << msg;
  const std::string h = "VERSION .7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1048576 1048576 1048576\nWIDTH 341\n"
                        "POINTS 341\nDATA binary_compressed\n";
  std::string f = h + le<uint32_t>(100) + le<uint32_t>(uint32_t(uint64_t(341) * 12 * 1048576)) + comp;
  f.resize(500, '\0');
  const std::string m2 = error_message([&] { io::parse_pcd(span_of(f), "bomb.pcd"); });
  EXPECT_TRUE(contains(m2, "bomb.pcd") && contains(m2, "binary_compressed")) << m2;
}

// The decoder grows its buffer as it goes: literals then an overlapping back reference.
TEST(Hardening, LzfDecodesLiteralsAndOverlappingBackReferences) {
  // literal run "ab" (ctrl 1), then length 4 (ctrl (4 - 2) << 5) at distance 2 (low byte 1)
  const std::string s = std::string("\x01" "ab", 3) + std::string("\x40\x01", 2);
  const auto out = io::lzf_decompress(span_of(s), 6, "t.pcd");
  EXPECT_EQ(std::string(out.begin(), out.end()), "ababab");
  // 10000 zeros from one literal and back references of 264 bytes each.
  std::string z = std::string("\x00\x00", 2);
  size_t n = 1;
  while (n + 264 <= 10000) { z += std::string("\xe0\xff\x00", 3); n += 264; }
  const auto zeros = io::lzf_decompress(span_of(z), n, "t.pcd");
  ASSERT_EQ(zeros.size(), n);
  for (auto b : zeros) ASSERT_EQ(b, 0);
  EXPECT_FALSE(error_message([&] { io::lzf_decompress(span_of(z), n + 1, "t.pcd"); }).empty());
}

// ---- NPZ: a deflate member declaring 0xFFFFFFFE bytes used to allocate 4 GB.
TEST(Hardening, DeflateMemberDeclaringMoreThanDeflateCanHoldIsRefused) {
  const std::string z = zip_deflate("pointcloud.npy", std::string(64, '\x03'), 0, 0xFFFFFFFEu);
  const std::string msg = error_message([&] { io::read_zip(span_of(z), "bomb.npz"); });
  EXPECT_TRUE(contains(msg, "bomb.npz") && contains(msg, "pointcloud.npy") && contains(msg, "4294967294")) << msg;
}

TEST(Hardening, DeflateOutputGrowsToTheDeclaredSizeAndStopsThere) {
  const std::string data(300000, 'z');  // compresses ~1000:1, beyond the first buffer
  const std::string comp = raw_deflate(data);
  const uint32_t crc = uint32_t(crc32(0L, reinterpret_cast<const Bytef*>(data.data()), uInt(data.size())));
  const auto members = io::read_zip(span_of(zip_deflate("m.npy", comp, crc, uint32_t(data.size()))), "ok.npz");
  ASSERT_EQ(members.size(), 1u);
  EXPECT_EQ(members[0].data.size(), data.size());
  EXPECT_TRUE(std::equal(data.begin(), data.end(), members[0].data.begin()));
  // The same stream declared shorter or longer than it is: corrupt, not a bigger buffer.
  for (uint32_t declared : {uint32_t(data.size() - 1), uint32_t(data.size() + 1)}) {
    const std::string msg = error_message([&] { io::read_zip(span_of(zip_deflate("m.npy", comp, crc, declared)), "x.npz"); });
    EXPECT_TRUE(contains(msg, "x.npz") && contains(msg, "deflate")) << declared << ": " << msg;
  }
}

// ---- Non-regular files are refused by type before opening (a FIFO used to block).
TEST(Hardening, DirectoriesFifosAndDevicesAreRefusedByType) {
  bpc::testing::ScratchDir d("hardening-kinds");
  fs::create_directories(d / "dir.ply");
  ASSERT_EQ(::mkfifo((d / "fifo.ply").c_str(), 0600), 0);
  fs::create_symlink("/dev/zero", d / "zero.ply");
  fs::create_symlink(d / "absent.ply", d / "dangling.ply");
  const std::pair<const char*, const char*> cases[] = {{"dir.ply", "is a directory"}, {"fifo.ply", "FIFO"},
                                                       {"zero.ply", "device"}, {"dangling.ply", "missing file"},
                                                       {"absent.ply", "not found"}};
  for (const auto& [name, words] : cases) {
    const fs::path p = d / name;
    for (const std::string& msg : {error_message([&] { io::read_point_cloud(p); }),
                                   error_message([&] { bpc::read_file_bytes(p); }),
                                   error_message([&] { bpc::sha256_file(p); })})
      EXPECT_TRUE(contains(msg, name) && contains(msg, words)) << name << ": " << msg;
  }
  const std::string big = error_message([&] { bpc::read_file_bytes(d / "dir.ply" / ".." / "dir.ply", 10); });
  EXPECT_TRUE(contains(big, "is a directory")) << big;
  io::test::write_bytes(d / "eleven", std::string(11, 'x'));
  const std::string over = error_message([&] { bpc::read_file_bytes(d / "eleven", 10); });
  EXPECT_TRUE(contains(over, "exceeds the limit")) << over;
}

// ---- Outputs: a directory, a path under a file, a device, a dangling link are refused
// in plain words; a link to a regular file is written through.
TEST(Hardening, UnusableOutputPathsAreRefusedInPlainWords) {
  bpc::testing::ScratchDir d("hardening-out");
  fs::create_directories(d / "dir.ply");
  io::test::write_bytes(d / "file", std::string("x"));
  fs::create_symlink("/dev/null", d / "null.ply");
  fs::create_symlink(d / "nowhere" / "x.ply", d / "dangling.ply");
  const std::pair<fs::path, const char*> cases[] = {{d / "dir.ply", "is a directory"},
                                                    {d / "file" / "x.ply", "not a folder"},
                                                    {d / "file" / "sub" / "x.ply", "not a folder"},
                                                    {d / "null.ply", "device"},
                                                    {d / "dangling.ply", "missing file"}};
  for (const auto& [p, words] : cases) {
    const std::string msg = error_message([&] { bpc::write_text_atomically(p, "data"); });
    EXPECT_TRUE(contains(msg, p.string()) && contains(msg, words)) << p << ": " << msg;
  }
  EXPECT_FALSE(fs::exists(d / "nowhere"));
  io::test::write_bytes(d / "target.txt", std::string("old"));
  fs::create_symlink(d / "target.txt", d / "link.txt");
  bpc::write_text_atomically(d / "link.txt", "new");
  EXPECT_TRUE(fs::is_symlink(d / "link.txt"));
  EXPECT_EQ(bpc::read_file_text(d / "target.txt"), "new");
  for (const auto& e : fs::directory_iterator(d.path()))
    EXPECT_EQ(e.path().filename().string().find(".tmp-"), std::string::npos) << e.path();
}

// ---- Per-point integers: 1e300 used to be converted to an integer with UB.
TEST(Hardening, PointValuesAreRangeCheckedInDouble) {
  EXPECT_EQ(io::parse_point_ints("0 1\n1e0\t1.0\r\n0x1\n", "m.txt", "mask value", {0, 1}),
            (std::vector<int64_t>{0, 1, 1, 1, 1}));
  EXPECT_EQ(io::parse_point_ints("-2147483648 2147483647", "l.txt", "label"),
            (std::vector<int64_t>{-2147483648LL, 2147483647LL}));
  const std::pair<const char*, const char*> bad[] = {{"0\n1e300\n", "line 2: mask value '1e300' is out of range"},
                                                     {"2", "out of range (0 .. 1)"},
                                                     {"-1e19", "out of range"},
                                                     {"1.5", "'1.5' is not an integer"},
                                                     {"nan", "not an integer"},
                                                     {"inf", "not an integer"},
                                                     {"1,0", "not an integer"},
                                                     {" \n\t", "no values"}};
  for (const auto& [text, words] : bad) {
    const std::string msg = error_message([&] { io::parse_point_ints(text, "m.txt", "mask value", {0, 1}); });
    EXPECT_TRUE(contains(msg, "m.txt") && contains(msg, words)) << text << ": " << msg;
  }
  const std::string wide = error_message([&] { io::parse_point_ints("9.3e18", "l.txt", "label", {INT64_MIN, INT64_MAX}); });
  EXPECT_TRUE(contains(wide, "out of range")) << wide;
}

// ---- Normalisation in double: extreme but finite coordinates say what is wrong.
TEST(Hardening, NormalisationOfExtremeCoordinatesSaysWhatIsWrong) {
  io::Coords c(4, 3);
  c << 0, 0, 0, 1, 0, 0, 0, 2, 0, 0, 0, 3;
  const geometry::Normalization ok = geometry::unit_sphere_normalization(c, geometry::Centering::BoundingBox);
  // bbox centre (0.5, 1, 1.5); farthest point (0, 0, 3) at sqrt(0.25 + 1 + 2.25)
  EXPECT_NEAR(ok.scale, 1.0 / std::sqrt(3.5), 1e-6);
  EXPECT_FLOAT_EQ(ok.center.z(), 1.5f);
  const std::string big = error_message([&] { geometry::unit_sphere_normalization(io::Coords(c * 1e37f)); });
  EXPECT_TRUE(contains(big, "coordinates up to 3e+37 overflow") && contains(big, "rescale")) << big;
  io::Coords huge = io::Coords::Constant(2, 3, 3e38f);
  huge.row(1) *= -1.f;
  const std::string h = error_message([&] { geometry::unit_sphere_normalization(huge, geometry::Centering::BoundingBox); });
  EXPECT_TRUE(contains(h, "overflow")) << h;
  const std::string tiny = error_message([&] { geometry::unit_sphere_normalization(io::Coords(c * 1e-42f)); });
  EXPECT_TRUE(contains(tiny, "span only") && contains(tiny, "rescale")) << tiny;
  const geometry::Normalization same = geometry::unit_sphere_normalization(io::Coords::Constant(5, 3, 2.f));
  EXPECT_EQ(same.scale, 1.f);  // one repeated point keeps scale 1 (documented)
}

// ---- JSON from files: nesting deeper than 64 levels is refused before nlohmann recurses.
TEST(Hardening, JsonDepthIsLimitedOutsideStrings) {
  auto nest = [](int n) { return std::string(size_t(n), '[') + std::string(size_t(n), ']'); };
  EXPECT_NO_THROW(bpc::parse_json(nest(64), "f.json", "config"));
  const std::string msg = error_message([&] { bpc::parse_json(nest(65), "f.json", "config"); });
  EXPECT_TRUE(contains(msg, "f.json") && contains(msg, "config") && contains(msg, "64")) << msg;
  const std::string deep = error_message([&] { bpc::parse_json(nest(200000), "f.json", "config"); });
  EXPECT_TRUE(contains(deep, "nested deeper")) << deep;
  // brackets inside strings, escaped quotes included, do not count
  EXPECT_NO_THROW(bpc::parse_json("{\"a\": \"" + nest(100) + "\\\"[[[[\"}", "f.json", "config"));
  const std::string syntax = error_message([&] { bpc::parse_json("{\"a\": ", "f.json", "config"); });
  EXPECT_TRUE(contains(syntax, "f.json") && contains(syntax, "not valid JSON") && !contains(syntax, "json.exception"))
      << syntax;
}

TEST(PointValues, TextAndNpyGiveIntegersAndBadValuesNameTheLine) {
  bpc::testing::ScratchDir dir("values");
  std::ofstream(dir / "ok.txt") << "0 1\n2\n";
  EXPECT_EQ(io::read_point_ints(dir / "ok.txt", "label"), (std::vector<int64_t>{0, 1, 2}));
  std::ofstream(dir / "frac.txt") << "0\n1.5\n";
  std::ofstream(dir / "huge.txt") << "0\n1e300\n";
  std::ofstream(dir / "word.txt") << "0\nleg\n";
  std::ofstream(dir / "empty.txt") << "\n";
  for (const char* f : {"frac.txt", "huge.txt", "word.txt"}) {
    try {
      io::read_point_ints(dir / f, "label");
      ADD_FAILURE() << f;
    } catch (const bpc::InputError& e) {
      EXPECT_NE(std::string(e.what()).find("line 2"), std::string::npos) << e.what();
    }
  }
  EXPECT_THROW(io::read_point_ints(dir / "empty.txt", "label"), bpc::InputError);
}
