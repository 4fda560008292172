// The event loop of a replayed sweep: `workers` ranks each run one unit of
// work at a time, taking units in the source's order as they become free.
// Rank 0 writes results as the master does: one write of `per_result`
// seconds takes every result that arrived before it starts, so results that
// arrive while it writes wait for the next write; a worker gets its next
// unit once its result is written. Deterministic: equal times are taken in
// worker order.
#pragma once
#include <algorithm>
#include <functional>
#include <optional>
#include <queue>
#include <vector>

namespace slipfork {

struct ReplayedSweep {
  double wall = 0;        // until the last unit ends (and its result is written)
  double busy = 0;        // the sum of the durations
  double efficiency = 0;  // busy / (workers wall)
  std::size_t tasks = 0;  // units of work
};

template <class Unit>
ReplayedSweep replay_units(int workers, const std::function<std::optional<Unit>()>& next,
                           const std::function<double(const Unit&)>& duration, const std::function<void(const Unit&)>& complete,
                           double per_result) {
  ReplayedSweep out;
  struct Running {
    double end;
    int worker;
    std::size_t unit;  // in `units`
  };
  std::vector<std::optional<Unit>> units;  // the units handed out, kept until they end
  auto later = [](const Running& a, const Running& b) { return a.end != b.end ? a.end > b.end : a.worker > b.worker; };
  std::priority_queue<Running, std::vector<Running>, decltype(later)> running(later);
  // free workers and the time each became free, the lowest-numbered first
  std::vector<std::pair<int, double>> idle;
  for (int w = workers - 1; w >= 0; --w) idle.push_back({w, 0.0});
  double now = 0;
  double write_start = -1, write_end = 0;  // the latest write rank 0 has begun or will begin
  while (true) {
    while (!idle.empty()) {
      std::optional<Unit> unit = next();
      if (!unit) break;
      const double d = duration(*unit);
      out.busy += d;
      ++out.tasks;
      const auto [worker, since] = idle.back();
      idle.pop_back();
      running.push({std::max(now, since) + d, worker, units.size()});
      units.push_back(std::move(unit));
    }
    if (running.empty()) break;
    Running done = running.top();
    running.pop();
    // the write that stores this result: a new one now when rank 0 is idle,
    // the one after the current write when it is writing, or the one that
    // waits for it already
    if (done.end >= write_end) {
      write_start = done.end;
      write_end = done.end + per_result;
    } else if (done.end > write_start) {  // arrived while rank 0 writes
      write_start = write_end;
      write_end += per_result;
    }
    now = done.end;
    complete(*units[done.unit]);
    units[done.unit].reset();
    idle.push_back({done.worker, write_end});
    std::sort(idle.begin(), idle.end(), [](const auto& a, const auto& b) { return a.first > b.first; });
  }
  out.wall = std::max(now, write_end);
  out.efficiency = out.wall > 0 ? out.busy / (static_cast<double>(workers) * out.wall) : 1.0;
  return out;
}

}  // namespace slipfork
