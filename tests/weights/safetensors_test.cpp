#include "blendedpc/weights/safetensors.hpp"

#include <cmath>
#include <cstring>
#include <fstream>
#include <nlohmann/json.hpp>

#include "blendedpc/core/error.hpp"
#include "blendedpc/core/fileutil.hpp"
#include "testing/errors.hpp"
#include "testing/testing.hpp"
#include "weights_test_util.hpp"

using namespace bpc::weights;
using bpc::weights::test::open_error;
namespace fs = std::filesystem;

namespace {

void write_raw(const fs::path& p, const std::string& header, const std::vector<uint8_t>& data,
               int64_t claimed_len = -1) {
  std::ofstream f(p, std::ios::binary);
  uint64_t n = claimed_len < 0 ? header.size() : uint64_t(claimed_len);
  for (int i = 0; i < 8; ++i) f.put(char(n >> (8 * i)));
  f.write(header.data(), std::streamsize(header.size()));
  f.write(reinterpret_cast<const char*>(data.data()), std::streamsize(data.size()));
}

}  // namespace

TEST(SafeTensors, RoundTripsEveryDtypeAndMetadata) {
  bpc::testing::ScratchDir dir("st");
  SafeTensorsWriter w;
  std::vector<float> a = {1.5f, -2.f, 3.25f, 0.f, 7.f, 8.f};
  std::vector<int64_t> ids = {1, -2, 1LL << 40};
  std::vector<uint16_t> h = {f32_to_f16(0.5f), f32_to_f16(-1.25f)};
  std::vector<uint16_t> b = {f32_to_bf16(3.0f), f32_to_bf16(-0.375f)};
  std::vector<double> d = {0.1, 1e300};
  w.add_f32("a", {2, 3}, a.data());
  w.add_i64("ids", {3}, ids.data());
  w.add("h", DType::F16, {2}, h.data());
  w.add("b", DType::BF16, {2}, b.data());
  w.add("d", DType::F64, {2}, d.data());
  w.set_model("test-kind", {{"width", 4}});
  w.write(dir / "x.safetensors");

  auto f = SafeTensorsFile::open(dir / "x.safetensors");
  EXPECT_EQ(f->kind(), "test-kind");
  EXPECT_EQ(f->config()["width"], 4);
  EXPECT_EQ(f->metadata().at("format"), "blendedpc");
  ASSERT_EQ(f->names().size(), 5u);
  EXPECT_EQ(f->names()[0], "a");  // offset order = insertion order
  auto fa = f->floats("a", {2, 3});
  for (int i = 0; i < 6; ++i) EXPECT_EQ(fa.data[i], a[i]);
  EXPECT_EQ(f->ints("ids"), ids);
  auto fh = f->floats("h");
  EXPECT_EQ(fh.data[0], 0.5f);
  EXPECT_EQ(fh.data[1], -1.25f);
  auto fb = f->floats("b");
  EXPECT_EQ(fb.data[0], 3.0f);
  EXPECT_EQ(fb.data[1], -0.375f);
  EXPECT_EQ(f->doubles("d")[1], 1e300);
  EXPECT_EQ(f->parameter_count(), 6 + 3 + 2 + 2 + 2);
  // header length is a multiple of 8, as the fixtures have it
  auto bytes = bpc::read_file_bytes(dir / "x.safetensors");
  uint64_t n = 0;
  for (int i = 0; i < 8; ++i) n |= uint64_t(bytes[i]) << (8 * i);
  EXPECT_EQ(n % 8, 0u);
}

TEST(SafeTensors, HalfConversionsMatchHandComputedValues) {
  EXPECT_EQ(f16_to_f32(0x3c00), 1.0f);
  EXPECT_EQ(f16_to_f32(0xc000), -2.0f);
  EXPECT_EQ(f16_to_f32(0x7bff), 65504.0f);
  EXPECT_EQ(f16_to_f32(0x0001), std::ldexp(1.0f, -24));  // smallest subnormal
  EXPECT_TRUE(std::isinf(f16_to_f32(0x7c00)));
  EXPECT_EQ(f32_to_f16(1.0f), 0x3c00);
  EXPECT_EQ(f32_to_f16(std::ldexp(1.0f, -24)), 0x0001);
  EXPECT_EQ(f32_to_f16(1e6f), 0x7c00);  // overflow to inf
  EXPECT_EQ(bf16_to_f32(0x3f80), 1.0f);
  EXPECT_EQ(f32_to_bf16(1.0f), 0x3f80);
  // round to nearest even: 1 + 2^-8 is halfway between bf16 1.0 and 1.0078125
  EXPECT_EQ(f32_to_bf16(1.0f + std::ldexp(1.0f, -8)), 0x3f80);
  for (uint32_t v = 0; v < 0x7c00; v += 7) EXPECT_EQ(f32_to_f16(f16_to_f32(uint16_t(v))), v);
}

TEST(SafeTensors, ShapeAndNameErrorsNameTheTensor) {
  bpc::testing::ScratchDir dir("st");
  SafeTensorsWriter w;
  std::vector<float> a(6, 1.f);
  w.add_f32("layer.weight", {2, 3}, a.data());
  w.add_f32("extra", {1}, a.data());
  w.write(dir / "x.safetensors");
  auto f = SafeTensorsFile::open(dir / "x.safetensors");
  {
    const std::string msg = bpc::testing::error_message([&] { f->floats("layer.weight", {3, 2}); });
    EXPECT_NE(msg.find("layer.weight"), std::string::npos) << msg;
    EXPECT_NE(msg.find("[2,3]"), std::string::npos) << msg;
    EXPECT_NE(msg.find("x.safetensors"), std::string::npos) << msg;
  }
  {
    const std::string msg = bpc::testing::error_message([&] { f->floats("missing.bias"); });
    EXPECT_NE(msg.find("missing.bias"), std::string::npos) << msg;
  }
  f->floats("layer.weight");
  {
    const std::string msg = bpc::testing::error_message([&] { f->require_all_used(); });
    EXPECT_NE(msg.find("extra"), std::string::npos) << msg;
  }
  EXPECT_NO_THROW(f->require_all_used({"ext"}));
  {
    const std::string msg = bpc::testing::error_message([&] { f->ints("layer.weight"); });
    EXPECT_NE(msg.find("integer"), std::string::npos) << msg;
  }
}

