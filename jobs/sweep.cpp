#include "jobs/sweep.hpp"

#include <H5public.h>  // H5_HAVE_THREADSAFE
#include <mpi.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <deque>
#include <filesystem>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <thread>
#include <variant>

#include "analysis/slips.hpp"
#include "jobs/campaign.hpp"
#include "jobs/driver.hpp"
#include "jobs/exit_codes.hpp"
#include "jobs/file_lock.hpp"
#include "jobs/job_size.hpp"
#include "jobs/progress.hpp"
#include "jobs/reduce.hpp"
#include "jobs/scheduler.hpp"
#include "jobs/selection.hpp"
#include "jobs/transport.hpp"

namespace slipfork {
namespace {

// Rank 0 runs its own tasks on a thread beside the one that serves the
// workers when HDF5 may be called from two threads at once.
#ifdef H5_HAVE_THREADSAFE
constexpr bool kTaskThread = true;
#else
constexpr bool kTaskThread = false;
#endif

bool exists(const std::string& path) {
  std::error_code ignored;
  return std::filesystem::exists(path, ignored);
}

// A unit of work as one rank runs it: a drive task, or fork tasks of one
// trajectory run together (run_tasks); and its result.
using Unit = std::variant<std::vector<Task>, DriveTask>;
using UnitResult = std::variant<std::vector<TaskOutcome>, DriveResult>;

UnitResult run_unit(const SweepJob& job, const Unit& unit, TaskCache& cache) {
  if (const auto* drive = std::get_if<DriveTask>(&unit)) return run_drive(job, *drive);
  return run_tasks(job, std::get<std::vector<Task>>(unit), cache);
}

// Rank 0: hands the trajectories' drive tasks and their forks' tasks to the
// workers (and to itself), observes the slips each drive reports, and writes
// every result.
class Master {
 public:
  Master(const SweepJob& job, std::vector<std::string> computed_by)
      : job_(job), ranks_(static_cast<int>(computed_by.size())), computed_by_(std::move(computed_by)), lock_(job.results),
        ran_(computed_by_.size()) {
    // Refuse a conflicting job before anything is touched.
    std::optional<ResultsContent> stored;
    if (exists(job.results)) {
      stored = read_results(job.results);
      const auto conflicts = conflicting_keys(parse_job(stored->job_text, stored->job_origin), job);
      if (!conflicts.empty()) {
        std::string keys;
        for (const auto& k : conflicts) keys += (keys.empty() ? "" : ", ") + k;
        throw InputError(job.origin + ": conflicts with the results stored in " + job.results + " (keys " + keys +
                         "); change them back, or write to a new output.file");
      }
      adopt_stored_omegas(job_, *stored);
      results_exist_ = true;
    }
    std::vector<TrajectoryStart> starts;
    for (const auto& spec : job_.trajectories) {
      TrajectoryStart start;
      if (const auto progress = trajectory_progress(spec.file, spec.scene)) {
        start = {progress->config, true, progress->step, progress->snapshot_every, progress->history};
      } else {
        start.scene = spec.scene.value_or(load_config("", {}));
      }
      starts.push_back(std::move(start));
    }
    campaign_.emplace(job_, starts, stored ? &*stored : nullptr,
                      [](const std::string& line) { std::fprintf(stderr, "%s\n", line.c_str()); });
    write({});
  }

  int run() {
    const auto start = std::chrono::steady_clock::now();
    auto last_print = start;
    while (true) {
      if (ranks_ == 1 || !kTaskThread) {
        if (idle()) break;
        if (ranks_ > 1) serve();
        if (auto unit = next_unit(0)) run_locally(std::move(*unit));
        else std::this_thread::sleep_for(std::chrono::milliseconds(1));
      } else {
        if (idle() && !local_) break;
        serve();  // idle workers get work first
        // then rank 0 works too, on a thread of its own, while this one keeps
        // answering the workers: a worker's send of its result completes only
        // once rank 0 receives it, so a rank 0 busy with work of its own
        // would hold each worker for up to two tasks
        const bool collected = collect_local();
        bool started = false;
        if (!local_)
          if (auto unit = next_unit(0)) {
            start_local(std::move(*unit));
            started = true;
          }
        if (!collected && !started) std::this_thread::sleep_for(std::chrono::milliseconds(1));
      }
      const auto now = std::chrono::steady_clock::now();
      if (now - last_print > std::chrono::seconds(5)) {
        last_print = now;
        progress();
      }
    }
    for (int r = 1; r < ranks_; ++r) MPI_Send(nullptr, 0, MPI_DOUBLE, r, kStop, MPI_COMM_WORLD);
    progress();
    // a finished sweep leaves one file per trajectory and one results file
    for (const auto& spec : job_.trajectories) {
      if (!exists(spec.file)) continue;
      const FileLock lock(spec.file);
      TrajectoryFile::compact(spec.file);
    }
    compact_results(job_.results);
    return 0;
  }

