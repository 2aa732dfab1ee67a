#pragma once
// Progress reporting. The library reports through a callback; the CLI decides
// whether to show it (a terminal on stderr and no --quiet).
#include <chrono>
#include <cstdio>
#include <functional>
#include <string>

namespace bpc {

struct ProgressEvent {
  std::string stage;  // e.g. "copy pass", "edit pass", "upsample"
  int step = 0;       // steps done
  int total = 0;      // steps in this stage
};
using ProgressCallback = std::function<void(const ProgressEvent&)>;

// A terminal progress bar: "stage  [####      ] 12/64  elapsed 0:12  eta 0:52".
// Silent unless enabled and stderr is a TTY.
class ProgressBar {
 public:
  explicit ProgressBar(bool enabled);
  void operator()(const ProgressEvent& ev);
  ProgressCallback callback();
  bool active() const { return enabled_; }

 private:
  bool enabled_;
  std::string stage_;
  std::chrono::steady_clock::time_point start_;
  bool line_open_ = false;
};

// "m:ss" or "h:mm:ss"; "--:--" for a negative or absurd value.
std::string format_duration(double seconds);

// True when stderr is a terminal.
bool stderr_is_tty();

}  // namespace bpc
