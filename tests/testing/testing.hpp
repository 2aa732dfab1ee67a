#pragma once
// Test helpers shared by every suite: where the fixtures and real data are,
// tolerance checks that print the achieved error, scratch directories.
#include <gtest/gtest.h>

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace bpc::testing {

// $BLENDEDPC_FIXTURES, else ../shared/fixtures beside the source tree.
std::filesystem::path fixtures_dir();
// $BLENDEDPC_REALDATA, else ../shared/realdata beside the source tree.
std::filesystem::path realdata_dir();
// The ShapeTalk CSVs of the real data: realdata_dir()/shapetalk_restricted/csv.
inline std::filesystem::path shapetalk_csv_dir() { return realdata_dir() / "shapetalk_restricted/csv"; }
std::filesystem::path source_dir();
// The built CLI ($BLENDEDPC_BIN overrides).
std::filesystem::path blendedpc_bin();

// A fresh empty directory under the build tree, removed at destruction.
class ScratchDir {
 public:
  explicit ScratchDir(const std::string& tag);
  ~ScratchDir();
  const std::filesystem::path& path() const { return path_; }
  std::filesystem::path operator/(const std::string& s) const { return path_ / s; }

 private:
  std::filesystem::path path_;
};

// Runs a shell command, returns its exit status; stdout+stderr captured into *output.
int run_command(const std::string& cmd, std::string* output = nullptr);

// True when `s` contains `what`.
inline bool contains(const std::string& s, const std::string& what) { return s.find(what) != std::string::npos; }

// n values drawn from N(0, scale^2) by std::mt19937(seed): test inputs, the same on every platform
// that has the same standard library.
std::vector<float> randv(size_t n, uint32_t seed, float scale = 1.f);

struct ErrorStats {
  double max_abs = 0;     // max |a - b|
  double max_ref = 0;     // max |b|
  double bound = 0;       // rel * max(1, max_ref)
  size_t worst_index = 0;
};
// Max abs error of a vs ref (n values), with the bound rel * max(1, max|ref|).
ErrorStats compare(const float* a, const float* ref, size_t n, double rel);

}  // namespace bpc::testing

// Skips the test (with a message) when a directory is absent.
#define BPC_REQUIRE_DIR(dir)                                                  \
  do {                                                                        \
    if (!std::filesystem::is_directory(dir))                                  \
      GTEST_SKIP() << "not present: " << (dir).string();                      \
  } while (0)

// Asserts that a matches ref within rel * max(1, max|ref|), printing the error.
#define BPC_EXPECT_CLOSE(label, a, ref, n, rel)                                  \
  do {                                                                           \
    auto _st = ::bpc::testing::compare((a), (ref), (n), (rel));                  \
    std::printf("[ parity ] %-40s max|d| = %.3e  (bound %.3e, max|ref| %.3g)\n",  \
                std::string(label).c_str(), _st.max_abs, _st.bound, _st.max_ref);\
    EXPECT_LE(_st.max_abs, _st.bound)                                            \
        << (label) << ": worst at flat index " << _st.worst_index;              \
  } while (0)
