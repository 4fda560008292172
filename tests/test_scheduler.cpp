// The sweep's scheduler on its own: no MPI, no files, no engine. Its
// answers are checked against the job's own fork grid (fork_steps), and its
// forks.refine bisection against the same bisection run outside it.
#include <catch2/catch.hpp>

#include <algorithm>
#include <climits>
#include <cstdint>
#include <cmath>
#include <map>
#include <random>
#include <set>

#include "analysis/resonance.hpp"
#include "jobs/scheduler.hpp"
#include "replica/perturbation.hpp"

using namespace slipfork;

namespace {

constexpr double kDt = 0.005;

SweepJob scheduler_job(const std::string& forks_extra = "", const std::string& pulses = "omega = [3.0, 30.0]\n") {
  const std::string text =
      "[trajectory]\nfile = \"traj.h5\"\nuntil = 60.0\n"
      "[forks]\nwindow = 4.0\nspacing = 0.5\n" + forks_extra +
      "[pulses]\n" + pulses + "kinds = [\"P+\", \"P-\"]\nalpha = [0.02]\ntau = 4.0\n"
      "[output]\nfile = \"results.h5\"\n";
  return parse_job(text, "scheduler.toml");
}

SlipRecord slip_at(std::int64_t index, double t_start, double size) {
  return {0, index, t_start, t_start + 1.0, size, t_start - 4.0};
}

// A made-up response that crosses beta size once in each curve's window, at
// a time that depends on the curve: dx rises linearly to the slip.
double synthetic_dx(double t, double t_s, const ReplicaParameters& p) {
  const double onset = t_s - 1.0 - 0.3 * std::log(p.omega) - (p.kind == PulseKind::PressureMinus ? 0.7 : 0.0);
  return std::max(0.0, t - onset) * 0.01;
}

// A made-up resonance: a Gaussian in ln omega peaked at omega0 (another for
// each kind), the same at every fork but for a small fork-dependent tilt.
double peak_omega(PulseKind kind) { return kind == PulseKind::PressurePlus ? 5.3 : 2.2; }
double synthetic_response(std::int64_t fork_step, const ReplicaParameters& p) {
  const double u = std::log(p.omega / peak_omega(p.kind));
  return std::exp(-u * u / (2 * 0.3 * 0.3)) * (1.0 + 1e-4 * static_cast<double>(fork_step % 7) * u);
}

TaskResult synthetic_outcome(const Task& task, double t_s) {
  TaskResult out;
  for (const auto& p : task.replicas) {
    ReplicaResult r;
    r.slip = task.slip;
    r.fork_step = task.fork_step;
    r.t = static_cast<double>(task.fork_step) * kDt;
    r.pulse = p;
    r.dx_top = synthetic_dx(r.t, t_s, p);
    r.response = synthetic_response(task.fork_step, p);
    out.rows.push_back(r);
  }
  return out;
}

// (fork step, omega, kind) of every replica the scheduler hands out, run
// to completion with tasks completed in the order `pick` chooses among
// those handed out and not yet completed.
std::set<std::tuple<std::int64_t, double, int>> run_all(Scheduler s, double t_s, std::mt19937* shuffle,
                                                        std::vector<ReplicaResult>* rows = nullptr,
                                                        std::size_t stop_after = SIZE_MAX) {
  std::set<std::tuple<std::int64_t, double, int>> seen;
  std::vector<Task> out;
  while (true) {
    // hand out a few at a time (as free workers would), complete one
    while (out.size() < 3)
      if (auto t = s.next()) out.push_back(*t);
      else break;
    if (out.empty()) break;
    std::size_t k = shuffle ? std::uniform_int_distribution<std::size_t>(0, out.size() - 1)(*shuffle) : 0;
    const Task task = out[k];
    out.erase(out.begin() + static_cast<std::ptrdiff_t>(k));
    if (seen.size() >= stop_after) break;  // killed here: what is stored so far
    for (const auto& p : task.replicas) {
      const bool fresh = seen.insert({task.fork_step, p.omega, static_cast<int>(p.kind)}).second;
      REQUIRE(fresh);  // no replica is handed out twice
    }
    const TaskResult result = synthetic_outcome(task, t_s);
    if (rows) rows->insert(rows->end(), result.rows.begin(), result.rows.end());
    s.completed(task, result);
  }
  return seen;
}

// The scheduler of the default job, a slip at t = 20 and its fork grid,
// which several tests start from.
struct OneSlip {
  const SweepJob job = scheduler_job();
  Scheduler s{job, kDt};
  const SlipRecord slip = slip_at(0, 20.0, 0.1);
  const std::vector<std::int64_t> grid = fork_steps(job, slip.t_start, slip.window_start, kDt);
};

}  // namespace

