#include "jobs/scheduler.hpp"

#include <algorithm>
#include <iterator>

#include "analysis/advance_time.hpp"
#include "analysis/resonance.hpp"
#include "replica/perturbation.hpp"

namespace slipfork {

Scheduler::Scheduler(const SweepJob& job, double dt, std::int64_t trajectory)
    : job_(job), dt_(dt), trajectory_(trajectory), grid_(job.trajectories.at(static_cast<std::size_t>(trajectory)).omegas) {}

ReplicaParameters Scheduler::parameters(PulseKind kind, PulseShape shape, double alpha, double omega) const {
  ReplicaParameters p;
  p.kind = kind;
  p.shape = shape;
  p.alpha = alpha;
  p.omega = omega;
  p.tau = job_.tau;
  p.k = step_divisor(omega, dt_);
  return p;
}

std::vector<ReplicaParameters> Scheduler::replicas(std::int64_t slip) const {
  std::vector<ReplicaParameters> out;
  for (const auto kind : job_.kinds)
    for (const auto shape : job_.shapes)
      for (const double alpha : job_.alphas) {
        for (const double omega : grid_) out.push_back(parameters(kind, shape, alpha, omega));
        if (const auto added = added_omegas_.find({trajectory_, slip, kind, shape, alpha}); added != added_omegas_.end())
          for (const double omega : added->second) out.push_back(parameters(kind, shape, alpha, omega));
      }
  return out;
}

void Scheduler::record(const std::vector<ReplicaResult>& rows, const std::vector<RelaxResult>& relaxations) {
  for (const auto& r : rows) {
    done_.insert(replica_key(r));
    if (job_.refine) samples_[curve_of(r)][r.fork_step] = r.dx_top;
    if (job_.frequency_refine) responses_[group_of(curve_of(r))][r.pulse.omega][r.fork_step] = r.response;
  }
  for (const auto& r : relaxations) relax_done_.insert({r.slip, r.fork_step, r.window, r.every});
}

void Scheduler::adopt(const ResultsContent& stored) {
  const auto mine = [this](const auto& item) { return item.trajectory == trajectory_; };
  std::vector<ReplicaResult> rows;
  std::vector<RelaxResult> relaxations;
  std::copy_if(stored.results.begin(), stored.results.end(), std::back_inserter(rows), mine);
  std::copy_if(stored.relaxations.begin(), stored.relaxations.end(), std::back_inserter(relaxations), mine);
  record(rows, relaxations);
  // a stored frequency off the grid is one pulses.refine added
  if (job_.frequency_refine)
    for (const auto& r : rows)
      if (std::find(grid_.begin(), grid_.end(), r.pulse.omega) == grid_.end())
        added_omegas_[group_of(curve_of(r))].insert(r.pulse.omega);
  std::copy_if(stored.failed.begin(), stored.failed.end(), std::back_inserter(failed_), mine);
  for (const auto& slip : stored.slips)
    if (mine(slip)) stored_slips_[slip.index] = slip;
}

std::size_t Scheduler::select(const SlipRecord& slip, std::int64_t last_snapshot_step) {
  selected_[slip.index] = slip;
  selected_[slip.index].trajectory = trajectory_;
  const std::vector<ReplicaParameters> wanted = replicas(slip.index);
  const std::size_t queued_before = queue_.size();
  std::vector<std::int64_t>& grid_forks = grid_forks_[slip.index];
  for (const std::int64_t fork_step : fork_steps(job_, slip.t_start, slip.window_start, dt_)) {
    if (static_cast<double>(fork_step) * dt_ <= slip.t_start) grid_forks.push_back(fork_step);
    Task task{trajectory_, slip.index, fork_step, {}, false};
    for (const auto& p : wanted)
      if (!done_.count(replica_key(trajectory_, slip.index, fork_step, p))) task.replicas.push_back(p);
    if (job_.relax) task.relax = !relax_done_.count({slip.index, fork_step, job_.relax->window, job_.relax->every});
    ++tasks_total_;
    if (task.replicas.empty() && !task.relax) {
      ++tasks_done_;
      continue;
    }
    // a task that failed before is tried again: its old failure goes
    std::erase_if(failed_, [&](const FailedTask& f) { return f.slip == slip.index && f.fork_step == fork_step; });
    if (fork_step > last_snapshot_step) deferred_.push_back(task);
    else queue_.push_back(task);
    count_pending(task, +1);
  }
  // curves and groups whose grid is stored already (a resumed sweep) refine at once
  std::set<GroupKey> groups;
  for (const auto& p : wanted) {
    refine(curve_of(trajectory_, slip.index, p));
    groups.insert(group_of(curve_of(trajectory_, slip.index, p)));
  }
  for (const auto& group : groups) refine_frequency(group);
  return queue_.size() - queued_before;
}

void Scheduler::release(std::int64_t last_snapshot_step) {
  for (auto it = deferred_.begin(); it != deferred_.end();) {
    if (it->fork_step <= last_snapshot_step) {
      queue_.push_back(*it);
      it = deferred_.erase(it);
    } else {
      ++it;
    }
  }
}

std::size_t Scheduler::drop_deferred() {
  const std::size_t n = deferred_.size();
  tasks_total_ -= n;
  deferred_.clear();
  return n;
}

std::size_t Scheduler::queued(std::int64_t slip) const {
  return static_cast<std::size_t>(std::count_if(queue_.begin(), queue_.end(), [slip](const Task& t) { return t.slip == slip; }));
}

std::optional<Task> Scheduler::next() {
  if (queue_.empty()) return std::nullopt;
  Task task = std::move(queue_.front());
  queue_.pop_front();
  return task;
}

std::optional<Task> Scheduler::next_preferred(const std::function<bool(const Task&)>& preferred) {
  const auto end = queue_.begin() + static_cast<std::ptrdiff_t>(std::min(queue_.size(), kPreferredWindow));
  const auto found = std::find_if(queue_.begin(), end, preferred);
  if (found == end) return std::nullopt;
  Task task = std::move(*found);
  queue_.erase(found);
  return task;
}

void Scheduler::completed(const Task& task, const TaskResult& result) {
  record(result.rows, result.relaxations);
  ++tasks_done_;
  finished(task, true);
}

void Scheduler::failed(const Task& task, const std::string& message) {
  failed_.push_back({trajectory_, task.slip, task.fork_step, message});
  ++tasks_done_;
  finished(task, false);
}

std::vector<SlipRecord> Scheduler::slips() const {
  // slips selected by an earlier version of the job keep their rows
  std::map<std::int64_t, SlipRecord> all = stored_slips_;
  for (const auto& [index, slip] : selected_) all[index] = slip;
  std::vector<SlipRecord> out;
  for (const auto& [index, slip] : all) out.push_back(slip);
  return out;
}

// forks.refine. A curve's next fork time is decided from its stored
// responses alone, and only once none of its replicas is queued or running:
// the fork steps it gets are then those of the bisection from the grid
// (refinement_step), whatever the rank count, the order tasks finish in,
// or where an earlier run was killed.
bool Scheduler::before_slip(const Task& task) const {
  const auto it = selected_.find(task.slip);
  return it != selected_.end() && static_cast<double>(task.fork_step) * dt_ <= it->second.t_start;
}

bool Scheduler::on_frequency_grid(const Task& task) const {
  const auto it = grid_forks_.find(task.slip);
  return it != grid_forks_.end() && std::binary_search(it->second.begin(), it->second.end(), task.fork_step);
}

void Scheduler::count_pending(const Task& task, int delta) {
  if (job_.refine && before_slip(task))
    for (const auto& p : task.replicas) pending_[curve_of(trajectory_, task.slip, p)] += delta;
  if (job_.frequency_refine && on_frequency_grid(task))
    for (const auto& p : task.replicas) group_pending_[group_of(curve_of(trajectory_, task.slip, p))] += delta;
}

// A task ended (stored, or failed: then its curves and groups refine no further in this run).
void Scheduler::finished(const Task& task, bool ok) {
  count_pending(task, -1);
  if (job_.refine && before_slip(task))
    for (const auto& p : task.replicas) {
      const CurveKey curve = curve_of(trajectory_, task.slip, p);
      if (!ok) blocked_.insert(curve);
      refine(curve);
    }
  if (job_.frequency_refine && on_frequency_grid(task))
    for (const auto& p : task.replicas) {
      const GroupKey group = group_of(curve_of(trajectory_, task.slip, p));
      if (!ok) group_blocked_.insert(group);
      refine_frequency(group);
    }
}

void Scheduler::refine(const CurveKey& curve) {
  if (!job_.refine || blocked_.count(curve)) return;
  if (const auto p = pending_.find(curve); p != pending_.end() && p->second > 0) return;
  const auto found = samples_.find(curve);
  if (found == samples_.end()) return;
  const SlipRecord& slip = selected_.at(curve.slip);
  std::vector<std::int64_t> steps;
  std::vector<double> dx;
  for (const auto& [step, value] : found->second)
    if (static_cast<double>(step) * dt_ <= slip.t_start) {
      steps.push_back(step);
      dx.push_back(value);
    }
  const auto next_step = refinement_step(steps, dx, dt_, slip.t_start, job_.beta * slip.size, job_.rule, *job_.refine);
  if (!next_step) return;
  add_replica(curve.slip, *next_step, parameters(curve.kind, curve.shape, curve.alpha, curve.omega));
}

// pulses.refine. A group's next frequency is decided from its responses at
// the grid's forks alone, and only once none of its replicas there is queued
// or running, so its frequencies are those of the bisection from the grid
// (refinement_frequencies) whatever the rank count, the order tasks finish in,
// or where an earlier run was killed.
void Scheduler::refine_frequency(const GroupKey& group) {
  if (!job_.frequency_refine || group_blocked_.count(group)) return;
  if (const auto p = group_pending_.find(group); p != group_pending_.end() && p->second > 0) return;
  const auto forks = grid_forks_.find(group.slip);
  if (forks == grid_forks_.end() || forks->second.empty()) return;
  std::set<double> grid(grid_.begin(), grid_.end());
  if (const auto added = added_omegas_.find(group); added != added_omegas_.end()) grid.insert(added->second.begin(), added->second.end());
  const std::vector<double> omegas(grid.begin(), grid.end());
  const auto& by_omega = responses_[group];  // made empty when none is stored
  std::vector<std::vector<double>> responses;
  for (const std::int64_t fork : forks->second) {
    std::vector<double> row;
    for (const double omega : omegas) {
      double value = NAN;  // not stored (yet)
      if (const auto w = by_omega.find(omega); w != by_omega.end())
        if (const auto f = w->second.find(fork); f != w->second.end()) value = f->second;
      row.push_back(value);
    }
    responses.push_back(std::move(row));
  }
  const std::vector<double> added = refinement_frequencies(omegas, responses, *job_.frequency_refine);
  for (const double omega : added) {
    added_omegas_[group].insert(omega);
    const ReplicaParameters p = parameters(group.kind, group.shape, group.alpha, omega);
    for (const std::int64_t fork : forks->second) {
      add_replica(group.slip, fork, p);
      ++group_pending_[group];
    }
  }
}

void Scheduler::add_replica(std::int64_t slip, std::int64_t fork_step, const ReplicaParameters& p) {
  // with the other replicas that want this fork and are not started yet: one
  // replay, one shared reference
  auto task = std::find_if(queue_.begin(), queue_.end(),
                           [&](const Task& t) { return t.slip == slip && t.fork_step == fork_step; });
  if (task == queue_.end()) {
    // ahead of the grid's tasks: a bisection is a chain, started as early as it can be
    queue_.push_front(Task{trajectory_, slip, fork_step, {}, false});
    task = queue_.begin();
    ++tasks_total_;
    std::erase_if(failed_, [&](const FailedTask& f) { return f.slip == slip && f.fork_step == fork_step; });
  }
  task->replicas.push_back(p);
  if (job_.refine && static_cast<double>(fork_step) * dt_ <= selected_.at(slip).t_start) ++pending_[curve_of(trajectory_, slip, p)];
}

ReplayedSweep replay(Scheduler scheduler, int workers, const std::function<double(const Task&)>& duration,
                     const std::function<TaskResult(const Task&)>& outcome, double per_result) {
  return replay_units<Task>(
      workers, [&scheduler] { return scheduler.next(); }, duration,
      [&](const Task& task) { scheduler.completed(task, outcome(task)); }, per_result);
}

}  // namespace slipfork
