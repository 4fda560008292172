#include "jobs/sweep.hpp"

#include <mpi.h>
#include <sys/stat.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <deque>
#include <map>
#include <set>
#include <thread>
#include <tuple>

#include "analysis/advance_time.hpp"
#include "analysis/slips.hpp"
#include "jobs/driver.hpp"
#include "jobs/file_lock.hpp"
#include "jobs/progress.hpp"
#include "replica/fork.hpp"
#include "replica/replica.hpp"

namespace slipfork {
namespace {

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
};

using ReplicaKey = std::tuple<std::int64_t, std::int64_t, int, int, double, double, double>;
ReplicaKey key_of(const ReplicaResult& r) { return {r.slip, r.fork_step, r.kind, r.shape, r.alpha, r.omega, r.tau}; }

std::vector<double> encode(const Task& t) {
  std::vector<double> v{static_cast<double>(t.slip), static_cast<double>(t.fork_step), static_cast<double>(t.replicas.size())};
  for (const auto& r : t.replicas)
    v.insert(v.end(), {static_cast<double>(r.kind), static_cast<double>(r.shape), r.alpha, r.omega});
  return v;
}
Task decode_task(const std::vector<double>& v) {
  Task t{static_cast<std::int64_t>(v[0]), static_cast<std::int64_t>(v[1]), {}};
  for (std::size_t k = 0; k < static_cast<std::size_t>(v[2]); ++k) {
    const double* r = &v[3 + 4 * k];
    t.replicas.push_back({static_cast<PulseKind>(static_cast<int>(r[0])), static_cast<PulseShape>(static_cast<int>(r[1])), r[2], r[3]});
  }
  return t;
}

constexpr int kResultFields = 12;
std::vector<double> encode(const std::vector<ReplicaResult>& results, double replica_steps) {
  std::vector<double> v{replica_steps, static_cast<double>(results.size())};
  for (const auto& r : results)
    v.insert(v.end(), {static_cast<double>(r.slip), static_cast<double>(r.fork_step), r.t, static_cast<double>(r.kind),
                       static_cast<double>(r.shape), r.alpha, r.omega, r.tau, static_cast<double>(r.k), r.dx_top,
                       r.dz_top, r.response});
  return v;
}
std::vector<ReplicaResult> decode_results(const std::vector<double>& v, double& replica_steps) {
  replica_steps = v[0];
  std::vector<ReplicaResult> out;
  for (std::size_t k = 0; k < static_cast<std::size_t>(v[1]); ++k) {
    const double* f = &v[2 + kResultFields * k];
    ReplicaResult r;
    r.slip = static_cast<std::int64_t>(f[0]);
    r.fork_step = static_cast<std::int64_t>(f[1]);
    r.t = f[2];
    r.kind = static_cast<std::int32_t>(f[3]);
    r.shape = static_cast<std::int32_t>(f[4]);
    r.alpha = f[5];
    r.omega = f[6];
    r.tau = f[7];
    r.k = static_cast<std::int64_t>(f[8]);
    r.dx_top = f[9];
    r.dz_top = f[10];
    r.response = f[11];
    out.push_back(r);
  }
  return out;
}

// Every replica of one task, on this rank.
std::vector<ReplicaResult> run_task(const SweepJob& job, const Task& task, double& replica_steps) {
  const TrajectoryFile file(job.trajectory);
  const ForkPoint fork = fork_at_step(file, task.fork_step);
  ReferenceCache cache;
  std::vector<ReplicaResult> out;
  replica_steps = static_cast<double>(fork.replayed_steps);
  const double base_steps = job.tau / fork.config.run.dt;
  for (const auto& spec : task.replicas) {
    Perturbation p;
    p.kind = spec.kind;
    p.shape = spec.shape;
    p.alpha = spec.alpha;
    p.omega = spec.omega;
    p.tau = job.tau;
    const std::size_t references_before = cache.runs();
    const Response r = respond(fork, p, cache);
    replica_steps += base_steps * static_cast<double>(r.k) * (cache.runs() > references_before ? 2.0 : 1.0);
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
    out.push_back(row);
  }
  return out;
}

bool exists(const std::string& path) {
  struct stat st {};
  return ::stat(path.c_str(), &st) == 0;
}

class Master {
 public:
  Master(const SweepJob& job, int ranks) : job_(job), ranks_(ranks), lock_(job.results) {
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
      for (const auto& r : stored.results) done_.insert(key_of(r));
      results_done_ = stored.results.size();
      failed_ = stored.failed;
      for (const auto& slip : stored.slips) stored_slips_[slip.index] = slip;
      results_exist_ = true;
    }
    // tau must be whole steps of every dt / k: check it on dt before any file is made
    const double dt = job.scene ? job.scene->run.dt
                                : (exists(job.trajectory) ? TrajectoryFile(job.trajectory).header().config.run.dt
                                                          : load_config("", {}).run.dt);
    whole_steps(job.tau, dt, job.origin + ": key 'pulses.tau'");
    driver_.emplace(DriverOptions{job.trajectory, job.scene, job.snapshot_every, job.series_every});
    dt_ = driver_->config().run.dt;
    target_ = std::max<std::int64_t>(driver_->engine().step_count(), std::llround(job.until / dt_));
    detector_.emplace(driver_->config().slips.threshold);
    const Series& h = driver_->history();
    for (std::size_t k = 0; k < h.size(); ++k) consider(detector_->feed(h.t[k], h.V_x[k], h.X[k]));
    write({});
  }