TEST_CASE_METHOD(OneSlip, "a selected slip queues one task per fork time of the grid with every replica", "[scheduler]") {
  REQUIRE(grid.size() > 3);
  CHECK(s.select(slip, 1000000) == grid.size());
  CHECK(s.tasks_total() == grid.size());
  for (const std::int64_t step : grid) {
    const auto task = s.next();
    REQUIRE(task);
    CHECK(task->fork_step == step);  // in fork-time order
    REQUIRE(task->replicas.size() == replicas_per_fork(job));
    for (const auto& p : task->replicas) {
      CHECK(p.tau == job.tau);
      CHECK(p.k == step_divisor(p.omega, kDt));
    }
  }
  CHECK_FALSE(s.next());
}

TEST_CASE_METHOD(OneSlip, "next_preferred takes the first queued task it accepts and leaves the rest in order", "[scheduler]") {
  REQUIRE(grid.size() > 4);
  s.select(slip, 1000000);
  const std::set<std::int64_t> wanted{grid[2], grid[4]};
  const auto accept = [&](const Task& t) { return wanted.count(t.fork_step) > 0; };
  const auto first = s.next_preferred(accept);
  REQUIRE(first);
  CHECK(first->fork_step == grid[2]);
  CHECK(first->replicas.size() == replicas_per_fork(job));
  const auto second = s.next_preferred(accept);
  REQUIRE(second);
  CHECK(second->fork_step == grid[4]);
  CHECK_FALSE(s.next_preferred(accept));  // none left that it accepts: nothing taken
  CHECK(s.queued() == grid.size() - 2);
  std::vector<std::int64_t> order;
  while (auto t = s.next()) order.push_back(t->fork_step);
  std::vector<std::int64_t> rest;
  for (const std::int64_t g : grid)
    if (!wanted.count(g)) rest.push_back(g);
  CHECK(order == rest);
}

TEST_CASE("next_preferred looks only at the queue's first kPreferredWindow tasks, where refinements put theirs", "[scheduler]") {
  const SweepJob job = scheduler_job();
  // slips of one time and size: each queues the same forks as tasks of its own
  REQUIRE_FALSE(fork_steps(job, 20.0, 16.0, kDt).empty());
  const auto filled = [&] {
    Scheduler s(job, kDt);
    for (std::int64_t i = 0; s.queued() <= Scheduler::kPreferredWindow; ++i) s.select(slip_at(i, 20.0, 0.1), 1000000);
    return s;
  };
  Scheduler drained = filled();
  std::vector<Task> queued;
  while (auto t = drained.next()) queued.push_back(*t);
  const auto at = [](const Task& task) { return [task](const Task& t) { return t.slip == task.slip && t.fork_step == task.fork_step; }; };
  Scheduler s = filled();
  CHECK_FALSE(s.next_preferred(at(queued.back())));  // past the window
  const auto inside = s.next_preferred(at(queued[Scheduler::kPreferredWindow - 1]));
  REQUIRE(inside);
  CHECK(inside->slip == queued[Scheduler::kPreferredWindow - 1].slip);
  CHECK(inside->fork_step == queued[Scheduler::kPreferredWindow - 1].fork_step);
}

TEST_CASE_METHOD(OneSlip, "forks past the last snapshot wait for the drive, then join the queue in order", "[scheduler]") {
  const std::int64_t on_disk = grid[grid.size() / 2];
  const std::size_t ready = static_cast<std::size_t>(std::count_if(grid.begin(), grid.end(), [&](auto g) { return g <= on_disk; }));
  CHECK(s.select(slip, on_disk) == ready);
  CHECK(s.deferred() == grid.size() - ready);
  s.release(grid.back() - 1);
  CHECK(s.deferred() == 1);
  CHECK(s.queued() == grid.size() - 1);
  CHECK(s.drop_deferred() == 1);
  CHECK(s.tasks_total() == grid.size() - 1);
  std::vector<std::int64_t> order;
  while (auto t = s.next()) order.push_back(t->fork_step);
  CHECK(order == std::vector<std::int64_t>(grid.begin(), grid.end() - 1));
}

