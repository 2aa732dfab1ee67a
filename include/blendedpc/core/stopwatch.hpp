#pragma once
// Wall-clock timing of a stage (steady clock, seconds as double).
#include <chrono>

namespace bpc {

// Seconds from t0 to now.
inline double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace bpc
