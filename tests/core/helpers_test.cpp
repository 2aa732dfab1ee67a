// core's small helpers: splitmix64 and the keyed stream seed against values
// computed from the published algorithm, ASCII lower case, the stopwatch.
#include <gtest/gtest.h>

#include <chrono>
#include <string>

#include "blendedpc/core/random.hpp"
#include "blendedpc/core/stopwatch.hpp"
#include "blendedpc/core/strings.hpp"

TEST(SplitMix64, SeedZeroGivesTheReferenceStream) {
  // Vigna's splitmix64.c from state 0: its first two outputs.
  bpc::SplitMix64 g{0};
  EXPECT_EQ(g.next(), 0xE220A8397B1DCDAFull);
  EXPECT_EQ(g.next(), 0x6E789E6AA1B965F4ull);
}

TEST(KeyedSeed, IsTheMixOfSeedPlusGammaTimesTheOddKeyHash) {
  // mix(7 + 0x9E3779B97F4A7C15 * (fnv1a(key) | 1)) mod 2^64 with core/random.hpp's
  // fnv1a (offset basis 1469598103934665603), computed apart (Python integers).
  EXPECT_EQ(bpc::keyed_seed(7, "copy/base"), 0xB9B391A84356F8DDull);
  EXPECT_EQ(bpc::keyed_seed(7, "edit/upsampler"), 0xB5E97E9131484E0Eull);
  EXPECT_NE(bpc::keyed_seed(8, "copy/base"), bpc::keyed_seed(7, "copy/base"));
}

TEST(ToLower, AsciiLettersOnly) {
  EXPECT_EQ(bpc::to_lower("Chair.PLY"), "chair.ply");
  EXPECT_EQ(bpc::to_lower("A-Z_09"), "a-z_09");
  // UTF-8 bytes pass through unchanged ("É" stays two bytes).
  EXPECT_EQ(bpc::to_lower("\xC3\x89t\xC3\xA9"), "\xC3\x89t\xC3\xA9");
}

TEST(Stopwatch, SecondsSinceAnEarlierPointArePositive) {
  const auto t0 = std::chrono::steady_clock::now() - std::chrono::milliseconds(50);
  const double s = bpc::seconds_since(t0);
  EXPECT_GE(s, 0.05);
  EXPECT_LT(s, 60.0);
}