TEST_CASE("a resumed scheduler skips stored replicas and retries failed tasks", "[scheduler]") {
  const SweepJob job = scheduler_job();
  const SlipRecord slip = slip_at(0, 20.0, 0.1);
  const auto grid = fork_steps(job, slip.t_start, slip.window_start, kDt);
  // the first run: the first fork done, the second failed
  Scheduler first(job, kDt);
  first.select(slip, 1000000);
  const Task done = *first.next();
  const TaskResult result = synthetic_outcome(done, slip.t_start);
  first.completed(done, result);
  const Task broken = *first.next();
  first.failed(broken, "lane 3 is non-finite");
  REQUIRE(first.failures().size() == 1);
  ResultsContent stored;
  stored.slips = first.slips();
  stored.results = result.rows;
  stored.failed = first.failures();
  // one replica of the third fork stored too
  const Task third = *first.next();
  stored.results.push_back(synthetic_outcome(third, slip.t_start).rows[0]);

  Scheduler resumed(job, kDt);
  resumed.adopt(stored);
  CHECK(resumed.failures().size() == 1);
  CHECK(resumed.select(slip, 1000000) == grid.size() - 1);
  CHECK(resumed.tasks_done() == 1);         // the first fork: nothing left
  CHECK(resumed.failures().empty());        // queued again, its failure goes
  const Task retried = *resumed.next();
  CHECK(retried.fork_step == broken.fork_step);
  CHECK(retried.replicas.size() == replicas_per_fork(job));
  const Task partial = *resumed.next();
  CHECK(partial.fork_step == third.fork_step);
  CHECK(partial.replicas.size() == replicas_per_fork(job) - 1);
}

TEST_CASE("forks.refine adds the same fork times whatever the order tasks complete in", "[scheduler]") {
  const SweepJob job = scheduler_job("refine = 0.02\n");
  const SlipRecord slip = slip_at(0, 20.0, 0.1);
  Scheduler s(job, kDt);
  s.select(slip, 1000000);
  const auto in_order = run_all(s, slip.t_start, nullptr);
  std::mt19937 rng(7);
  for (int trial = 0; trial < 5; ++trial) CHECK(run_all(s, slip.t_start, &rng) == in_order);

  // Each curve's fork steps are the grid's and those the bisection asks for,
  // run here outside the scheduler on the same synthetic responses.
  const auto grid = fork_steps(job, slip.t_start, slip.window_start, kDt);
  std::size_t refined = 0;
  for (const auto kind : job.kinds)
    for (const double omega : job.omegas) {
      ReplicaParameters p;
      p.kind = kind;
      p.omega = omega;
      std::vector<std::int64_t> steps(grid.begin(), grid.end());
      while (true) {
        std::sort(steps.begin(), steps.end());
        std::vector<double> dx;
        for (const auto step : steps) dx.push_back(synthetic_dx(static_cast<double>(step) * kDt, slip.t_start, p));
        const auto next = refinement_step(steps, dx, kDt, slip.t_start, job.beta * slip.size, job.rule, *job.refine);
        if (!next) break;
        steps.push_back(*next);
      }
      refined += steps.size() - grid.size();
      for (const auto step : steps) CHECK(in_order.count({step, omega, static_cast<int>(kind)}) == 1);
    }
  CHECK(refined > 0);
  CHECK(in_order.size() == grid.size() * job.kinds.size() * job.omegas.size() + refined);
}