  int run() {
    const auto start = std::chrono::steady_clock::now();
    auto last_print = start;
    while (true) {
      if (driving()) {
        if (const auto sample = driver_->advance(target_)) consider(detector_->feed(sample->t, sample->V_x, sample->X));
        if (!driving()) std::fprintf(stderr, "sweep: driving done at t = %g\n", driver_->engine().time());
        if (ranks_ > 1) serve(false);
      } else {
        if (queue_.empty() && in_flight_ == 0) break;
        if (ranks_ > 1) serve(false);  // idle workers get tasks first
        // then rank 0 works too: its results wait at most one task for it
        if (!queue_.empty()) run_locally();
        else if (in_flight_ > 0) serve(true);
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
  bool driving() const {
    if (driver_->engine().step_count() >= target_) return false;
    if (job_.count > 0 && static_cast<std::int64_t>(selected_.size()) >= job_.count) return false;
    if (!job_.times.empty() && matched_times_.size() == job_.times.size()) return false;
    return true;
  }

  void consider(const std::optional<Slip>& slip) {
    if (!slip) return;
    const std::int64_t index = slips_seen_++;
    if (slip->size < job_.min_size) return;
    if (job_.count > 0 && static_cast<std::int64_t>(selected_.size()) >= job_.count) return;
    if (!job_.times.empty()) {
      bool match = false;
      for (std::size_t k = 0; k < job_.times.size(); ++k)
        if (std::fabs(slip->t_start - job_.times[k]) <= 0.5 && matched_times_.insert(k).second) match = true;
      if (!match) return;
    }
    selected_.push_back({index, slip->t_start, slip->t_end, slip->size});
    // forks just before now replay from a snapshot that must be on disk
    driver_->snapshot_now();
    for (const double offset : job_.offsets) {
      const std::int64_t fork_step = std::llround((slip->t_start - offset) / dt_);
      if (fork_step < 0) continue;
      Task task{index, fork_step, {}};
      for (const auto kind : job_.kinds)
        for (const auto shape : job_.shapes)
          for (const double alpha : job_.alphas)
            for (const double omega : job_.omegas) {
              const ReplicaKey key{index, fork_step, static_cast<int>(kind), static_cast<int>(shape), alpha, omega, job_.tau};
              if (!done_.count(key)) task.replicas.push_back({kind, shape, alpha, omega});
            }
      ++tasks_total_;
      if (task.replicas.empty()) {
        ++tasks_done_;
        continue;
      }
      // a task that failed before is tried again: its old failure goes
      std::erase_if(failed_, [&](const FailedTask& f) { return f.slip == index && f.fork_step == fork_step; });
      queue_.push_back(task);
    }
    write({});
    std::fprintf(stderr, "sweep: slip %lld at t_s = %g (size %.4g) selected: %zu fork tasks queued\n",
                 static_cast<long long>(index), slip->t_start, slip->size, queue_.size());
  }

  void started_tasks() {
    if (!first_task_) first_task_ = std::chrono::steady_clock::now();
  }

  void record(const std::vector<ReplicaResult>& rows, double steps) {
    for (const auto& r : rows) done_.insert(key_of(r));
    results_done_ += rows.size();
    replica_steps_ += steps;
    ++tasks_done_;
    write(rows);
  }

  void write(const std::vector<ReplicaResult>& rows) {
    // slips selected by an earlier version of the job keep their rows
    std::map<std::int64_t, SlipRecord> slips = stored_slips_;
    for (const auto& slip : selected_) slips[slip.index] = slip;
    std::vector<SlipRecord> all;
    for (const auto& [index, slip] : slips) all.push_back(slip);
    write_results(job_.results, results_exist_, job_.text, job_.origin, dt_, all, rows, failed_);
    results_exist_ = true;
  }

  void run_locally() {
    started_tasks();
    const Task task = queue_.front();
    queue_.pop_front();
    double steps = 0;
    try {
      const auto rows = run_task(job_, task, steps);
      record(rows, steps);
    } catch (const std::exception& e) {
      failed_.push_back({task.slip, task.fork_step, e.what()});
      ++tasks_done_;
      write({});
    }
  }

  // Hands out tasks and takes results; blocks for a message when asked to.
  void serve(bool block) {
    while (true) {
      int flag = 0;
      MPI_Status status;
      if (block) {
        wait_for_message(MPI_ANY_SOURCE, &status);
        flag = 1;
        block = false;
      } else {
        MPI_Iprobe(MPI_ANY_SOURCE, MPI_ANY_TAG, MPI_COMM_WORLD, &flag, &status);
      }
      if (flag) {
        const int source = status.MPI_SOURCE;
        if (status.MPI_TAG == kFailed) {
          int length = 0;
          MPI_Get_count(&status, MPI_CHAR, &length);
          std::string message(static_cast<std::size_t>(length), '\0');
          MPI_Recv(message.data(), length, MPI_CHAR, source, kFailed, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
          const Task& t = assigned_[source];
          failed_.push_back({t.slip, t.fork_step, message});
          ++tasks_done_;
          --in_flight_;
          write({});
        } else {
          int length = 0;
          MPI_Get_count(&status, MPI_DOUBLE, &length);
          std::vector<double> buffer(static_cast<std::size_t>(length));
          MPI_Recv(buffer.data(), length, MPI_DOUBLE, source, status.MPI_TAG, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
          if (status.MPI_TAG == kResult) {
            double steps = 0;
            const auto rows = decode_results(buffer, steps);
            record(rows, steps);
            --in_flight_;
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
    const std::size_t left = queue_.size() + static_cast<std::size_t>(in_flight_);
    const double per_task = tasks_done_ > 0 ? elapsed / static_cast<double>(tasks_done_) : NAN;
    std::fprintf(stderr, "sweep: t = %.1f / %.1f, tasks %zu done / %zu queued / %zu total, %.0f replica steps/s, ETA %s\n",
                 driver_->engine().time(), static_cast<double>(target_) * dt_, tasks_done_, left, tasks_total_, rate,
                 driving() ? "after driving" : format_duration(per_task * static_cast<double>(left)).c_str());
  }

  const SweepJob& job_;
  int ranks_;
  FileLock lock_;
  std::optional<TrajectoryDriver> driver_;
  std::optional<SlipDetector> detector_;
  double dt_ = 0;
  std::int64_t target_ = 0, slips_seen_ = 0;
  std::vector<SlipRecord> selected_;
  std::map<std::int64_t, SlipRecord> stored_slips_;
  std::set<std::size_t> matched_times_;
  std::set<ReplicaKey> done_;
  std::vector<FailedTask> failed_;
  std::deque<Task> queue_;
  std::deque<int> idle_;
  std::map<int, Task> assigned_;
  int in_flight_ = 0;
  std::size_t tasks_total_ = 0, tasks_done_ = 0, results_done_ = 0;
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
      double steps = 0;
      const auto rows = run_task(job, task, steps);
      const auto message = encode(rows, steps);
      MPI_Send(message.data(), static_cast<int>(message.size()), MPI_DOUBLE, 0, kResult, MPI_COMM_WORLD);
    } catch (const std::exception& e) {
      const std::string what = e.what();
      MPI_Send(what.data(), static_cast<int>(what.size()), MPI_CHAR, 0, kFailed, MPI_COMM_WORLD);
    }
  }
}

}  // namespace

void write_advance_table(const ResultsContent& c, double beta, std::ostream& out) {
  // curves: (slip, kind, shape, alpha, omega) -> fork time -> dx_top
  std::map<std::tuple<std::int64_t, int, int, double, double>, std::map<double, double>> curves;
  for (const auto& r : c.results) curves[{r.slip, r.kind, r.shape, r.alpha, r.omega}][r.t] = r.dx_top;
  std::map<std::int64_t, SlipRecord> slips;
  for (const auto& s : c.slips) slips[s.index] = s;
  out << "slip,t_s,size,kind,shape,alpha,omega,dt_a,note\n";
  char line[256];
  for (const auto& [key, curve] : curves) {
    const auto& [slip, kind, shape, alpha, omega] = key;
    const SlipRecord& s = slips.at(slip);
    std::vector<double> t, dx;
    for (const auto& [time, value] : curve) {
      if (time > s.t_start) continue;
      t.push_back(time);
      dx.push_back(value);
    }
    const AdvanceTime a = advance_time(t, dx, s.t_start, beta * s.size);
    char dt_a[32] = "";
    if (a.dt_a) std::snprintf(dt_a, sizeof dt_a, "%.10g", *a.dt_a);
    std::snprintf(line, sizeof line, "%lld,%.10g,%.10g,%s,%s,%.10g,%.10g,%s,%s\n", static_cast<long long>(slip), s.t_start,
                  s.size, kind_name(static_cast<PulseKind>(kind)).c_str(), shape_name(static_cast<PulseShape>(shape)).c_str(),
                  alpha, omega, dt_a, a.note.c_str());
    out << line;
  }
}

void write_curves(const ResultsContent& c, std::ostream& out) {
  std::map<std::tuple<std::int64_t, int, int, double, double, double>, const ReplicaResult*> sorted;
  for (const auto& r : c.results) sorted[{r.slip, r.kind, r.shape, r.alpha, r.omega, r.t}] = &r;
  out << "slip,kind,shape,alpha,omega,t,dx,response\n";
  char line[256];
  for (const auto& [key, r] : sorted) {
    std::snprintf(line, sizeof line, "%lld,%s,%s,%.10g,%.10g,%.10g,%.10g,%.10g\n", static_cast<long long>(r->slip),
                  kind_name(static_cast<PulseKind>(r->kind)).c_str(), shape_name(static_cast<PulseShape>(r->shape)).c_str(),
                  r->alpha, r->omega, r->t, r->dx_top, r->response);
    out << line;
  }
}

int table_command(const std::string& path, std::optional<double> beta, bool curves, std::ostream& out) {
  const ResultsContent c = read_results(path);
  if (beta && !(*beta > 0 && *beta <= 1)) throw InputError("--beta must be in (0, 1]");
  if (curves) write_curves(c, out);
  else write_advance_table(c, beta.value_or(parse_job(c.job_text, c.job_origin).beta), out);
  return 0;
}

int status_command(const std::string& path, std::ostream& out) {
  const ResultsContent c = read_results(path);
  const SweepJob job = parse_job(c.job_text, c.job_origin);
  const std::size_t per_fork = job.kinds.size() * job.shapes.size() * job.alphas.size() * job.omegas.size();
  std::set<std::pair<std::int64_t, std::int64_t>> forks_done;
  std::map<std::pair<std::int64_t, std::int64_t>, std::size_t> per_task;
  for (const auto& r : c.results) ++per_task[{r.slip, r.fork_step}];
  for (const auto& [task, n] : per_task)
    if (n >= per_fork) forks_done.insert(task);
  // fork times before t = 0 are skipped, as the sweep skips them
  const double dt = c.dt;
  std::size_t expected_tasks = 0;
  for (const auto& s : c.slips)
    for (const double offset : job.offsets) expected_tasks += std::llround((s.t_start - offset) / dt) >= 0;
  out << "job: " << c.job_origin << "\n"
      << "slips selected: " << c.slips.size() << (job.count > 0 ? " of " + std::to_string(job.count) : std::string()) << "\n"
      << "tasks (fork times) done: " << forks_done.size() << " of " << expected_tasks << " for the selected slips\n"
      << "replicas done: " << c.results.size() << " of " << expected_tasks * per_fork << "\n"
      << "pending tasks: " << (expected_tasks - std::min(expected_tasks, forks_done.size() + c.failed.size())) << "\n"
      << "failed tasks: " << c.failed.size() << "\n";
  for (const auto& f : c.failed)
    out << "  slip " << f.slip << " fork step " << f.fork_step << ": " << f.message << "\n";
  return 0;
}

int sweep_command(const std::string& job_path, std::ostream& out) {
  MPI_Init(nullptr, nullptr);
  int rank = 0, ranks = 1;
  MPI_Comm_rank(MPI_COMM_WORLD, &rank);
  MPI_Comm_size(MPI_COMM_WORLD, &ranks);
  int code = 0;
  try {
    // Every rank reads the job (it is small); rank 0 alone checks files.
    const SweepJob job = job_path.empty() ? demo_job() : load_job(job_path);
    if (rank == 0) {
      std::optional<Master> master;
      int ok = 0;
      try {
        master.emplace(job, ranks);
        ok = 1;
      } catch (...) {
        MPI_Bcast(&ok, 1, MPI_INT, 0, MPI_COMM_WORLD);
        throw;
      }
      MPI_Bcast(&ok, 1, MPI_INT, 0, MPI_COMM_WORLD);
      try {
        code = master->run();
      } catch (const std::exception& e) {
        // the workers wait for tasks: only an abort ends them now
        std::fprintf(stderr, "slipfork: %s\n", e.what());
        MPI_Abort(MPI_COMM_WORLD, dynamic_cast<const InputError*>(&e) ? 2 : 3);
      }
      if (code == 0) write_advance_table(read_results(job.results), job.beta, out);
    } else {
      int ok = 0;
      MPI_Bcast(&ok, 1, MPI_INT, 0, MPI_COMM_WORLD);
      if (ok) worker(job);
      else code = 2;
    }
  } catch (const InputError& e) {
    if (rank == 0) std::fprintf(stderr, "slipfork: %s\n", e.what());
    code = 2;
  } catch (const SimulationError& e) {
    if (rank == 0) std::fprintf(stderr, "slipfork: %s\n", e.what());
    MPI_Abort(MPI_COMM_WORLD, 3);
  }
  MPI_Finalize();
  return code;
}

}  // namespace slipfork
