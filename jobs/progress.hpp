// Progress on stderr: a bar on a terminal, a line every few seconds otherwise.
#pragma once
#include <chrono>
#include <cstdint>
#include <string>

namespace slipfork {

class Progress {
 public:
  Progress(std::string label, double t_begin, double t_end, std::int64_t step_begin);
  void update(double t, std::int64_t step);
  void finish(double t, std::int64_t step);

 private:
  void print(double t, std::int64_t step, bool final);
  using Clock = std::chrono::steady_clock;
  std::string label_;
  double t_begin_, t_end_;
  std::int64_t step_begin_;
  Clock::time_point start_, last_;
  bool terminal_;
};

std::string format_duration(double seconds);

}  // namespace slipfork
