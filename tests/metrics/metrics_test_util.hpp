#pragma once
// Helpers for the numeric metrics tests (GD, l-GD, classifier, FPD).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <random>
#include <string>
#include <vector>

#include "blendedpc/core/error.hpp"
#include "blendedpc/io/point_cloud.hpp"
#include "blendedpc/weights/safetensors.hpp"
#include "testing/testing.hpp"

namespace bpc::metrics::test {

inline std::filesystem::path metrics_dir() { return bpc::testing::fixtures_dir() / "metrics"; }

inline nlohmann::json read_json(const std::filesystem::path& p) {
  std::ifstream f(p);
  return nlohmann::json::parse(f);
}

// Cloud r of a [R, N, 3] float tensor.
inline io::Coords cloud_at(const weights::SafeTensorsFile& f, const std::string& name, int64_t r) {
  const auto& info = f.info(name);
  auto t = f.floats(name);
  const int64_t n = info.shape.at(1);
  io::Coords c(n, 3);
  for (int64_t i = 0; i < n * 3; ++i) c.data()[i] = t.data[r * n * 3 + i];
  return c;
}

inline std::vector<double> as_doubles(const weights::SafeTensorsFile& f, const std::string& name) {
  return f.doubles(name);
}

// Per-element relative check |a - ref| <= rel * |ref| (+ abs_floor); prints the
// worst relative error achieved.
template <typename A, typename B>
void expect_rel(const std::string& label, const A& got, const B& ref, double rel, double abs_floor = 0) {
  ASSERT_EQ(got.size(), ref.size()) << label;
  double worst = 0, worst_abs = 0;
  size_t at = 0;
  bool ok = true;
  for (size_t i = 0; i < ref.size(); ++i) {
    const double a = double(got[i]), b = double(ref[i]);
    const double d = std::fabs(a - b);
    const double r = b != 0 ? d / std::fabs(b) : (d == 0 ? 0 : INFINITY);
    if (!(d <= rel * std::fabs(b) + abs_floor)) ok = false;
    if (r > worst || std::isnan(d)) {
      worst = std::isnan(d) ? NAN : r;
      at = i;
    }
    worst_abs = std::max(worst_abs, d);
  }
  std::printf("[ parity ] %-40s max rel = %.3e  max|d| = %.3e  (rel bound %.1e, n = %zu)\n", label.c_str(), worst,
              worst_abs, rel, ref.size());
  EXPECT_TRUE(ok) << label << ": worst at " << at << ": " << double(got[at]) << " vs " << double(ref[at]);
}

// Absolute check |a - ref| <= tol, printing the worst.
template <typename A, typename B>
void expect_abs(const std::string& label, const A& got, const B& ref, double tol) {
  ASSERT_EQ(got.size(), ref.size()) << label;
  double worst = 0, max_ref = 0;
  size_t at = 0;
  for (size_t i = 0; i < ref.size(); ++i) {
    const double d = std::fabs(double(got[i]) - double(ref[i]));
    if (d > worst || std::isnan(d)) {
      worst = std::isnan(d) ? NAN : d;
      at = i;
    }
    max_ref = std::max(max_ref, std::fabs(double(ref[i])));
  }
  std::printf("[ parity ] %-40s max|d| = %.3e  (bound %.1e, max|ref| %.3g, n = %zu)\n", label.c_str(), worst, tol,
              max_ref, ref.size());
  EXPECT_LE(worst, tol) << label << ": worst at " << at;
}

// n points drawn uniformly from [-scale, scale]^3 by std::mt19937(seed).
inline io::Coords uniform_cloud(int n, uint32_t seed, float scale = 0.4f) {
  std::mt19937 g(seed);
  std::uniform_real_distribution<float> u(-scale, scale);
  io::Coords c(n, 3);
  for (int i = 0; i < n * 3; ++i) c.data()[i] = u(g);
  return c;
}

}  // namespace bpc::metrics::test
