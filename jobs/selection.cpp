#include "jobs/selection.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace slipfork {

SlipSelector::SlipSelector(const SweepJob& job) : job_(job), times_(job.times.size()) {}

bool SlipSelector::complete() const {
  if (stop_seen_) return true;
  if (job_.count > 0 && static_cast<std::int64_t>(taken_.size()) >= job_.count) return true;
  return !times_.empty() && std::all_of(times_.begin(), times_.end(), [](const TimeMatch& m) { return m.decided; });
}

void SlipSelector::take(const SlipRecord& slip, std::vector<SlipRecord>& out) {
  if (job_.count > 0 && static_cast<std::int64_t>(taken_.size()) >= job_.count) return;
  if (std::find(taken_.begin(), taken_.end(), slip.index) != taken_.end()) return;
  taken_.push_back(slip.index);
  out.push_back(slip);
}

void SlipSelector::decide(std::size_t k, std::vector<SlipRecord>& out) {
  TimeMatch& m = times_[k];
  if (m.decided) return;
  m.decided = true;
  if (m.best) take(*m.best, out);
  else std::fprintf(stderr, "sweep: no selected slip starts within 0.5 of slips.times %g\n", job_.times[k]);
}

std::vector<SlipRecord> SlipSelector::slip_ended(const Slip& slip) {
  std::vector<SlipRecord> out;
  const std::int64_t index = slips_seen_++;
  const double previous_end = previous_end_;
  if (slip.size >= job_.previous_min_size) previous_end_ = slip.t_end;
  if (complete()) return out;
  if (slip.t_start >= job_.from && slip.size >= job_.min_size && (!job_.max_size || slip.size <= *job_.max_size)) {
    const SlipRecord record{0, index, slip.t_start, slip.t_end, slip.size, fork_window_start(job_, slip.t_start, previous_end)};
    if (times_.empty()) take(record, out);
    for (std::size_t k = 0; k < times_.size(); ++k) {
      TimeMatch& m = times_[k];
      if (m.decided) continue;
      const double distance = std::fabs(slip.t_start - job_.times[k]);
      if (distance <= 0.5 && (!m.best || distance < std::fabs(m.best->t_start - job_.times[k]))) m.best = record;
      // a slip starting at or after the time is the last candidate: later ones start further away
      if (slip.t_start >= job_.times[k]) decide(k, out);
    }
  }
  if (job_.stop_size && slip.size >= *job_.stop_size && slip.t_start >= job_.from) {
    for (std::size_t k = 0; k < times_.size(); ++k) decide(k, out);
    stop_seen_ = true;
  }
  return out;
}

std::vector<SlipRecord> SlipSelector::reached(double t, std::optional<double> slipping_since) {
  std::vector<SlipRecord> out;
  for (std::size_t k = 0; k < times_.size(); ++k) {
    const double latest_start = job_.times[k] + 0.5;
    // no slip yet to end can start within 0.5 of the time
    if (t > latest_start && !(slipping_since && *slipping_since <= latest_start)) decide(k, out);
  }
  return out;
}

std::vector<SlipRecord> SlipSelector::finish() {
  std::vector<SlipRecord> out;
  for (std::size_t k = 0; k < times_.size(); ++k) decide(k, out);
  return out;
}

}  // namespace slipfork
