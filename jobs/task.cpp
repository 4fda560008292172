#include "jobs/task.hpp"

#include <algorithm>
#include <chrono>
#include <set>

#include "jobs/driver.hpp"
#include "replica/fork.hpp"
#include "replica/replica.hpp"
#include "storage/trajectory_file.hpp"

namespace slipfork {

namespace {

// The fork at `step`: replayed from the latest fork in `cache` before it when
// no snapshot lies between them (the same bits in fewer steps), else from the
// file's snapshot.
ForkPoint fork_for(const TrajectoryFile& file, std::int64_t step, const TaskCache& cache) {
  auto earlier = cache.forks.upper_bound(step);
  if (earlier != cache.forks.begin()) {
    --earlier;
    const auto snapshots = file.snapshot_steps();
    const auto next = std::upper_bound(snapshots.begin(), snapshots.end(), earlier->first);
    if (next != snapshots.end() && *next > step) return fork_after(earlier->second, step);
  }
  return fork_at_step(file, step);
}

// The task's fork, from `cache` or replayed (then the replay's steps are
// added to `replica_steps`).
const ForkPoint& task_fork(const SweepJob& job, const Task& task, TaskCache& cache, double& replica_steps) {
  auto cached = cache.forks.find(task.fork_step);
  if (cached == cache.forks.end()) {
    const TrajectoryFile file(job.trajectories.at(static_cast<std::size_t>(task.trajectory)).file);
    cached = cache.forks.emplace(task.fork_step, fork_for(file, task.fork_step, cache)).first;
    replica_steps += static_cast<double>(cached->second.replayed_steps);
  }
  return cached->second;
}

// Empties `cache` when it serves another trajectory; its forks when it has
// no room for `forks` more, its references when they reach their bound.
void make_room(TaskCache& cache, std::int64_t trajectory, std::size_t forks) {
  if (cache.trajectory != trajectory) {
    cache.trajectory = trajectory;
    cache.forks.clear();
    cache.references = ReferenceCache{};
  }
  // the forks of one trajectory are of one size, near enough: the first one's
  const std::size_t each = cache.forks.empty() ? 0 : array_bytes(cache.forks.begin()->second.state);
  const std::size_t count = cache.forks.size() + forks;
  if (count > cache.max_forks || count * each > cache.max_fork_bytes) cache.forks.clear();
  if (cache.references.size() >= cache.max_references) cache.references = ReferenceCache{};
}

std::vector<Perturbation> perturbations_of(const SweepJob& job, const Task& task) {
  std::vector<Perturbation> out;
  for (const auto& parameters : task.replicas) {
    Perturbation p;
    static_cast<ReplicaParameters&>(p) = parameters;
    p.plates = job.plates;
    out.push_back(p);
  }
  return out;
}

// The step divisors whose reference replica the task's fork still needs.
std::set<std::int64_t> references_needed(const ForkPoint& fork, const std::vector<Perturbation>& ps,
                                         const ReferenceCache& references) {
  std::set<std::int64_t> out;
  for (const auto& p : ps)
    if (!references.find(fork, p.k, p.tau)) out.insert(p.k);
  return out;
}

// The task's rows from its responses (and its relaxation replica, run here);
// the replica steps they took, each reference in `references` counted once.
void task_rows(const SweepJob& job, const Task& task, const ForkPoint& fork, const std::vector<Response>& responses,
               std::set<std::int64_t> references, TaskResult& out) {
  const double base_steps = job.tau / fork.config.run.dt;
  for (std::size_t n = 0; n < task.replicas.size(); ++n) {
    const Response& r = responses[n];
    out.replica_steps += base_steps * static_cast<double>(r.k) * (references.erase(r.k) ? 2.0 : 1.0);
    ReplicaResult row;
    row.trajectory = task.trajectory;
    row.slip = task.slip;
    row.fork_step = task.fork_step;
    row.t = fork.time;
    row.pulse = task.replicas[n];
    row.pulse.k = r.k;
    row.dx_top = r.dX;
    row.dz_top = r.dZ;
    row.response = r.dX / r.normalisation;
    row.norm = r.normalisation;
    row.layers = r.layers;
    out.rows.push_back(std::move(row));
  }
  if (task.relax) {
    const Relaxation r = relax(fork, job.relax->window, job.relax->every);
    out.replica_steps += job.relax->window / fork.config.run.dt;
    out.relaxations.push_back(
        {task.trajectory, task.slip, task.fork_step, fork.time, job.relax->window, job.relax->every, r.lag, r.C, {}});
  }
}

ReplicaMode replica_mode(const SweepJob& job) { return job.solo_replicas ? ReplicaMode::Solo : ReplicaMode::Batched; }

// Tasks of one trajectory, their replicas together (batched by step divisor
// across their forks, one reference per fork and k, none when an earlier
// task at that fork ran it); their wall time shared out by replica steps.
std::vector<TaskResult> run_together(const SweepJob& job, const std::vector<Task>& tasks, TaskCache& cache) {
  const auto start = std::chrono::steady_clock::now();
  std::set<std::int64_t> steps;
  for (const Task& task : tasks) {
    if (task.trajectory != tasks.front().trajectory) throw std::invalid_argument("run_tasks: tasks of one trajectory");
    steps.insert(task.fork_step);
  }
  std::size_t missing = 0;
  for (const std::int64_t step : steps) missing += cache.forks.count(step) ? 0 : 1;
  make_room(cache, tasks.front().trajectory, missing);
  std::vector<TaskResult> results(tasks.size());
  // the forks in step order, so that each can replay from the one before it
  std::vector<std::size_t> by_step(tasks.size());
  for (std::size_t t = 0; t < tasks.size(); ++t) by_step[t] = t;
  std::stable_sort(by_step.begin(), by_step.end(),
                   [&](std::size_t a, std::size_t b) { return tasks[a].fork_step < tasks[b].fork_step; });
  for (const std::size_t t : by_step) task_fork(job, tasks[t], cache, results[t].replica_steps);
  std::vector<ForkReplicas> work;
  std::vector<std::set<std::int64_t>> references;
  for (std::size_t t = 0; t < tasks.size(); ++t) {
    const ForkPoint& fork = cache.forks.at(tasks[t].fork_step);
    work.push_back({&fork, perturbations_of(job, tasks[t])});
    // a reference two tasks at one fork share counts for the first
    std::set<std::int64_t> needed = references_needed(fork, work.back().perturbations, cache.references);
    for (std::size_t u = 0; u < t; ++u)
      if (tasks[u].fork_step == tasks[t].fork_step)
        for (const std::int64_t k : references[u]) needed.erase(k);
    references.push_back(std::move(needed));
  }
  const auto responses = respond_all(work, cache.references, replica_mode(job));
  double total_steps = 0;
  for (std::size_t t = 0; t < tasks.size(); ++t) {
    task_rows(job, tasks[t], *work[t].fork, responses[t], references[t], results[t]);
    total_steps += results[t].replica_steps;
  }
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  for (TaskResult& result : results)
    result.seconds = tasks.size() == 1 ? seconds
                     : total_steps > 0 ? seconds * result.replica_steps / total_steps
                                       : seconds / static_cast<double>(tasks.size());
  return results;
}

}  // namespace

TaskResult run_task(const SweepJob& job, const Task& task, TaskCache& cache) {
  return std::move(run_together(job, {task}, cache).front());
}

std::vector<TaskOutcome> run_tasks(const SweepJob& job, const std::vector<Task>& tasks, TaskCache& cache) {
  std::vector<TaskOutcome> outcomes(tasks.size());
  if (tasks.size() > 1) {
    try {
      std::vector<TaskResult> results = run_together(job, tasks, cache);
      for (std::size_t t = 0; t < tasks.size(); ++t) outcomes[t].result = std::move(results[t]);
      return outcomes;
    } catch (const std::exception&) {
      // each task alone, so that a failure is its own task's
    }
  }
  for (std::size_t t = 0; t < tasks.size(); ++t) {
    try {
      outcomes[t].result = run_task(job, tasks[t], cache);
    } catch (const std::exception& e) {
      outcomes[t].failure = e.what();
    }
  }
  return outcomes;
}

DriveResult run_drive(const SweepJob& job, const DriveTask& task) {
  const auto start = std::chrono::steady_clock::now();
  const TrajectorySpec& spec = job.trajectories.at(static_cast<std::size_t>(task.trajectory));
  DriverOptions options{spec.file, spec.scene, job.snapshot_every, job.series_every};
  options.quiet = task.from_step >= 0;  // its first drive told
  TrajectoryDriver driver(options);
  DriveResult out;
  if (task.from_step < 0) {
    const Series& first = driver.history();
    for (std::size_t k = 0; k < first.size(); ++k) out.rows.push_back({first.t[k], first.V_x[k], first.X[k]});
  } else if (driver.engine().step_count() != task.from_step) {
    throw InputError(spec.file + ": ends at step " + std::to_string(driver.engine().step_count()) + ", not at step " +
                     std::to_string(task.from_step) + " where this sweep left it: is another process driving it?");
  }
  while (driver.engine().step_count() < task.to_step)
    if (const auto sample = driver.advance(task.to_step)) out.rows.push_back({sample->t, sample->V_x, sample->X});
  out.step = driver.engine().step_count();
  out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return out;
}

}  // namespace slipfork
