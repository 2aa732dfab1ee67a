// io::read_point_mask: the one 0/1 mask reader of `edit --mask` and `metrics --mask`.
#include <gtest/gtest.h>

#include <fstream>

#include "blendedpc/core/error.hpp"
#include "blendedpc/io/point_values.hpp"
#include "testing/testing.hpp"

namespace fs = std::filesystem;

namespace {
fs::path write(const fs::path& dir, const std::string& name, const std::string& text) {
  std::ofstream(dir / name, std::ios::binary) << text;
  return dir / name;
}
std::string message_of(const fs::path& p) {
  try {
    bpc::io::read_point_mask(p);
  } catch (const bpc::InputError& e) {
    return e.what();
  }
  return "";
}
}  // namespace

TEST(PointMask, ZerosAndOnesInAnyLayoutAndSpelling) {
  bpc::testing::ScratchDir d("point-mask");
  EXPECT_EQ(bpc::io::read_point_mask(write(d.path(), "m.txt", "0 1\n1.0\n 0e0 1\n")), (std::vector<uint8_t>{0, 1, 1, 0, 1}));
}

TEST(PointMask, AnyOtherValueIsAnInputErrorNamingFileAndValue) {
  bpc::testing::ScratchDir d("point-mask-bad");
  for (const char* bad : {"0 1 2", "-1 0", "0.5", "1 x"}) {
    const fs::path p = write(d.path(), "bad.txt", bad);
    const std::string msg = message_of(p);
    EXPECT_NE(msg.find(p.string()), std::string::npos) << bad << ": " << msg;
    EXPECT_NE(msg.find("mask value"), std::string::npos) << bad << ": " << msg;
  }
  EXPECT_FALSE(message_of(write(d.path(), "empty.txt", " \n")).empty());
}