 private:
  // One fork task's or drive task's result.
  using WorkResult = std::variant<TaskResult, DriveResult>;

  // Nothing runs, and nothing is left to hand out.
  bool idle() const { return in_flight_ == 0 && !held_ && campaign_->exhausted(); }

  // For `rank`: a task at a fork it ran before comes first, as its cache
  // may hold that fork and its references.
  std::optional<Work> next_work(int rank) {
    std::optional<Work> work = std::move(held_);
    held_.reset();
    const ForksRun& ran = ran_[rank];
    if (!work)
      work = campaign_->next([&ran](const Task& t) { return t.trajectory == ran.trajectory && ran.forks.count(t.fork_step); });
    if (work && std::holds_alternative<Task>(*work) && !first_task_) first_task_ = std::chrono::steady_clock::now();
    return work;
  }
  // The fork tasks other ranks than `asking` still have to run, estimated:
  // each running unit's forks less those its time so far would have run at
  // the mean time per fork task so far (all of them before any has ended).
  double forks_still_running(int asking) const {
    const auto now = std::chrono::steady_clock::now();
    double forks = 0;
    for (const auto& [rank, unit] : running_) {
      if (rank == asking) continue;
      const double done = timed_tasks_ > 0 ? std::chrono::duration<double>(now - unit.start).count() /
                                                 (task_seconds_ / static_cast<double>(timed_tasks_))
                                           : 0.0;
      forks += std::max(0.0, static_cast<double>(unit.forks) - done);
    }
    return forks;
  }
  // The next unit: a drive, or fork tasks of one trajectory's slip (as many as fill
  // the lanes best, more while their replicas are few), fewer when the queue would leave
  // ranks without work (the results do not depend on how tasks are grouped). The
  // rank's share counts the forks other ranks have still to run: they come back
  // for more only after those, so a short queue is not cut into small units as if
  // every rank were waiting for it.
  std::optional<Unit> next_unit(int rank) {
    std::optional<Work> work = next_work(rank);
    if (!work) return std::nullopt;
    if (auto* drive = std::get_if<DriveTask>(&*work)) return Unit{*drive};
    std::vector<Task> tasks{std::move(std::get<Task>(*work))};
    std::size_t replicas = tasks.front().replicas.size();
    const std::size_t running = static_cast<std::size_t>(std::llround(forks_still_running(rank)));
    const std::size_t share = (campaign_->tasks_queued() + running + 1) / static_cast<std::size_t>(ranks_);
    // Tasks of a replica or two (the frequencies pulses.refine adds, one fork
    // task each, their references mostly kept from the grid) fill a batch
    // only over the most forks: a unit takes that many while it holds fewer
    // replicas than one batch's lanes.
    const std::vector<LaneGroup> groups = lane_groups(tasks.front().replicas);
    const std::size_t filled = forks_to_fill(groups, share);
    const auto wanted = [&] { return replicas < kBatchLanes ? kMostForksTogether : filled; };
    // this slip's last forks with these where they would fill their lanes worse alone
    const std::size_t of_slip = 1 + campaign_->tasks_queued(tasks.front().trajectory, tasks.front().slip);
    // asked again as the unit grows: `wanted` falls to `filled` once it holds a batch's lanes
    const auto target = [&] { return forks_for_unit(groups, std::min(wanted(), share), of_slip); };
    while (tasks.size() < target()) {
      std::optional<Work> more = next_work(rank);
      if (!more) break;
      auto* task = std::get_if<Task>(&*more);
      // one slip's forks: another's lie far from them, and share no batch (respond_all)
      if (!task || task->trajectory != tasks.front().trajectory || task->slip != tasks.front().slip) {
        held_ = std::move(more);
        break;
      }
      replicas += task->replicas.size();
      tasks.push_back(std::move(*task));
    }
    // what the rank's cache will hold (it empties when its trajectory changes)
    ForksRun& ran = ran_[rank];
    if (ran.trajectory != tasks.front().trajectory) ran = {tasks.front().trajectory, {}};
    for (const Task& task : tasks) ran.forks.insert(task.fork_step);
    running_[rank] = {std::chrono::steady_clock::now(), tasks.size()};
    return Unit{std::move(tasks)};
  }
  // Each task's outcome, or the drive's result, recorded.
  void record_unit(const Unit& unit, UnitResult& result, int rank) {
    if (const auto* drive = std::get_if<DriveTask>(&unit)) {
      WorkResult driven = std::get<DriveResult>(result);
      record(Work{*drive}, driven, rank);
      return;
    }
    const auto& tasks = std::get<std::vector<Task>>(unit);
    auto& outcomes = std::get<std::vector<TaskOutcome>>(result);
    for (std::size_t t = 0; t < tasks.size(); ++t) {
      if (outcomes[t].result) {
        WorkResult r = std::move(*outcomes[t].result);
        record(Work{tasks[t]}, r, rank);
      } else {
        record_failure(Work{tasks[t]}, outcomes[t].failure);
      }
    }
    unit_ended(rank);
  }
  // The rank's unit of fork tasks has ended, whether its tasks gave results or failed.
  void unit_ended(int rank) { running_.erase(rank); }

