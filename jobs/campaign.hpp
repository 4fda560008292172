// A sweep's decisions over all its trajectories: which trajectory is driven
// next and how far, which slips each drive's series rows select, and, through
// each trajectory's Scheduler, which fork tasks follow. No MPI, no files, no
// clock: rank 0 feeds it what happened and it answers with work, so a whole
// campaign can be replayed on any number of workers (replay below).
#pragma once
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <variant>
#include <vector>

#include "analysis/slips.hpp"
#include "jobs/job.hpp"
#include "jobs/scheduler.hpp"
#include "jobs/selection.hpp"
#include "jobs/task.hpp"

namespace slipfork {

// One unit of work: a fork task or a drive task.
using Work = std::variant<Task, DriveTask>;

// A trajectory as the job starts: its scene and what its file already holds.
struct TrajectoryStart {
  Config scene;  // the file's own when it exists
  bool exists = false;
  std::int64_t step = 0;            // its newest snapshot (when it exists)
  std::int64_t snapshot_every = 0;  // steps (when it exists)
  Series history;                   // its series up to `step`
};

// Each trajectory's frequencies adopt those of its stored results
// (adopt_stored_omegas), before the schedulers are made.
void adopt_stored_omegas(SweepJob& job, const ResultsContent& stored);

class CampaignScheduler {
 public:
  // job: its omegas already adopted from the stored results (when any).
  // say: where the decisions are told (a selected slip, a drive done).
  CampaignScheduler(const SweepJob& job, const std::vector<TrajectoryStart>& starts, const ResultsContent* stored,
                    std::function<void(const std::string&)> say);
  ~CampaignScheduler();
  CampaignScheduler(const CampaignScheduler&) = delete;
  CampaignScheduler& operator=(const CampaignScheduler&) = delete;

  // Drives first (the forks wait for them), one at a time per trajectory,
  // each from where its file ends to the next multiple of its span; then
  // forks, by trajectory: the first that `preferred` accepts when it is
  // given and accepts one (Scheduler::next_preferred), else the first in the
  // queues' order.
  std::optional<Work> next(const std::function<bool(const Task&)>& preferred = {});
  // A drive task ended with these rows: its slips are selected and their
  // forks queued.
  void driven(const DriveTask& task, const DriveResult& result);
  void completed(const Task& task, const TaskResult& result);
  void failed(const Task& task, const std::string& message);

  // No drive is running or needed and no fork task is queued or deferred.
  bool exhausted() const;
  bool driving() const;  // some trajectory is still to be driven (or is being driven)

  std::vector<TrajectoryRecord> records() const;  // as the results file lists them
  std::vector<SlipRecord> slips() const;
  std::vector<FailedTask> failures() const;
  std::size_t size() const { return trajectories_.size(); }
  std::size_t tasks_done() const;
  std::size_t tasks_total() const;
  std::size_t tasks_left() const;  // queued or deferred
  std::size_t tasks_queued() const;
  std::size_t tasks_queued(std::int64_t trajectory, std::int64_t slip) const;  // of one slip
  double driven_to(std::size_t trajectory) const;  // the time its file reaches
  double earliest_driving() const;                 // the least of those still driving (until when none)

 private:
  struct Trajectory;
  bool needs_drive(const Trajectory& t) const;
  void observe(Trajectory& t, double time, double vx, double x);
  void finish_selection(Trajectory& t);
  void select(Trajectory& t, const SlipRecord& slip);

  const SweepJob& job_;
  std::function<void(const std::string&)> say_;
  std::vector<std::unique_ptr<Trajectory>> trajectories_;
};

// The campaign replayed (jobs/replay.hpp) from each unit's duration and
// outcome: a drive's series rows, a fork task's rows (for the refinements).
ReplayedSweep replay(CampaignScheduler& scheduler, int workers, const std::function<double(const Work&)>& duration,
                     const std::function<DriveResult(const DriveTask&)>& drive_outcome,
                     const std::function<TaskResult(const Task&)>& task_outcome, double per_result = 0);

}  // namespace slipfork
