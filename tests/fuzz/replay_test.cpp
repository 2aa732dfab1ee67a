// Replays tests/fuzz/corpus/<target>/ and tests/fuzz/regressions/<target>/ through every
// fuzz target in the normal build: each input must be parsed or rejected with bpc::Error
// (exit-2 material), nothing else. A regression input is one a fuzzer once crashed on.
#include <gtest/gtest.h>

#include <filesystem>
#include <set>
#include <sstream>
#include <string>

#include "blendedpc/core/fileutil.hpp"
#include "fuzz_target.hpp"

namespace fs = std::filesystem;

namespace {

std::set<std::string> declared_targets() {
  std::set<std::string> s;
  std::stringstream in(BPC_FUZZ_TARGET_LIST);
  std::string t;
  while (std::getline(in, t, ','))
    if (!t.empty()) s.insert(t);
  return s;
}

// Replays one folder; returns the number of inputs.
int replay(const bpc::fuzz::Target& t, const fs::path& dir) {
  int n = 0;
  if (!fs::is_directory(dir)) return 0;
  for (const auto& e : fs::directory_iterator(dir)) {
    if (!e.is_regular_file()) continue;
    const auto bytes = bpc::read_file_bytes(e.path());
    try {
      t.fn(bytes.data(), bytes.size());
    } catch (const bpc::Error&) {
      // rejected with a message: fine
    } catch (const std::exception& ex) {
      ADD_FAILURE() << t.name << ": " << e.path() << " threw a non-bpc exception: " << ex.what();
    }
    ++n;
  }
  return n;
}

}  // namespace

TEST(FuzzReplay, EveryDeclaredTargetIsRegistered) {
  std::set<std::string> reg;
  for (const auto& t : bpc::fuzz::registry()) reg.insert(t.name);
  EXPECT_EQ(reg, declared_targets());
}

TEST(FuzzReplay, CorpusAndRegressionsParseOrReject) {
  const fs::path root = BPC_FUZZ_DIR;
  for (const auto& t : bpc::fuzz::registry()) {
    const int corpus = replay(t, root / "corpus" / t.name);
    const int regressions = replay(t, root / "regressions" / t.name);
    EXPECT_GT(corpus, 0) << t.name << ": no seed corpus under " << (root / "corpus" / t.name);
    std::printf("[ replay ] %-13s %3d corpus, %3d regression inputs\n", t.name.c_str(), corpus, regressions);
  }
}