TEST_CASE("a replay on P workers takes the ceiling of tasks over P durations and batches rank 0's writes", "[scheduler]") {
  const SweepJob job = scheduler_job();
  Scheduler s(job, kDt);
  s.select(slip_at(0, 20.0, 0.1), 1000000);
  s.select(slip_at(1, 40.0, 0.1), 1000000);
  const std::size_t tasks = s.queued();
  const auto unit = [](const Task&) { return 2.0; };
  const auto outcome = [](const Task& t) { return synthetic_outcome(t, 20.0); };
  for (const int workers : {1, 2, 3, 5, 64}) {
    const ReplayedSweep r = replay(s, workers, unit, outcome);
    const double rounds = std::ceil(static_cast<double>(tasks) / workers);
    CHECK(r.tasks == tasks);
    CHECK(r.wall == 2.0 * rounds);
    CHECK(r.busy == 2.0 * static_cast<double>(tasks));
    CHECK(r.efficiency == Approx(static_cast<double>(tasks) / (workers * rounds)).epsilon(1e-12));
  }
  // one long task bounds the wall time however many workers there are
  const SlipRecord first_slip = slip_at(0, 20.0, 0.1);
  const std::int64_t first_fork = fork_steps(job, first_slip.t_start, first_slip.window_start, kDt).front();
  const auto one_long = [&](const Task& t) { return t.fork_step == first_fork ? 100.0 : 1.0; };
  CHECK(replay(s, 1000, one_long, outcome).wall == 100.0);
  // rank 0 writes each result before its worker goes on: one worker waits for
  // every write; as many workers as tasks end together and share one write
  CHECK(replay(s, 1, unit, outcome, 0.25).wall == Approx(static_cast<double>(tasks) * 2.25).epsilon(1e-12));
  CHECK(replay(s, static_cast<int>(tasks), unit, outcome, 0.25).wall == 2.25);
  // a result that arrives while rank 0 writes waits for the next write
  const auto staggered = [&](const Task& t) { return t.fork_step == first_fork ? 2.0 : 2.1; };
  CHECK(replay(s, static_cast<int>(tasks), staggered, outcome, 0.25).wall == Approx(2.5).epsilon(1e-12));
}

TEST_CASE("pulses.refine closes in on each peak with the same frequencies in any order and resumed", "[scheduler]") {
  const double tol = 0.02;
  const SweepJob job = scheduler_job("", "omega = [1.0, 1.6, 2.5, 4.0, 6.3, 10.0]\nrefine = " + std::to_string(tol) + "\n");
  const SlipRecord slip = slip_at(0, 20.0, 0.1);
  Scheduler s(job, kDt);
  s.select(slip, 1000000);
  std::vector<ReplicaResult> rows;
  const auto in_order = run_all(s, slip.t_start, nullptr, &rows);
  std::mt19937 rng(11);
  for (int trial = 0; trial < 4; ++trial) CHECK(run_all(s, slip.t_start, &rng) == in_order);

  const auto grid = fork_steps(job, slip.t_start, slip.window_start, kDt);
  for (const auto kind : job.kinds) {
    INFO("kind " << kind_name(kind));
    // every fork has every frequency of the group, and more than the grid's
    std::set<double> omegas;
    for (const auto& [step, omega, k] : in_order)
      if (k == static_cast<int>(kind)) omegas.insert(omega);
    CHECK(omegas.size() > job.omegas.size());
    for (const double omega : omegas)
      for (const auto step : grid) CHECK(in_order.count({step, omega, static_cast<int>(kind)}) == 1);
    // the bisection has stopped: the bracket is narrower than tol omega_tr, and omega_tr is the peak
    const std::vector<double> w(omegas.begin(), omegas.end());
    std::vector<std::vector<double>> responses;
    for (const auto step : grid) {
      std::vector<double> row;
      for (const double omega : w) {
        ReplicaParameters p;
        p.kind = kind;
        p.omega = omega;
        row.push_back(synthetic_response(step, p));
      }
      responses.push_back(row);
    }
    CHECK(refinement_frequencies(w, responses, tol).empty());
    const Resonance r = estimate_resonance(w, responses);
    REQUIRE(r.omega_tr);
    CHECK(std::abs(*r.omega_tr / peak_omega(kind) - 1) < tol);
  }

  // killed after a third of the replicas, resumed from what was stored: the same replicas in all
  std::vector<ReplicaResult> prefix;
  Scheduler first(job, kDt);
  first.select(slip, 1000000);
  const auto before = run_all(first, slip.t_start, nullptr, &prefix, in_order.size() / 3);
  ResultsContent stored;
  stored.slips = {slip};
  stored.results = prefix;
  Scheduler resumed(job, kDt);
  resumed.adopt(stored);
  resumed.select(slip, 1000000);
  auto after = run_all(resumed, slip.t_start, &rng);
  for (const auto& replica : before) CHECK(after.count(replica) == 0);  // nothing stored is run again
  after.insert(before.begin(), before.end());
  CHECK(after == in_order);
}
