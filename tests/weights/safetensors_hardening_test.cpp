// safetensors inputs that once hurt the reader: a config nested 200,000 deep (stack
// overflow), shape x element size wrapping in 64 bits, configs with values of the wrong
// type, non-regular files. test.sh also runs this suite under ASan+UBSan.
#include <sys/stat.h>

#include <fstream>
#include <functional>
#include <nlohmann/json.hpp>

#include "blendedpc/core/error.hpp"
#include "blendedpc/weights/safetensors.hpp"
#include "testing/errors.hpp"
#include "testing/testing.hpp"
#include "weights_test_util.hpp"

using namespace bpc::weights;
using bpc::weights::test::open_error;
using bpc::testing::contains;
namespace fs = std::filesystem;

namespace {

void write_st(const fs::path& p, const std::string& header, const std::string& data = "") {
  std::ofstream f(p, std::ios::binary);
  const uint64_t n = header.size();
  for (int i = 0; i < 8; ++i) f.put(char(n >> (8 * i)));
  f << header << data;
}


std::string nest(size_t n) { return std::string(n, '[') + std::string(n, ']'); }

}  // namespace

TEST(SafeTensorsHardening, DeeplyNestedHeaderOrConfigIsRefused) {
  bpc::testing::ScratchDir dir("st-deep");
  write_st(dir / "config.st", "{\"__metadata__\":{\"config\":\"" + nest(200000) + "\"}}");
  std::string msg = open_error(dir / "config.st");
  EXPECT_TRUE(contains(msg, "config.st") && contains(msg, "__metadata__.config") && contains(msg, "nested deeper")) << msg;
  write_st(dir / "header.st", "{\"t\":" + nest(200000) + "}");
  msg = open_error(dir / "header.st");
  EXPECT_TRUE(contains(msg, "header.st") && contains(msg, "nested deeper")) << msg;
}

TEST(SafeTensorsHardening, ShapeTimesElementSizeDoesNotWrap) {
  bpc::testing::ScratchDir dir("st-wrap");
  // 2^62 F32 = 2^64 bytes (0 in 64 bits) over a 0-byte span; 2^61+1 F64 = 2^64 + 8 over 8.
  write_st(dir / "a.st", "{\"t\":{\"dtype\":\"F32\",\"shape\":[4611686018427387904],\"data_offsets\":[0,0]}}");
  std::string msg = open_error(dir / "a.st");
  EXPECT_TRUE(contains(msg, "a.st") && contains(msg, "tensor 't'") && contains(msg, "more than 2^64")) << msg;
  write_st(dir / "b.st", "{\"t\":{\"dtype\":\"F64\",\"shape\":[2305843009213693953],\"data_offsets\":[0,8]}}",
           std::string(8, '\0'));
  msg = open_error(dir / "b.st");
  EXPECT_TRUE(contains(msg, "b.st") && contains(msg, "more than 2^64")) << msg;
  // [2^31, 2^31] of U8 (2^62 elements) over 1 byte: refused, not 2^62 parameters.
  write_st(dir / "c.st", "{\"t\":{\"dtype\":\"U8\",\"shape\":[2147483648,2147483648],\"data_offsets\":[0,1]}}", "x");
  msg = open_error(dir / "c.st");
  EXPECT_TRUE(contains(msg, "needs 4611686018427387904 bytes but its span has 1")) << msg;
  // A real zero-size tensor beside a real one: parameter count is the real one.
  write_st(dir / "d.st", "{\"z\":{\"dtype\":\"F32\",\"shape\":[0,4611686018427387904],\"data_offsets\":[0,0]},"
                         "\"t\":{\"dtype\":\"U8\",\"shape\":[3],\"data_offsets\":[0,3]}}",
           "abc");
  EXPECT_EQ(SafeTensorsFile::open(dir / "d.st")->parameter_count(), 3);
}

TEST(SafeTensorsHardening, TypedConfigValuesNameTheFileAndKey) {
  bpc::testing::ScratchDir dir("st-config");
  SafeTensorsWriter w;
  const float v[2] = {1, 2};
  w.add_f32("w", {2}, v);
  w.set_model("test", {{"heads", "eight"}, {"width", 4}, {"big", 1LL << 40}, {"parts", {"a", 3}}, {"name", 5}});
  w.write(dir / "m.safetensors");
  auto f = SafeTensorsFile::open(dir / "m.safetensors");
  EXPECT_EQ(f->config_int("width", 0), 4);
  EXPECT_EQ(f->config_int("absent", 7), 7);
  EXPECT_EQ(f->config_string("absent", "x"), "x");
  EXPECT_TRUE(f->config_strings("absent").empty());
  const std::pair<std::function<void()>, const char*> bad[] = {
      {[&] { f->config_int("heads", 0); }, "\"heads\" = \"eight\", expected an integer"},
      {[&] { f->config_int("big", 0); }, "expected an integer"},
      {[&] { f->config_strings("parts"); }, "expected a string"},
      {[&] { f->config_string("name", ""); }, "expected a string"}};
  for (const auto& [fn, words] : bad) {
    const std::string msg = bpc::testing::error_message(fn);
    EXPECT_TRUE(contains(msg, "m.safetensors") && contains(msg, words)) << msg;
  }
  write_st(dir / "arr.st", "{\"__metadata__\":{\"config\":\"[1,2]\"}}");
  EXPECT_TRUE(contains(open_error(dir / "arr.st"), "must be a JSON object")) << open_error(dir / "arr.st");
}

TEST(SafeTensorsHardening, NonRegularFilesAreRefusedByType) {
  bpc::testing::ScratchDir dir("st-kinds");
  fs::create_directories(dir / "d.safetensors");
  ASSERT_EQ(::mkfifo((dir / "f.safetensors").c_str(), 0600), 0);
  EXPECT_TRUE(contains(open_error(dir / "d.safetensors"), "is a directory"));
  EXPECT_TRUE(contains(open_error(dir / "f.safetensors"), "FIFO"));  // returns: open() would block
  EXPECT_TRUE(contains(open_error("/dev/zero"), "device"));
}