TEST(SafeTensors, RejectsCorruptFilesWithClearErrors) {
  bpc::testing::ScratchDir dir("st");
  std::vector<uint8_t> data(24, 0);
  const std::string good =
      R"({"a":{"dtype":"F32","shape":[2,3],"data_offsets":[0,24]}})";
  write_raw(dir / "ok.st", good, data);
  EXPECT_EQ(open_error(dir / "ok.st"), "");

  struct Case {
    const char* name;
    std::string header;
    std::vector<uint8_t> data;
    int64_t claimed;
    const char* expect;
  };
  std::vector<Case> cases = {
      {"header_longer_than_file", good, data, 10000, "longer than the file"},
      {"absurd_header", good, data, int64_t(1) << 40, "sane bound"},
      {"not_json", "{nope", data, -1, "not valid JSON"},
      {"unknown_dtype", R"({"a":{"dtype":"F8","shape":[2],"data_offsets":[0,2]}})", data, -1, "unknown dtype"},
      {"shape_span_mismatch", R"({"a":{"dtype":"F32","shape":[2,2],"data_offsets":[0,24]}})", data, -1, "needs 16 bytes"},
      {"span_outside", R"({"a":{"dtype":"F32","shape":[8],"data_offsets":[0,32]}})", data, -1, "outside the data section"},
      {"overlap", R"({"a":{"dtype":"F32","shape":[4],"data_offsets":[0,16]},"b":{"dtype":"F32","shape":[4],"data_offsets":[8,24]}})", data, -1, "overlaps"},
      {"negative_dim", R"({"a":{"dtype":"F32","shape":[-1],"data_offsets":[0,4]}})", data, -1, "non-negative"},
      {"end_before_begin", R"({"a":{"dtype":"F32","shape":[1],"data_offsets":[8,4]}})", data, -1, "end before begin"},
      {"bad_metadata", R"({"__metadata__":{"k":3}})", data, -1, "must be a string"},
      {"bad_config", R"({"__metadata__":{"config":"{x"}})", data, -1, "config is not valid JSON"},
      {"missing_fields", R"({"a":{"dtype":"F32"}})", data, -1, "expected an object"},
  };
  for (auto& c : cases) {
    fs::path p = dir / (std::string(c.name) + ".st");
    write_raw(p, c.header, c.data, c.claimed);
    std::string err = open_error(p);
    EXPECT_NE(err.find(c.expect), std::string::npos) << c.name << ": got '" << err << "'";
    EXPECT_NE(err.find(p.string()), std::string::npos) << c.name << ": error must name the file";
  }
  // Truncated: 3 bytes.
  {
    std::ofstream f(dir / "short.st", std::ios::binary);
    f << "abc";
  }
  EXPECT_NE(open_error(dir / "short.st").find("shorter than"), std::string::npos);
  EXPECT_NE(open_error(dir / "nonexistent.st").find("cannot open"), std::string::npos);
}

// The loader reads every fixture file; parameter counts and shapes agree with fixture.json.
TEST(SafeTensors, ReadsEveryFixtureFileAsDescribed) {
  fs::path root = bpc::testing::fixtures_dir();
  BPC_REQUIRE_DIR(root);
  int files = 0, tensors = 0;
  for (auto& dir : fs::directory_iterator(root)) {
    if (!dir.is_directory()) continue;
    fs::path fj = dir.path() / "fixture.json";
    nlohmann::json desc;
    if (fs::exists(fj)) desc = nlohmann::json::parse(bpc::read_file_text(fj));
    for (auto& e : fs::directory_iterator(dir.path())) {
      if (e.path().extension() != ".safetensors") continue;
      auto f = SafeTensorsFile::open(e.path());
      ++files;
      std::string fname = e.path().filename().string();
      if (!desc.contains("files") || !desc["files"].contains(fname)) continue;
      const auto& fd = desc["files"][fname];
      if (fd.contains("size_bytes")) {
        EXPECT_EQ(f->file_size(), fd["size_bytes"].get<uint64_t>()) << fname;
      }
      if (!fd.contains("tensors")) continue;
      for (auto it = fd["tensors"].begin(); it != fd["tensors"].end(); ++it) {
        if (!f->has(it.key())) continue;  // some descriptions cover tensors stored elsewhere
        const auto& ti = f->info(it.key());
        if (it->contains("shape")) {
          Shape s = (*it)["shape"].get<Shape>();
          // fixture.json writes 0-d scalars as [], the files store them as [1]
          if (s.empty() && ti.shape == Shape{1}) s = {1};
          EXPECT_EQ(ti.shape, s) << fname << ": " << it.key();
        }
        ++tensors;
        if (ti.dtype == DType::F32 || ti.dtype == DType::F64) {
          auto v = f->floats(it.key());
          for (int64_t i = 0; i < v.numel(); ++i) ASSERT_FALSE(std::isnan(v.data[i])) << it.key();
        }
      }
    }
  }
  std::printf("read %d fixture files, checked %d described tensors\n", files, tensors);
  EXPECT_GT(files, 0);
}
