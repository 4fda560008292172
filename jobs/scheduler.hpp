// The sweep's decisions, and nothing else: which fork tasks a selected slip
// gives, which wait for the drive, the queue's order, and the bisections of
// forks.refine (fork times) and pulses.refine (frequencies). No MPI, no files, no clock: the master feeds it what happened
// and it answers with tasks, so any order of events can be replayed.
#pragma once
#include <cstdint>
#include <deque>
#include <functional>
#include <list>
#include <map>
#include <optional>
#include <set>
#include <string>
#include <tuple>
#include <vector>

#include "jobs/job.hpp"
#include "jobs/replay.hpp"
#include "jobs/task.hpp"
#include "storage/results_file.hpp"

namespace slipfork {

class Scheduler {
 public:
  // The forks of one trajectory of the job (its index in job.trajectories).
  // job: its omegas already adopted from any stored results; dt of the trajectory.
  Scheduler(const SweepJob& job, double dt, std::int64_t trajectory = 0);

  // What the results file already holds (a resumed job), the rows of this
  // trajectory: done replicas are not scheduled again, stored responses take
  // part in forks.refine.
  void adopt(const ResultsContent& stored);

  // A slip is selected: its fork tasks are queued, those after the last
  // snapshot on disk deferred until release() (a fork replays from the
  // snapshot before it). Returns the number queued now.
  std::size_t select(const SlipRecord& slip, std::int64_t last_snapshot_step);
  // Deferred tasks at or before the snapshot now on disk join the queue.
  void release(std::int64_t last_snapshot_step);
  // Driving ended: the deferred tasks will never be reached. Returns their number.
  std::size_t drop_deferred();

  // The next task to hand out, in the queue's order.
  std::optional<Task> next();
  // The first of the first kPreferredWindow queued tasks that `preferred`
  // accepts; none when it accepts none of them. Tasks at forks run before
  // are those the refinements add, at the queue's front (add_replica), so
  // handing out a task costs no pass over a long queue.
  static constexpr std::size_t kPreferredWindow = 512;
  std::optional<Task> next_preferred(const std::function<bool(const Task&)>& preferred);
  // A task's result is stored / the task failed with `message`.
  void completed(const Task& task, const TaskResult& result);
  void failed(const Task& task, const std::string& message);

  bool queue_empty() const { return queue_.empty(); }
  std::size_t queued() const { return queue_.size(); }
  std::size_t queued(std::int64_t slip) const;  // of one slip
  std::size_t deferred() const { return deferred_.size(); }
  std::size_t tasks_total() const { return tasks_total_; }
  std::size_t tasks_done() const { return tasks_done_; }
  const std::vector<FailedTask>& failures() const { return failed_; }
  std::int64_t trajectory() const { return trajectory_; }
  // Every slip with rows: those of earlier runs and the ones selected now.
  std::vector<SlipRecord> slips() const;

 private:
  // what stored rows and relaxations tell: done replicas, and the responses the refinements read
  void record(const std::vector<ReplicaResult>& rows, const std::vector<RelaxResult>& relaxations);
  ReplicaParameters parameters(PulseKind kind, PulseShape shape, double alpha, double omega) const;
  // every replica a fork of this slip needs: the grid's and the frequencies pulses.refine added
  std::vector<ReplicaParameters> replicas(std::int64_t slip) const;
  bool before_slip(const Task& task) const;
  // a fork of the slip's grid at or before it: what pulses.refine averages over
  bool on_frequency_grid(const Task& task) const;
  void count_pending(const Task& task, int delta);
  void finished(const Task& task, bool ok);
  void refine(const CurveKey& curve);
  void refine_frequency(const GroupKey& group);
  // adds replica p of `slip` at fork_step: to its queued task, or to a new one at the queue's front
  void add_replica(std::int64_t slip, std::int64_t fork_step, const ReplicaParameters& p);

  SweepJob job_;
  double dt_;
  std::int64_t trajectory_;
  std::vector<double> grid_;  // this trajectory's frequencies (a variant's pulses.omega, or [pulses]'s)
  std::map<std::int64_t, SlipRecord> stored_slips_, selected_;
  std::set<ReplicaKey> done_;
  std::set<std::tuple<std::int64_t, std::int64_t, double, std::int64_t>> relax_done_;  // slip, fork step, window, every
  std::map<CurveKey, std::map<std::int64_t, double>> samples_;  // forks.refine: fork step -> dx_top
  std::map<CurveKey, int> pending_;                             // its replicas queued or running
  std::set<CurveKey> blocked_;                                  // a task of it failed in this run
  // pulses.refine: the frequencies added (or found stored) per group, the
  // responses at the grid's forks, the replicas of each group queued or running
  // there, and the groups a failed task stopped
  std::map<GroupKey, std::set<double>> added_omegas_;
  std::map<GroupKey, std::map<double, std::map<std::int64_t, double>>> responses_;
  std::map<GroupKey, int> group_pending_;
  std::set<GroupKey> group_blocked_;
  std::map<std::int64_t, std::vector<std::int64_t>> grid_forks_;  // per selected slip, at or before t_s
  std::vector<FailedTask> failed_;
  std::deque<Task> queue_;
  std::list<Task> deferred_;
  std::size_t tasks_total_ = 0, tasks_done_ = 0;
};

// A sweep of one trajectory replayed (jobs/replay.hpp) from each task's
// duration and its result (for the refinements), the trajectory driven already.
ReplayedSweep replay(Scheduler scheduler, int workers, const std::function<double(const Task&)>& duration,
                     const std::function<TaskResult(const Task&)>& outcome, double per_result = 0);

}  // namespace slipfork
