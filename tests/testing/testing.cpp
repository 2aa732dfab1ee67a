#include "testing/testing.hpp"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <random>

namespace bpc::testing {
namespace fs = std::filesystem;

static fs::path env_or(const char* var, const char* fallback) {
  const char* v = std::getenv(var);
  return fs::path(v && *v ? v : fallback);
}

std::vector<float> randv(size_t n, uint32_t seed, float scale) {
  std::mt19937 g(seed);
  std::normal_distribution<float> d(0.f, scale);
  std::vector<float> v(n);
  for (auto& x : v) x = d(g);
  return v;
}

fs::path fixtures_dir() { return env_or("BLENDEDPC_FIXTURES", BLENDEDPC_DEFAULT_FIXTURES); }
fs::path realdata_dir() { return env_or("BLENDEDPC_REALDATA", BLENDEDPC_DEFAULT_REALDATA); }
fs::path source_dir() { return fs::path(BLENDEDPC_SOURCE_DIR); }
fs::path blendedpc_bin() {
  return env_or("BLENDEDPC_BIN", BLENDEDPC_BINARY_DIR "/tools/blendedpc/blendedpc");
}

ScratchDir::ScratchDir(const std::string& tag) {
  std::random_device rd;
  fs::path base = fs::path(BLENDEDPC_BINARY_DIR) / "test-scratch";
  fs::create_directories(base);
  for (int i = 0; i < 100; ++i) {
    fs::path p = base / (tag + "-" + std::to_string(rd()));
    if (fs::create_directory(p)) {
      path_ = p;
      return;
    }
  }
  throw std::runtime_error("cannot create scratch dir");
}

ScratchDir::~ScratchDir() {
  std::error_code ec;
  fs::remove_all(path_, ec);
}

int run_command(const std::string& cmd, std::string* output) {
  std::string full = cmd + " 2>&1";
  FILE* p = popen(full.c_str(), "r");
  if (!p) return -1;
  char buf[4096];
  std::string out;
  size_t n;
  while ((n = fread(buf, 1, sizeof buf, p)) > 0) out.append(buf, n);
  int st = pclose(p);
  if (output) *output = out;
  if (WIFEXITED(st)) return WEXITSTATUS(st);
  return 128 + (WIFSIGNALED(st) ? WTERMSIG(st) : 0);
}

ErrorStats compare(const float* a, const float* ref, size_t n, double rel) {
  ErrorStats st;
  for (size_t i = 0; i < n; ++i) {
    double r = std::fabs(double(ref[i]));
    if (r > st.max_ref) st.max_ref = r;
    double d = std::fabs(double(a[i]) - double(ref[i]));
    if (!(d <= st.max_abs)) {  // also catches NaN
      st.max_abs = std::isnan(d) ? INFINITY : d;
      st.worst_index = i;
    }
  }
  st.bound = rel * std::max(1.0, st.max_ref);
  return st;
}

}  // namespace bpc::testing