  // A result that has arrived joins the next write (flush): every result
  // that arrives while rank 0 writes goes into one write, so rank 0's cost
  // per result falls as the workers multiply. A drive's slips are selected at
  // once; its timing is written for a replay of the sweep.
  void record(const Work& work, WorkResult& result, int rank) {
    if (const auto* drive = std::get_if<DriveTask>(&work)) {
      const DriveResult& driven = std::get<DriveResult>(result);
      campaign_->driven(*drive, driven);
      pending_.timings.push_back({drive->trajectory, -1, drive->from_step, drive->to_step, driven.seconds});
      return;
    }
    const Task& task = std::get<Task>(work);
    TaskResult& rows = std::get<TaskResult>(result);
    // each row records the code and host of the rank that computed it
    for (auto& r : rows.rows) r.computed_by = computed_by_[static_cast<std::size_t>(rank)];
    for (auto& r : rows.relaxations) r.computed_by = computed_by_[static_cast<std::size_t>(rank)];
    replica_steps_ += rows.replica_steps;
    task_seconds_ += rows.seconds;
    ++timed_tasks_;
    pending_.timings.push_back({task.trajectory, task.slip, task.fork_step, -1, rows.seconds});
    pending_.tasks.emplace_back(task, std::move(rows));
  }
  void record_failure(const Work& work, const std::string& message) {
    if (const auto* drive = std::get_if<DriveTask>(&work))
      throw std::runtime_error(job_.trajectories.at(static_cast<std::size_t>(drive->trajectory)).file +
                               ": driving failed: " + message);
    campaign_->failed(std::get<Task>(work), message);
    pending_.failed = true;
  }

  // Writes what has arrived since the last write, in one write, then lets
  // the scheduler see the stored results.
  void flush() {
    if (pending_.tasks.empty() && pending_.timings.empty() && !pending_.failed) return;
    TaskResult all;
    for (const auto& [task, result] : pending_.tasks) {
      all.rows.insert(all.rows.end(), result.rows.begin(), result.rows.end());
      all.relaxations.insert(all.relaxations.end(), result.relaxations.begin(), result.relaxations.end());
    }
    write(all, pending_.timings);
    for (const auto& [task, result] : pending_.tasks) campaign_->completed(task, result);
    pending_ = {};
  }

  void write(const TaskResult& result, const std::vector<TaskTiming>& timings = {}) {
    write_results(job_.results, results_exist_, job_.text, job_.origin, campaign_->records(), campaign_->slips(), result.rows,
                  result.relaxations, campaign_->failures(), timings);
    results_exist_ = true;
  }

  void run_locally(Unit unit) {
    // a drive's error ends the job, as in `slipfork run`; fork tasks report theirs in their outcomes
    UnitResult result = run_unit(job_, unit, cache_);
    record_unit(unit, result, 0);
    flush();
  }

  // Rank 0's own work when there are workers: run on a thread while this one
  // serves them (MPI is called from this thread only; HDF5 is built
  // thread-safe). The thread touches one trajectory file and this one only
  // the results file.
  struct Local {
    SweepJob job;
    Unit unit;
    std::optional<UnitResult> result;
    std::exception_ptr error;
    std::atomic<bool> done{false};
    std::thread thread;
    ~Local() {
      if (thread.joinable()) thread.join();
    }
  };
  void start_local(Unit unit) {
    local_ = std::make_unique<Local>();
    local_->job = job_;
    local_->unit = std::move(unit);
    Local* l = local_.get();
    TaskCache* cache = &cache_;  // one task at a time on rank 0: this thread, or the main one
    l->thread = std::thread([l, cache]() {
      try {
        l->result = run_unit(l->job, l->unit, *cache);
      } catch (...) {
        l->error = std::current_exception();
      }
      l->done.store(true, std::memory_order_release);
    });
  }
  // Records rank 0's work when it has ended; false while it runs (or none does).
  bool collect_local() {
    if (!local_ || !local_->done.load(std::memory_order_acquire)) return false;
    local_->thread.join();
    const std::unique_ptr<Local> l = std::move(local_);
    if (!l->result) std::rethrow_exception(l->error);  // a drive's: it ends the job, as run_locally
    record_unit(l->unit, *l->result, 0);
    flush();
    return true;
  }

