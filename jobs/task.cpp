#include "jobs/task.hpp"

#include <chrono>
#include <set>

#include "jobs/driver.hpp"
#include "replica/fork.hpp"
#include "replica/replica.hpp"
#include "storage/trajectory_file.hpp"

namespace slipfork {

namespace {

// Forks kept per rank: a few MB each for the full scene.
constexpr std::size_t kCachedForks = 32;

}  // namespace

TaskResult run_task(const SweepJob& job, const Task& task, TaskCache& cache) {
  const auto start = std::chrono::steady_clock::now();
  TaskResult out;
  if (cache.trajectory != task.trajectory) cache = TaskCache{task.trajectory, {}, {}};
  auto cached = cache.forks.find(task.fork_step);
  if (cached == cache.forks.end()) {
    if (cache.forks.size() >= kCachedForks) cache = TaskCache{task.trajectory, {}, {}};
    const TrajectoryFile file(job.trajectories.at(static_cast<std::size_t>(task.trajectory)).file);
    cached = cache.forks.emplace(task.fork_step, fork_at_step(file, task.fork_step)).first;
    out.replica_steps = static_cast<double>(cached->second.replayed_steps);
  }
  const ForkPoint& fork = cached->second;
  const double base_steps = job.tau / fork.config.run.dt;
  std::vector<Perturbation> perturbations;
  for (const auto& parameters : task.replicas) {
    Perturbation p;
    static_cast<ReplicaParameters&>(p) = parameters;
    p.plates = job.plates;
    perturbations.push_back(p);
  }
  // The fork's replicas together: batched by step divisor, one reference per k
  // (none when an earlier task at this fork ran it).
  std::set<std::int64_t> references;
  for (const auto& p : perturbations)
    if (!cache.references.find(fork, p.k, p.tau)) references.insert(p.k);
  const std::vector<Response> responses =
      respond_all(fork, perturbations, cache.references, job.solo_replicas ? ReplicaMode::Solo : ReplicaMode::Batched);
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
  out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return out;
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
