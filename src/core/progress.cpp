#include "blendedpc/core/progress.hpp"

#include <unistd.h>

#include <cstdio>

namespace bpc {

bool stderr_is_tty() { return ::isatty(STDERR_FILENO) == 1; }

ProgressBar::ProgressBar(bool enabled) : enabled_(enabled && stderr_is_tty()) {}

std::string format_duration(double s) {
  if (s < 0 || s > 1e7) return "--:--";
  long t = long(s + 0.5);
  char b[32];
  if (t >= 3600)
    std::snprintf(b, sizeof b, "%ld:%02ld:%02ld", t / 3600, (t / 60) % 60, t % 60);
  else
    std::snprintf(b, sizeof b, "%ld:%02ld", t / 60, t % 60);
  return b;
}

void ProgressBar::operator()(const ProgressEvent& ev) {
  if (!enabled_) return;
  auto now = std::chrono::steady_clock::now();
  if (ev.stage != stage_) {
    if (line_open_) std::fputc('\n', stderr);
    stage_ = ev.stage;
    start_ = now;
  }
  double el = std::chrono::duration<double>(now - start_).count();
  double eta = ev.step > 0 ? el / ev.step * (ev.total - ev.step) : -1;
  const int width = 30;
  int fill = ev.total > 0 ? ev.step * width / ev.total : 0;
  std::string bar(size_t(fill), '#');
  bar.resize(width, ' ');
  std::fprintf(stderr, "\r%-12s [%s] %d/%d  elapsed %s  eta %s ", ev.stage.c_str(), bar.c_str(),
               ev.step, ev.total, format_duration(el).c_str(), format_duration(eta).c_str());
  line_open_ = true;
  if (ev.step >= ev.total) {
    std::fputc('\n', stderr);
    line_open_ = false;
    stage_.clear();
  }
  std::fflush(stderr);
}

ProgressCallback ProgressBar::callback() {
  if (!enabled_) return {};
  return [this](const ProgressEvent& ev) { (*this)(ev); };
}

}  // namespace bpc