  // Takes every result that has arrived, writes them in one write, and hands
  // out work to the idle workers.
  void serve() {
    while (receive()) {
    }
    flush();
    while (!idle_.empty()) {
      const int worker = idle_.front();
      auto unit = next_unit(worker);
      if (!unit) break;
      idle_.pop_front();
      std::deque<Work>& awaited = assigned_[worker];
      if (const auto* drive = std::get_if<DriveTask>(&*unit)) {
        const auto message = encode(*drive);
        MPI_Send(message.data(), static_cast<int>(message.size()), MPI_DOUBLE, worker, kDrive, MPI_COMM_WORLD);
        awaited.push_back(*drive);
      } else {
        const auto& tasks = std::get<std::vector<Task>>(*unit);
        const auto message = encode(tasks);
        MPI_Send(message.data(), static_cast<int>(message.size()), MPI_DOUBLE, worker, kTask, MPI_COMM_WORLD);
        awaited.insert(awaited.end(), tasks.begin(), tasks.end());
      }
      in_flight_ += static_cast<int>(awaited.size());
    }
  }

  // Records one message from a worker, if one has arrived; false when none has.
  bool receive() {
    int flag = 0;
    MPI_Status status;
    MPI_Iprobe(MPI_ANY_SOURCE, MPI_ANY_TAG, MPI_COMM_WORLD, &flag, &status);
    if (!flag) return false;
    const int source = status.MPI_SOURCE;
    if (status.MPI_TAG == kReady) {
      MPI_Recv(nullptr, 0, MPI_DOUBLE, source, kReady, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
      idle_.push_back(source);
      return true;
    }
    // a worker answers each task of its unit in order
    std::deque<Work>& awaited = assigned_.at(source);
    const Work work = std::move(awaited.front());
    awaited.pop_front();
    --in_flight_;
    if (status.MPI_TAG == kFailed) {
      int length = 0;
      MPI_Get_count(&status, MPI_CHAR, &length);
      std::string message(static_cast<std::size_t>(length), '\0');
      MPI_Recv(message.data(), length, MPI_CHAR, source, kFailed, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
      record_failure(work, message);
    } else {
      int length = 0;
      MPI_Get_count(&status, MPI_DOUBLE, &length);
      std::vector<double> buffer(static_cast<std::size_t>(length));
      MPI_Recv(buffer.data(), length, MPI_DOUBLE, source, status.MPI_TAG, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
      WorkResult result;
      if (status.MPI_TAG == kResult) result = decode_result(buffer);
      else result = decode_driven(buffer);
      record(work, result, source);
    }
    if (awaited.empty()) {
      unit_ended(source);  // a worker answers its unit's tasks together, once the unit has ended
      idle_.push_back(source);
    }
    return true;
  }

  void progress() const {
    const double elapsed =
        first_task_ ? std::chrono::duration<double>(std::chrono::steady_clock::now() - *first_task_).count() : 0.0;
    const double rate = elapsed > 0 ? replica_steps_ / elapsed : 0.0;
    std::size_t local = 0;
    if (local_)
      if (const auto* tasks = std::get_if<std::vector<Task>>(&local_->unit)) local = tasks->size();
    const std::size_t left = campaign_->tasks_left() + static_cast<std::size_t>(in_flight_) + local + (held_ ? 1 : 0);
    const std::size_t done = campaign_->tasks_done();
    const double per_task = done > 0 ? elapsed / static_cast<double>(done) : NAN;
    const bool driving = campaign_->driving();
    char where[128];
    if (campaign_->size() == 1)
      std::snprintf(where, sizeof where, "t = %.1f / %.1f", campaign_->driven_to(0), job_.until);
    else
      std::snprintf(where, sizeof where, "%zu trajectories, driven to t = %.1f / %.1f at least", campaign_->size(),
                    campaign_->earliest_driving(), job_.until);
    std::fprintf(stderr, "sweep: %s, tasks %zu done / %zu queued / %zu total, %.0f replica steps/s, ETA %s\n", where, done, left,
                 campaign_->tasks_total(), rate,
                 driving ? "after driving" : format_duration(per_task * static_cast<double>(left)).c_str());
  }

  SweepJob job_;  // the job, its omegas those of the stored results they match (adopt_stored_omegas)
  int ranks_;
  std::vector<std::string> computed_by_;  // "slipfork VERSION on HOST" of each rank
  FileLock lock_;
  std::optional<CampaignScheduler> campaign_;
  TaskCache cache_;  // rank 0's forks and references, kept between its tasks
  std::deque<int> idle_;
  std::map<int, std::deque<Work>> assigned_;  // per worker: what it was sent and has not answered, in order
  std::optional<Work> held_;  // taken from the campaign but not yet handed out (it did not fit a unit)
  // per rank: the fork steps of its tasks since its trajectory last changed
  struct ForksRun {
    std::int64_t trajectory = -1;
    std::set<std::int64_t> forks;
  };
  std::vector<ForksRun> ran_;
  struct Pending {
    std::vector<std::pair<Task, TaskResult>> tasks;
    std::vector<TaskTiming> timings;
    bool failed = false;  // a task failed: the failures table changed
  } pending_;  // what arrived since the last write
  std::unique_ptr<Local> local_;  // rank 0's work in progress (with workers)
  // per rank: when its unit of fork tasks started, and its forks
  struct UnitRunning {
    std::chrono::steady_clock::time_point start;
    std::size_t forks = 0;
  };
  std::map<int, UnitRunning> running_;
  double task_seconds_ = 0;  // the fork tasks' seconds so far, and their count
  std::size_t timed_tasks_ = 0;
  int in_flight_ = 0;
  double replica_steps_ = 0;
  bool results_exist_ = false;
  std::optional<std::chrono::steady_clock::time_point> first_task_;
};

}  // namespace

int sweep_command(const std::string& job_path, std::ostream& out, bool dry_run, bool solo_replicas) {
  // rank 0 runs its own tasks on a thread; its main thread alone calls MPI
  int provided = 0;
  MPI_Init_thread(nullptr, nullptr, MPI_THREAD_FUNNELED, &provided);
  int rank = 0, ranks = 1;
  MPI_Comm_rank(MPI_COMM_WORLD, &rank);
  MPI_Comm_size(MPI_COMM_WORLD, &ranks);
  // every rank's code version and host, for the provenance of its rows
  const std::vector<std::string> computed_by = rank_identities(rank, ranks);
  int code = 0;
  try {
    // Every rank reads the job (it is small); rank 0 alone checks files.
    SweepJob job = job_path.empty() ? demo_job() : load_job(job_path);
    job.solo_replicas = solo_replicas;
    if (rank == 0) {
      std::optional<Master> master;
      int ok = 0;
      try {
        // checked and sized before any file is made
        const Config scene = job_scene(job);
        for (const auto& t : job.trajectories) check_step_grid(job, t.scene ? t.scene->run.dt : scene.run.dt);
        print_job_size(job, scene);
        if (!dry_run) master.emplace(job, computed_by);
        ok = 1;
      } catch (...) {
        MPI_Bcast(&ok, 1, MPI_INT, 0, MPI_COMM_WORLD);
        throw;
      }
      MPI_Bcast(&ok, 1, MPI_INT, 0, MPI_COMM_WORLD);
      try {
        if (master) code = master->run();
      } catch (const std::exception& e) {
        // the workers wait for tasks: only an abort ends them now
        std::fprintf(stderr, "slipfork: %s\n", e.what());
        MPI_Abort(MPI_COMM_WORLD, exit_code_of(e));
      }
      if (code == 0 && master) write_advance_table(read_results(job.results), job, job.beta, job.rule, out);
    } else {
      int ok = 0;
      MPI_Bcast(&ok, 1, MPI_INT, 0, MPI_COMM_WORLD);
      if (!ok) code = kExitBadInput;
      else if (!dry_run) serve_as_worker(job);
    }
  } catch (const InputError& e) {
    if (rank == 0) std::fprintf(stderr, "slipfork: %s\n", e.what());
    code = kExitBadInput;
  } catch (const std::exception& e) {
    if (rank == 0) std::fprintf(stderr, "slipfork: %s\n", e.what());
    MPI_Abort(MPI_COMM_WORLD, exit_code_of(e));
  }
  MPI_Finalize();
  return code;
}

}  // namespace slipfork
