#include "jobs/sweep.hpp"

#include <H5public.h>  // H5_HAVE_THREADSAFE
#include <mpi.h>
#include <sys/stat.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <algorithm>
#include <atomic>
#include <memory>
#include <deque>
#include <list>
#include <map>
#include <set>
#include <thread>
#include <tuple>

#include "analysis/advance_time.hpp"
#include "analysis/slips.hpp"
#include "jobs/driver.hpp"
#include "jobs/file_lock.hpp"
#include "jobs/progress.hpp"
#include "jobs/reduce.hpp"
#include "jobs/selection.hpp"
#include "replica/fork.hpp"
#include "replica/replica.hpp"

namespace slipfork {
namespace {

// Rank 0 runs its own tasks on a thread beside the one that serves the
// workers when HDF5 may be called from two threads at once.
#ifdef H5_HAVE_THREADSAFE
constexpr bool kTaskThread = true;
#else
constexpr bool kTaskThread = false;
#endif

enum Tag : int { kReady = 1, kTask = 2, kStop = 3, kResult = 4, kFailed = 5 };

// Waits for a message without spinning: Open MPI's blocking probe polls a
// core at full speed, which on a machine with as many ranks as cores takes
// it from the ranks doing replica work. A task lasts about a second, so a
// millisecond of latency costs nothing.
void wait_for_message(int source, MPI_Status* status) {
  int flag = 0;
  while (true) {
    MPI_Iprobe(source, MPI_ANY_TAG, MPI_COMM_WORLD, &flag, status);
    if (flag) return;
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
}

// A task is one fork with every replica it still needs: the fork's
// reference replica is then shared by all of them (ReferenceCache) and the
// replay to the fork step is done once, instead of once per frequency.
struct ReplicaSpec {
  PulseKind kind;
  PulseShape shape;
  double alpha, omega;
};
struct Task {
  std::int64_t slip = 0, fork_step = 0;
  std::vector<ReplicaSpec> replicas;
  bool relax = false;  // the fork's relaxation replica is still needed
};

using ReplicaKey = std::tuple<std::int64_t, std::int64_t, int, int, double, double, double>;
ReplicaKey key_of(const ReplicaResult& r) { return {r.slip, r.fork_step, r.kind, r.shape, r.alpha, r.omega, r.tau}; }
using RelaxKey = std::tuple<std::int64_t, std::int64_t, double, std::int64_t>;
// One response curve over fork times (the rows of one line of the table).
using CurveKey = std::tuple<std::int64_t, int, int, double, double>;  // slip, kind, shape, alpha, omega
CurveKey curve_of(const ReplicaResult& r) { return {r.slip, r.kind, r.shape, r.alpha, r.omega}; }
CurveKey curve_of(std::int64_t slip, const ReplicaSpec& s) {
  return {slip, static_cast<int>(s.kind), static_cast<int>(s.shape), s.alpha, s.omega};
}
RelaxKey key_of(const RelaxResult& r) { return {r.slip, r.fork_step, r.window, r.every}; }

std::vector<double> encode(const Task& t) {
  std::vector<double> v{static_cast<double>(t.slip), static_cast<double>(t.fork_step), t.relax ? 1.0 : 0.0,
                        static_cast<double>(t.replicas.size())};
  for (const auto& r : t.replicas)
    v.insert(v.end(), {static_cast<double>(r.kind), static_cast<double>(r.shape), r.alpha, r.omega});
  return v;
}
Task decode_task(const std::vector<double>& v) {
  Task t{static_cast<std::int64_t>(v[0]), static_cast<std::int64_t>(v[1]), {}, v[2] != 0.0};
  for (std::size_t k = 0; k < static_cast<std::size_t>(v[3]); ++k) {
    const double* r = &v[4 + 4 * k];
    t.replicas.push_back({static_cast<PulseKind>(static_cast<int>(r[0])), static_cast<PulseShape>(static_cast<int>(r[1])), r[2], r[3]});
  }
  return t;
}

// What one task computed, and how many replica steps it took.
struct TaskResult {
  std::vector<ReplicaResult> rows;
  std::vector<RelaxResult> relaxations;  // none or one
  double replica_steps = 0;
};

// Every field travels as a double (integers below 2^53 exactly); variable
// parts (layers, lags) are preceded by their count.
std::vector<double> encode(const TaskResult& t) {
  std::vector<double> v{t.replica_steps, static_cast<double>(t.rows.size())};
  for (const auto& r : t.rows) {
    v.insert(v.end(), {static_cast<double>(r.slip), static_cast<double>(r.fork_step), r.t, static_cast<double>(r.kind),
                       static_cast<double>(r.shape), r.alpha, r.omega, r.tau, static_cast<double>(r.k), r.dx_top,
                       r.dz_top, r.response, r.norm, static_cast<double>(r.layers.size())});
    for (const auto& layer : r.layers) v.insert(v.end(), {static_cast<double>(layer.layer), layer.dx});
  }
  v.push_back(static_cast<double>(t.relaxations.size()));
  for (const auto& r : t.relaxations) {
    v.insert(v.end(), {static_cast<double>(r.slip), static_cast<double>(r.fork_step), r.t, r.window,
                       static_cast<double>(r.every), static_cast<double>(r.lag.size())});
    v.insert(v.end(), r.lag.begin(), r.lag.end());
    v.insert(v.end(), r.C.begin(), r.C.end());
  }
  return v;
}
TaskResult decode_result(const std::vector<double>& v) {
  TaskResult t;
  std::size_t at = 0;
  auto next = [&]() { return v.at(at++); };
  auto next_int = [&]() { return static_cast<std::int64_t>(next()); };
  t.replica_steps = next();
  for (std::int64_t rows = next_int(); rows > 0; --rows) {
    ReplicaResult r;
    r.slip = next_int();
    r.fork_step = next_int();
    r.t = next();
    r.kind = static_cast<std::int32_t>(next_int());
    r.shape = static_cast<std::int32_t>(next_int());
    r.alpha = next();
    r.omega = next();
    r.tau = next();
    r.k = next_int();
    r.dx_top = next();
    r.dz_top = next();
    r.response = next();
    r.norm = next();
    for (std::int64_t layers = next_int(); layers > 0; --layers) {
      const int z = static_cast<int>(next_int());
      r.layers.push_back({z, next()});
    }
    t.rows.push_back(std::move(r));
  }
  for (std::int64_t relaxations = next_int(); relaxations > 0; --relaxations) {
    RelaxResult r;
    r.slip = next_int();
    r.fork_step = next_int();
    r.t = next();
    r.window = next();
    r.every = next_int();
    const auto n = static_cast<std::size_t>(next_int());
    for (std::size_t k = 0; k < n; ++k) r.lag.push_back(next());
    for (std::size_t k = 0; k < n; ++k) r.C.push_back(next());
    t.relaxations.push_back(std::move(r));
  }
  return t;
}

// Every replica of one task, on this rank.
TaskResult run_task(const SweepJob& job, const Task& task) {
  const TrajectoryFile file(job.trajectory);
  const ForkPoint fork = fork_at_step(file, task.fork_step);
  TaskResult out;
  out.replica_steps = static_cast<double>(fork.replayed_steps);
  const double base_steps = job.tau / fork.config.run.dt;
  std::vector<Perturbation> perturbations;
  for (const auto& spec : task.replicas) {
    Perturbation p;
    p.kind = spec.kind;
    p.shape = spec.shape;
    p.alpha = spec.alpha;
    p.omega = spec.omega;
    p.tau = job.tau;
    p.plates = job.plates;
    perturbations.push_back(p);
  }
  // The fork's replicas together: batched by step divisor, one reference per k.
  ReferenceCache cache;
  const std::vector<Response> responses =
      respond_all(fork, perturbations, cache, job.solo_replicas ? ReplicaMode::Solo : ReplicaMode::Batched);
  std::set<std::int64_t> references;
  for (std::size_t n = 0; n < task.replicas.size(); ++n) {
    const ReplicaSpec& spec = task.replicas[n];
    const Response& r = responses[n];
    out.replica_steps += base_steps * static_cast<double>(r.k) * (references.insert(r.k).second ? 2.0 : 1.0);
    ReplicaResult row;
    row.slip = task.slip;
    row.fork_step = task.fork_step;
    row.t = fork.time;
    row.kind = static_cast<std::int32_t>(spec.kind);
    row.shape = static_cast<std::int32_t>(spec.shape);
    row.alpha = spec.alpha;
    row.omega = spec.omega;
    row.tau = job.tau;
    row.k = r.k;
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
    out.relaxations.push_back({task.slip, task.fork_step, fork.time, job.relax->window, job.relax->every, r.lag, r.C, {}});
  }
  return out;
}

bool exists(const std::string& path) {
  struct stat st {};
  return ::stat(path.c_str(), &st) == 0;
}

class Master {
 public:
  Master(const SweepJob& job, std::vector<std::string> computed_by)
      : job_(job), ranks_(static_cast<int>(computed_by.size())), computed_by_(std::move(computed_by)), lock_(job.results) {
    // Refuse a conflicting job before anything is touched.
    if (exists(job.results)) {
      const ResultsContent stored = read_results(job.results);
      const auto conflicts = conflicting_keys(parse_job(stored.job_text, stored.job_origin), job);
      if (!conflicts.empty()) {
        std::string keys;
        for (const auto& k : conflicts) keys += (keys.empty() ? "" : ", ") + k;
        throw InputError(job.origin + ": conflicts with the results stored in " + job.results + " (keys " + keys +
                         "); change them back, or write to a new output.file");
      }
      std::vector<double> stored_omegas;
      for (const auto& r : stored.results) stored_omegas.push_back(r.omega);
      adopt_stored_omegas(job_.omegas, stored_omegas);
      for (const auto& r : stored.results) {
        done_.insert(key_of(r));
        if (job_.refine) samples_[curve_of(r)][r.fork_step] = r.dx_top;
      }
      for (const auto& r : stored.relaxations) relax_done_.insert(key_of(r));
      failed_ = stored.failed;
      for (const auto& slip : stored.slips) stored_slips_[slip.index] = slip;
      results_exist_ = true;
    }
    driver_.emplace(DriverOptions{job.trajectory, job.scene, job.snapshot_every, job.series_every});
    dt_ = driver_->config().run.dt;
    target_ = std::max<std::int64_t>(driver_->engine().step_count(), std::llround(job.until / dt_));
    detector_.emplace(driver_->config().slips.threshold);
    selector_.emplace(job);
    const Series& h = driver_->history();
    for (std::size_t k = 0; k < h.size(); ++k) observe(h.t[k], h.V_x[k], h.X[k]);
    if (!driving()) finish_selection();
    write({});
  }

  int run() {
    const auto start = std::chrono::steady_clock::now();
    auto last_print = start;
    while (true) {
      if (driving()) {
        if (const auto sample = driver_->advance(target_)) observe(sample->t, sample->V_x, sample->X);
        release_deferred();
        if (!driving()) {
          finish_selection();
          std::fprintf(stderr, "sweep: driving done at t = %g\n", driver_->engine().time());
        }
        if (ranks_ > 1) serve();
      } else if (ranks_ == 1 || !kTaskThread) {
        if (queue_.empty() && in_flight_ == 0) break;
        if (ranks_ > 1) serve();
        if (!queue_.empty()) run_locally();
        else std::this_thread::sleep_for(std::chrono::milliseconds(1));
      } else {
        if (queue_.empty() && in_flight_ == 0 && !local_) break;
        serve();  // idle workers get tasks first
        // then rank 0 works too, on a thread of its own, while this one keeps
        // answering the workers: a worker's send of its result completes only
        // once rank 0 receives it, so a rank 0 busy with a task of its own
        // held each worker for up to two of them (efficiency 0.62 at P = 2)
        const bool collected = collect_local();
        if (!local_ && !queue_.empty()) start_local();
        else if (!collected) std::this_thread::sleep_for(std::chrono::milliseconds(1));
      }
      const auto now = std::chrono::steady_clock::now();
      if (now - last_print > std::chrono::seconds(5)) {
        last_print = now;
        progress();
      }
    }
    for (int r = 1; r < ranks_; ++r) MPI_Send(nullptr, 0, MPI_DOUBLE, r, kStop, MPI_COMM_WORLD);
    progress();
    return 0;
  }

 private:
  // Drive on until the selection is complete and every fork after a slip
  // (forks.after) has been reached.
  bool driving() const {
    if (driver_->engine().step_count() >= target_) return false;
    return !selector_->complete() || !deferred_.empty();
  }

  // One series row: the slip it ends, and the slips.times matches it decides.
  void observe(double t, double vx, double x) {
    if (const auto slip = detector_->feed(t, vx, x))
      for (const auto& s : selector_->slip_ended(*slip)) select(s);
    for (const auto& s : selector_->reached(t, detector_->slipping_since())) select(s);
  }

  // Driving ended (at `until`, or the selection is complete).
  void finish_selection() {
    for (const auto& s : selector_->finish()) select(s);
    if (!deferred_.empty()) {
      std::fprintf(stderr, "sweep: %zu fork times after the last slip lie beyond trajectory.until: skipped\n", deferred_.size());
      tasks_total_ -= deferred_.size();
      deferred_.clear();
    }
  }

  void select(const SlipRecord& slip) {
    selected_.push_back(slip);
    slip_by_index_[slip.index] = slip;
    // forks just before now replay from a snapshot that must be on disk
    driver_->snapshot_now();
    const std::size_t queued_before = queue_.size();
    for (const std::int64_t fork_step : fork_steps(job_, slip.t_start, slip.window_start, dt_)) {
      Task task{slip.index, fork_step, {}, false};
      for (const auto kind : job_.kinds)
        for (const auto shape : job_.shapes)
          for (const double alpha : job_.alphas)
            for (const double omega : job_.omegas) {
              const ReplicaKey key{slip.index, fork_step, static_cast<int>(kind), static_cast<int>(shape), alpha, omega, job_.tau};
              if (!done_.count(key)) task.replicas.push_back({kind, shape, alpha, omega});
            }
      if (job_.relax) task.relax = !relax_done_.count({slip.index, fork_step, job_.relax->window, job_.relax->every});
      ++tasks_total_;
      if (task.replicas.empty() && !task.relax) {
        ++tasks_done_;
        continue;
      }
      // a task that failed before is tried again: its old failure goes
      std::erase_if(failed_, [&](const FailedTask& f) { return f.slip == slip.index && f.fork_step == fork_step; });
      if (fork_step > driver_->last_snapshot_step()) deferred_.push_back(task);
      else queue_.push_back(task);
      count_pending(task, +1);
    }
    // curves whose grid is stored already (a resumed sweep) refine at once
    for (const auto kind : job_.kinds)
      for (const auto shape : job_.shapes)
        for (const double alpha : job_.alphas)
          for (const double omega : job_.omegas) refine(curve_of(slip.index, {kind, shape, alpha, omega}));
    write({});
    std::fprintf(stderr, "sweep: slip %lld at t_s = %g (size %.4g) selected: %zu fork tasks queued%s\n",
                 static_cast<long long>(slip.index), slip.t_start, slip.size, queue_.size() - queued_before,
                 deferred_.empty() ? "" : (", " + std::to_string(deferred_.size()) + " after it wait for the drive").c_str());
  }

  // Forks after a slip become tasks once a snapshot at or after them is on
  // disk (a fork replays from the one before it and must not pass the last):
  // the snapshot grid releases them, with no extra snapshot written.
  void release_deferred() {
    const std::int64_t on_disk = driver_->last_snapshot_step();
    for (auto it = deferred_.begin(); it != deferred_.end();) {
      if (it->fork_step <= on_disk) {
        queue_.push_back(*it);
        it = deferred_.erase(it);
      } else {
        ++it;
      }
    }
  }

  void started_tasks() {
    if (!first_task_) first_task_ = std::chrono::steady_clock::now();
  }

  void record(const Task& task, const TaskResult& result) {
    for (const auto& r : result.rows) {
      done_.insert(key_of(r));
      if (job_.refine) samples_[curve_of(r)][r.fork_step] = r.dx_top;
    }
    for (const auto& r : result.relaxations) relax_done_.insert(key_of(r));
    replica_steps_ += result.replica_steps;
    ++tasks_done_;
    write(result);
    finished(task, true);
  }

  // forks.refine. A curve's next fork time is decided from its stored
  // responses alone, and only once none of its replicas is queued or running:
  // the fork steps it gets are then those of the bisection from the grid
  // (refinement_step), whatever the rank count, the order tasks finish in,
  // or where an earlier run was killed.
  bool before_slip(const Task& task) const {
    const auto it = slip_by_index_.find(task.slip);
    return it != slip_by_index_.end() && static_cast<double>(task.fork_step) * dt_ <= it->second.t_start;
  }
  void count_pending(const Task& task, int delta) {
    if (!job_.refine || !before_slip(task)) return;
    for (const auto& spec : task.replicas) pending_[curve_of(task.slip, spec)] += delta;
  }
  // A task ended (stored, or failed: then its curves refine no further in this run).
  void finished(const Task& task, bool ok) {
    if (!job_.refine) return;
    count_pending(task, -1);
    if (!before_slip(task)) return;
    for (const auto& spec : task.replicas) {
      const CurveKey curve = curve_of(task.slip, spec);
      if (!ok) blocked_.insert(curve);
      refine(curve);
    }
  }
  void refine(const CurveKey& curve) {
    if (!job_.refine || blocked_.count(curve)) return;
    if (const auto p = pending_.find(curve); p != pending_.end() && p->second > 0) return;
    const auto found = samples_.find(curve);
    if (found == samples_.end()) return;
    const auto& [slip_index, kind, shape, alpha, omega] = curve;
    const SlipRecord& slip = slip_by_index_.at(slip_index);
    std::vector<std::int64_t> steps;
    std::vector<double> dx;
    for (const auto& [step, value] : found->second)
      if (static_cast<double>(step) * dt_ <= slip.t_start) {
        steps.push_back(step);
        dx.push_back(value);
      }
    const auto next = refinement_step(steps, dx, dt_, slip.t_start, job_.beta * slip.size, job_.rule, *job_.refine);
    if (!next) return;
    const ReplicaSpec spec{static_cast<PulseKind>(kind), static_cast<PulseShape>(shape), alpha, omega};
    // with the other curves that want this fork and are not started yet: one
    // replay, one shared reference
    auto task = std::find_if(queue_.begin(), queue_.end(),
                             [&](const Task& t) { return t.slip == slip_index && t.fork_step == *next; });
    if (task == queue_.end()) {
      // ahead of the grid's tasks: a bisection is a chain, started as early as it can be
      queue_.push_front(Task{slip_index, *next, {}, false});
      task = queue_.begin();
      ++tasks_total_;
      std::erase_if(failed_, [&](const FailedTask& f) { return f.slip == slip_index && f.fork_step == *next; });
    }
    task->replicas.push_back(spec);
    ++pending_[curve];
  }

  void write(const TaskResult& result) {
    // slips selected by an earlier version of the job keep their rows
    std::map<std::int64_t, SlipRecord> slips = stored_slips_;
    for (const auto& slip : selected_) slips[slip.index] = slip;
    std::vector<SlipRecord> all;
    for (const auto& [index, slip] : slips) all.push_back(slip);
    write_results(job_.results, results_exist_, job_.text, job_.origin, dt_, all, result.rows, result.relaxations, failed_);
    results_exist_ = true;
  }

  // Each row records the code and host of the rank that computed it.
  TaskResult& stamp(TaskResult& result, int rank) const {
    for (auto& r : result.rows) r.computed_by = computed_by_[static_cast<std::size_t>(rank)];
    for (auto& r : result.relaxations) r.computed_by = computed_by_[static_cast<std::size_t>(rank)];
    return result;
  }

  void run_locally() {
    started_tasks();
    const Task task = queue_.front();
    queue_.pop_front();
    try {
      TaskResult result = run_task(job_, task);
      record(task, stamp(result, 0));
    } catch (const std::exception& e) {
      failed_.push_back({task.slip, task.fork_step, e.what()});
      ++tasks_done_;
      write({});
      finished(task, false);
    }
  }

  // Rank 0's own task when there are workers: run on a thread while this one
  // serves them (MPI is called from this thread only; HDF5 is built
  // thread-safe). Only once the trajectory is driven, so the thread reads a
  // trajectory that nothing writes any more.
  struct Local {
    SweepJob job;
    Task task;
    std::optional<TaskResult> result;
    std::string error;
    std::atomic<bool> done{false};
    std::thread thread;
    ~Local() {
      if (thread.joinable()) thread.join();
    }
  };
  void start_local() {
    started_tasks();
    local_ = std::make_unique<Local>();
    local_->job = job_;
    local_->task = queue_.front();
    queue_.pop_front();
    Local* l = local_.get();
    l->thread = std::thread([l]() {
      try {
        l->result = run_task(l->job, l->task);
      } catch (const std::exception& e) {
        l->error = e.what();
      }
      l->done.store(true, std::memory_order_release);
    });
  }
  // Records rank 0's task when it has ended; false while it runs (or none does).
  bool collect_local() {
    if (!local_ || !local_->done.load(std::memory_order_acquire)) return false;
    local_->thread.join();
    const std::unique_ptr<Local> l = std::move(local_);
    if (l->result) {
      record(l->task, stamp(*l->result, 0));
    } else {
      failed_.push_back({l->task.slip, l->task.fork_step, l->error});
      ++tasks_done_;
      write({});
      finished(l->task, false);
    }
    return true;
  }

  // Takes every result that has arrived and hands out tasks to idle workers.
  void serve() {
    while (true) {
      int flag = 0;
      MPI_Status status;
      MPI_Iprobe(MPI_ANY_SOURCE, MPI_ANY_TAG, MPI_COMM_WORLD, &flag, &status);
      if (flag) {
        const int source = status.MPI_SOURCE;
        if (status.MPI_TAG == kFailed) {
          int length = 0;
          MPI_Get_count(&status, MPI_CHAR, &length);
          std::string message(static_cast<std::size_t>(length), '\0');
          MPI_Recv(message.data(), length, MPI_CHAR, source, kFailed, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
          const Task t = assigned_[source];
          failed_.push_back({t.slip, t.fork_step, message});
          ++tasks_done_;
          --in_flight_;
          write({});
          finished(t, false);
        } else {
          int length = 0;
          MPI_Get_count(&status, MPI_DOUBLE, &length);
          std::vector<double> buffer(static_cast<std::size_t>(length));
          MPI_Recv(buffer.data(), length, MPI_DOUBLE, source, status.MPI_TAG, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
          if (status.MPI_TAG == kResult) {
            TaskResult result = decode_result(buffer);
            --in_flight_;
            record(assigned_[source], stamp(result, source));
          }
        }
        idle_.push_back(source);
      }
      while (!idle_.empty() && !queue_.empty()) {
        const int worker = idle_.front();
        idle_.pop_front();
        started_tasks();
        assigned_[worker] = queue_.front();
        queue_.pop_front();
        const auto message = encode(assigned_[worker]);
        MPI_Send(message.data(), static_cast<int>(message.size()), MPI_DOUBLE, worker, kTask, MPI_COMM_WORLD);
        ++in_flight_;
      }
      if (!flag) return;
    }
  }

  void progress() const {
    const double elapsed =
        first_task_ ? std::chrono::duration<double>(std::chrono::steady_clock::now() - *first_task_).count() : 0.0;
    const double rate = elapsed > 0 ? replica_steps_ / elapsed : 0.0;
    const std::size_t left = queue_.size() + deferred_.size() + static_cast<std::size_t>(in_flight_) + (local_ ? 1 : 0);
    const double per_task = tasks_done_ > 0 ? elapsed / static_cast<double>(tasks_done_) : NAN;
    std::fprintf(stderr, "sweep: t = %.1f / %.1f, tasks %zu done / %zu queued / %zu total, %.0f replica steps/s, ETA %s\n",
                 driver_->engine().time(), static_cast<double>(target_) * dt_, tasks_done_, left, tasks_total_, rate,
                 driving() ? "after driving" : format_duration(per_task * static_cast<double>(left)).c_str());
  }

  SweepJob job_;  // the job, its omegas those of the stored results they match (adopt_stored_omegas)
  int ranks_;
  std::vector<std::string> computed_by_;  // "slipfork VERSION on HOST" of each rank
  FileLock lock_;
  std::optional<TrajectoryDriver> driver_;
  std::optional<SlipDetector> detector_;
  std::optional<SlipSelector> selector_;
  double dt_ = 0;
  std::int64_t target_ = 0;
  std::vector<SlipRecord> selected_;
  std::map<std::int64_t, SlipRecord> stored_slips_;
  std::set<ReplicaKey> done_;
  std::set<RelaxKey> relax_done_;
  std::map<std::int64_t, SlipRecord> slip_by_index_;           // the slips selected in this run
  std::map<CurveKey, std::map<std::int64_t, double>> samples_;  // forks.refine: fork step -> dx_top
  std::map<CurveKey, int> pending_;                             // its replicas queued or running
  std::set<CurveKey> blocked_;                                  // a task of it failed in this run
  std::vector<FailedTask> failed_;
  std::deque<Task> queue_;
  std::list<Task> deferred_;  // forks after a slip, not yet driven to
  std::deque<int> idle_;
  std::map<int, Task> assigned_;
  std::unique_ptr<Local> local_;  // rank 0's task in progress (with workers)
  int in_flight_ = 0;
  std::size_t tasks_total_ = 0, tasks_done_ = 0;
  double replica_steps_ = 0;
  bool results_exist_ = false;
  std::optional<std::chrono::steady_clock::time_point> first_task_;
};

void worker(const SweepJob& job) {
  MPI_Send(nullptr, 0, MPI_DOUBLE, 0, kReady, MPI_COMM_WORLD);
  while (true) {
    MPI_Status status;
    wait_for_message(0, &status);
    int length = 0;
    MPI_Get_count(&status, MPI_DOUBLE, &length);
    std::vector<double> buffer(static_cast<std::size_t>(length));
    MPI_Recv(buffer.data(), length, MPI_DOUBLE, 0, status.MPI_TAG, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
    if (status.MPI_TAG == kStop) return;
    const Task task = decode_task(buffer);
    try {
      const auto message = encode(run_task(job, task));
      MPI_Send(message.data(), static_cast<int>(message.size()), MPI_DOUBLE, 0, kResult, MPI_COMM_WORLD);
    } catch (const std::exception& e) {
      const std::string what = e.what();
      MPI_Send(what.data(), static_cast<int>(what.size()), MPI_CHAR, 0, kFailed, MPI_COMM_WORLD);
    }
  }
}

// The scene a job runs: its [scene], else the trajectory file's own, else the defaults.
Config job_scene(const SweepJob& job) {
  if (job.scene) return *job.scene;
  return exists(job.trajectory) ? TrajectoryFile(job.trajectory).header().config : load_config("", {});
}

// tau and the relaxation window must be whole steps of dt (tau of every dt / k).
void check_step_grid(const SweepJob& job, double dt) {
  if (!job.omegas.empty()) whole_steps(job.tau, dt, job.origin + ": key 'pulses.tau'");
  if (job.relax) whole_steps(job.relax->window, dt, job.origin + ": key 'relax.window'");
}

// What the job will compute, printed before anything starts (a job of 1e8
// frequencies should not start without a word): replicas per fork, forks per
// slip, slips, replica steps, and the CPU time at a fixed, conservative rate
// of replica steps per second on one core (docs/benchmarks.md has the measured ones).
void print_job_size(const SweepJob& job, const Config& scene) {
  const double dt = scene.run.dt, base = job.tau / dt;
  double perturbed_steps = 0;
  std::set<std::int64_t> divisors;
  for (const double omega : job.omegas) {
    const std::int64_t k = step_divisor(omega, dt);
    divisors.insert(k);
    perturbed_steps += base * static_cast<double>(k) * static_cast<double>(job.kinds.size() * job.shapes.size() * job.alphas.size());
  }
  double per_fork = perturbed_steps + (job.relax ? job.relax->window / dt : 0.0);
  for (const auto k : divisors) per_fork += base * static_cast<double>(k);  // one reference per divisor
  std::optional<std::size_t> forks;
  if (job.window_start == SweepJob::WindowStart::Offsets) forks = job.offsets.size();
  else if (job.window) forks = static_cast<std::size_t>(std::floor(*job.window / job.spacing + 1e-9));
  if (forks && job.after > 0) *forks += static_cast<std::size_t>(std::floor(job.after / job.spacing + 1e-9)) + 1;
  std::optional<std::size_t> slips;
  if (job.count > 0) slips = static_cast<std::size_t>(job.count);
  if (!job.times.empty()) slips = std::min(job.times.size(), slips.value_or(job.times.size()));
  std::fprintf(stderr, "sweep: %zu replicas per fork (%zu frequencies x %zu kinds x %zu shapes x %zu alphas%s), %.4g replica steps per fork",
               replicas_per_fork(job), job.omegas.size(), job.kinds.size(), job.shapes.size(), job.alphas.size(),
               job.relax ? " + 1 relaxation" : "", per_fork);
  if (forks && slips) {
    const double steps = per_fork * static_cast<double>(*forks * *slips);
    const double cpu = steps * static_cast<double>(scene.grains.n) / 2.0e7;
    std::fprintf(stderr, "; at most %zu forks per slip x %zu slips: %.4g replica steps, ~%s of CPU time\n", *forks, *slips, steps,
                 format_duration(cpu).c_str());
  } else {
    std::fprintf(stderr, "; %s forks per slip, %s slips (known once the trajectory is driven)\n",
                 forks ? std::to_string(*forks).c_str() : "the window since the previous slip sets the",
                 slips ? std::to_string(*slips).c_str() : "every selected slip up to trajectory.until:");
  }
  if (job.refine)
    std::fprintf(stderr, "sweep: forks.refine = %g: then more fork times where a curve's advance time is interpolated, "
                         "until that interval is narrower than %g\n", *job.refine, *job.refine);
  for (const double alpha : job.alphas)
    if (alpha > 0.05)
      std::fprintf(stderr, "sweep: warning: pulses.alpha = %g is outside the linear regime (alpha < 0.05, SPEC)\n", alpha);
}

}  // namespace

int sweep_command(const std::string& job_path, std::ostream& out, bool dry_run, bool solo_replicas) {
  // rank 0 runs its own tasks on a thread; its main thread alone calls MPI
  int provided = 0;
  MPI_Init_thread(nullptr, nullptr, MPI_THREAD_FUNNELED, &provided);
  int rank = 0, ranks = 1;
  MPI_Comm_rank(MPI_COMM_WORLD, &rank);
  MPI_Comm_size(MPI_COMM_WORLD, &ranks);
  // every rank's code version and host, for the provenance of its rows
  constexpr int kIdentity = 512;
  std::vector<char> identity(kIdentity, '\0'), identities(rank == 0 ? static_cast<std::size_t>(kIdentity * ranks) : 0);
  {
    char host[MPI_MAX_PROCESSOR_NAME] = "";
    int length = 0;
    MPI_Get_processor_name(host, &length);
    std::snprintf(identity.data(), kIdentity, "slipfork %s on %s", code_version().c_str(), host);
  }
  MPI_Gather(identity.data(), kIdentity, MPI_CHAR, identities.data(), kIdentity, MPI_CHAR, 0, MPI_COMM_WORLD);
  std::vector<std::string> computed_by;
  for (int r = 0; rank == 0 && r < ranks; ++r) computed_by.emplace_back(&identities[static_cast<std::size_t>(r * kIdentity)]);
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
        check_step_grid(job, scene.run.dt);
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
        MPI_Abort(MPI_COMM_WORLD, dynamic_cast<const InputError*>(&e) ? 2 : dynamic_cast<const IoError*>(&e) ? 4 : 3);
      }
      if (code == 0 && master) write_advance_table(read_results(job.results), job, job.beta, job.rule, out);
    } else {
      int ok = 0;
      MPI_Bcast(&ok, 1, MPI_INT, 0, MPI_COMM_WORLD);
      if (ok && !dry_run) worker(job);
      else code = 2;
    }
  } catch (const InputError& e) {
    if (rank == 0) std::fprintf(stderr, "slipfork: %s\n", e.what());
    code = 2;
  } catch (const SimulationError& e) {
    if (rank == 0) std::fprintf(stderr, "slipfork: %s\n", e.what());
    MPI_Abort(MPI_COMM_WORLD, 3);
  } catch (const IoError& e) {
    if (rank == 0) std::fprintf(stderr, "slipfork: %s\n", e.what());
    MPI_Abort(MPI_COMM_WORLD, 4);
  }
  MPI_Finalize();
  return code;
}

}  // namespace slipfork
