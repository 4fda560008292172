#include "jobs/progress.hpp"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace slipfork {

std::string format_duration(double seconds) {
  if (!std::isfinite(seconds) || seconds < 0) return "?";
  char buf[32];
  const long s = std::lround(seconds);
  if (s >= 3600) std::snprintf(buf, sizeof buf, "%ldh%02ldm", s / 3600, (s / 60) % 60);
  else if (s >= 60) std::snprintf(buf, sizeof buf, "%ldm%02lds", s / 60, s % 60);
  else std::snprintf(buf, sizeof buf, "%lds", s);
  return buf;
}

Progress::Progress(std::string label, double t_begin, double t_end, std::int64_t step_begin)
    : label_(std::move(label)),
      t_begin_(t_begin),
      t_end_(t_end),
      step_begin_(step_begin),
      start_(Clock::now()),
      last_(start_),
      terminal_(::isatty(STDERR_FILENO) != 0) {}

void Progress::update(double t, std::int64_t step) {
  const auto now = Clock::now();
  const double since = std::chrono::duration<double>(now - last_).count();
  if (since < (terminal_ ? 0.2 : 5.0)) return;
  last_ = now;
  print(t, step, false);
}

void Progress::finish(double t, std::int64_t step) { print(t, step, true); }

void Progress::print(double t, std::int64_t step, bool final) {
  const double elapsed = std::chrono::duration<double>(Clock::now() - start_).count();
  const double rate = elapsed > 0 ? static_cast<double>(step - step_begin_) / elapsed : 0.0;
  const double fraction = t_end_ > t_begin_ ? (t - t_begin_) / (t_end_ - t_begin_) : 1.0;
  const double eta = fraction > 0 ? elapsed * (1 - fraction) / fraction : NAN;
  if (terminal_) {
    const int width = 30, filled = static_cast<int>(std::lround(fraction * width));
    std::fprintf(stderr, "\r%s [%-*s] t = %.1f / %.1f  %.0f steps/s  ETA %s   ", label_.c_str(), width,
                 std::string(static_cast<std::size_t>(std::clamp(filled, 0, width)), '#').c_str(), t, t_end_, rate,
                 format_duration(eta).c_str());
    if (final) std::fputc('\n', stderr);
  } else {
    std::fprintf(stderr, "%s t = %.1f / %.1f (%.0f%%)  %.0f steps/s  ETA %s\n", label_.c_str(), t, t_end_,
                 100 * fraction, rate, final ? "0s" : format_duration(eta).c_str());
  }
  std::fflush(stderr);
}

}  // namespace slipfork
