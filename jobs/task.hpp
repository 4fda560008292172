// A sweep's unit of work: one fork with every replica it still needs, so the
// fork's reference replica is shared by all of them (ReferenceCache) and the
// replay to the fork step is done once, instead of once per frequency.
#pragma once
#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "base/records.hpp"
#include "jobs/job.hpp"
#include "replica/fork.hpp"
#include "replica/replica.hpp"

namespace slipfork {

struct Task {
  std::int64_t trajectory = 0;  // its index in job.trajectories
  std::int64_t slip = 0, fork_step = 0;
  std::vector<ReplicaParameters> replicas;
  bool relax = false;  // the fork's relaxation replica is still needed
};

// What one task computed, and how many replica steps it took.
struct TaskResult {
  std::vector<ReplicaResult> rows;
  std::vector<RelaxResult> relaxations;  // none or one
  double replica_steps = 0;
  double seconds = 0;  // its wall time
};

// What a rank keeps between its tasks: the forks it replayed and their
// reference replicas, so a later task at the same fork (a refinement's)
// replays nothing and shares the reference. Bounded; a miss recomputes the
// same bits, so what it holds changes no result.
//
// Its bounds: a fork of the full scene is a few hundred kB, a reference tens
// of kB. A job's refinements come back to forks of its grid after hundreds
// of other forks (every slip's grid first), so a rank keeps that many (fewer
// of a larger scene: max_fork_bytes of them), and its references longer:
// with its fork gone, a task there still runs no reference again. Past a
// bound, all the forks (the references) go.
struct TaskCache {
  std::int64_t trajectory = -1;             // whose forks these are
  std::map<std::int64_t, ForkPoint> forks;  // by fork step
  ReferenceCache references;
  std::size_t max_forks = 256, max_fork_bytes = std::size_t{256} << 20, max_references = 1024;
};

// Every replica of one task, on this rank: reads the fork from its
// trajectory's file unless `cache` holds it.
TaskResult run_task(const SweepJob& job, const Task& task, TaskCache& cache);

// Several fork tasks of one trajectory on this rank, their replicas run
// together (respond_all over their forks), so that groups of one step
// divisor smaller than a batch fill its lanes across the forks; each task's
// result the same bits as run_task's. When anything fails, each task is run
// alone, so that a failure is its own task's.
struct TaskOutcome {
  std::optional<TaskResult> result;
  std::string failure;  // without a result: why
};
std::vector<TaskOutcome> run_tasks(const SweepJob& job, const std::vector<Task>& tasks, TaskCache& cache);

// The other unit of work: one trajectory of the job driven on, from the
// newest snapshot in its file (or prepared anew) to `to_step`, a snapshot
// written there. The snapshot grid and the drive's bits do not depend on
// where a drive task starts or ends.
struct DriveTask {
  std::int64_t trajectory = 0;
  std::int64_t from_step = -1;  // where its file ends now; -1: no file yet (it is prepared first)
  std::int64_t to_step = 0;
};
struct SeriesPoint {
  double t, V_x, X;  // what slip detection reads
};
struct DriveResult {
  std::vector<SeriesPoint> rows;  // the series rows past from_step (with a new file, its first row too)
  std::int64_t step = 0;          // the step reached, a snapshot on disk
  double seconds = 0;             // its wall time
};
// InputError when the file does not end at from_step (another process drove it).
DriveResult run_drive(const SweepJob& job, const DriveTask& task);

}  // namespace slipfork
