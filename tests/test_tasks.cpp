// Fork tasks run together (run_tasks): each task's rows are the bits
// run_task gives it alone, whatever forks share its batches, and a task that
// fails fails alone.
#include <catch2/catch.hpp>

#include <algorithm>
#include <vector>

#include "jobs/job.hpp"
#include "jobs/task.hpp"
#include "replica/fork.hpp"
#include "replica/replica.hpp"
#include "replica_helpers.hpp"
#include "sweep_helpers.hpp"

using namespace slipfork;
using namespace slipfork::testing;

namespace {

SweepJob tasks_job() {
  JobSpec spec;
  spec.trajectory = "file = \"" + replica_trajectory().path + "\"\nuntil = 40.0\n";
  return parse_job(spec.text(), "job");
}

// A fork task at `fork_step`: P+ trains at k = 1 and a P- and a sigma- train
// at k = 5, all of amplitude alpha.
Task task_at(const SweepJob& job, std::int64_t fork_step, double alpha) {
  const double dt = TrajectoryFile(replica_trajectory().path).header().config.run.dt;
  Task task{0, 1, fork_step, {}, false};
  auto add = [&](PulseKind kind, double omega) {
    ReplicaParameters p;
    p.kind = kind;
    p.alpha = alpha;
    p.omega = omega;
    p.tau = job.tau;
    p.k = step_divisor(omega, dt);
    task.replicas.push_back(p);
  };
  for (const double omega : {2.0, 5.0, 9.0}) add(PulseKind::PressurePlus, omega);
  add(PulseKind::PressureMinus, 300.0);
  add(PulseKind::ShearMinus, 300.0);
  return task;
}

// steps: the replica steps counted too (a fallback after a failure counts
// only what it ran again, the forks and references the group left cached)
void check_same_rows(const TaskResult& got, const TaskResult& alone, bool steps) {
  REQUIRE(got.rows.size() == alone.rows.size());
  if (steps) CHECK(got.replica_steps == alone.replica_steps);
  for (std::size_t n = 0; n < got.rows.size(); ++n) {
    INFO("row " << n);
    CHECK(got.rows[n].fork_step == alone.rows[n].fork_step);
    CHECK(got.rows[n].pulse.k == alone.rows[n].pulse.k);
    CHECK(same_bits(got.rows[n].dx_top, alone.rows[n].dx_top));
    CHECK(same_bits(got.rows[n].dz_top, alone.rows[n].dz_top));
    CHECK(same_bits(got.rows[n].response, alone.rows[n].response));
    REQUIRE(got.rows[n].layers.size() == alone.rows[n].layers.size());
    for (std::size_t z = 0; z < got.rows[n].layers.size(); ++z)
      CHECK(same_bits(got.rows[n].layers[z].dx, alone.rows[n].layers[z].dx));
  }
}

}  // namespace

TEST_CASE("fork tasks run together give each task's rows of run_task alone", "[tasks]") {
  SweepJob job = tasks_job();
  job.tau = stick_tau;
  const std::int64_t s = stick_fork().fork.step;
  // three forks whose groups of one k (4 lanes at k = 1, 3 at k = 5 with the
  // reference) fill batches together
  const std::vector<Task> tasks{task_at(job, s - 150, 0.02), task_at(job, s, 0.02), task_at(job, s - 700, 0.02)};
  TaskCache together;
  const std::vector<TaskOutcome> outcomes = run_tasks(job, tasks, together);
  REQUIRE(outcomes.size() == tasks.size());
  // A fork replays from the unit's fork before it (s - 700, s - 150, s) when
  // no snapshot lies between them, so its replay is the shorter of the two:
  // the same replica steps as alone, less what that saved.
  const TrajectoryFile file(replica_trajectory().path);
  const std::vector<std::int64_t> before{s - 700, s - 150, -1};  // of each task, -1: none
  double saved = 0;
  for (std::size_t t = 0; t < tasks.size(); ++t) {
    INFO("task " << t);
    REQUIRE(outcomes[t].result);
    TaskCache alone;
    const TaskResult by_itself = run_task(job, tasks[t], alone);
    check_same_rows(*outcomes[t].result, by_itself, false);
    const std::int64_t own = fork_at_step(file, tasks[t].fork_step).replayed_steps;
    const std::int64_t replay = before[t] < 0 ? own : std::min(own, tasks[t].fork_step - before[t]);
    CHECK(outcomes[t].result->replica_steps == by_itself.replica_steps - static_cast<double>(own - replay));
    saved += static_cast<double>(own - replay);
  }
  CHECK(saved > 0);  // the replay from a fork before it was taken
}

TEST_CASE("a fork task that fails among others run together fails alone, with its own message", "[tasks]") {
  SweepJob job = tasks_job();
  job.tau = stick_tau;
  const std::int64_t s = stick_fork().fork.step;
  // 200 times the load: the overlap guard fires in the middle task's replicas
  const std::vector<Task> tasks{task_at(job, s - 150, 0.02), task_at(job, s - 100, 200.0), task_at(job, s, 0.02)};
  TaskCache together;
  const std::vector<TaskOutcome> outcomes = run_tasks(job, tasks, together);
  REQUIRE(outcomes.size() == 3);
  std::string alone_error;
  try {
    TaskCache alone;
    run_task(job, tasks[1], alone);
  } catch (const std::exception& e) {
    alone_error = e.what();
  }
  REQUIRE_FALSE(alone_error.empty());
  CHECK_FALSE(outcomes[1].result);
  CHECK(outcomes[1].failure == alone_error);
  for (const std::size_t t : {0u, 2u}) {
    INFO("task " << t);
    REQUIRE(outcomes[t].result);
    TaskCache alone;
    check_same_rows(*outcomes[t].result, run_task(job, tasks[t], alone), false);
  }
}

TEST_CASE("a rank's references outlive its forks: a later task at a dropped fork runs no reference and gives the same rows", "[tasks]") {
  SweepJob job = tasks_job();
  job.tau = stick_tau;
  const std::int64_t s = stick_fork().fork.step;
  const double dt = TrajectoryFile(replica_trajectory().path).header().config.run.dt;
  // one P+ train at k = 1 per task, as a refinement adds them
  auto one_train = [&](std::int64_t fork_step, double omega) {
    Task task{0, 1, fork_step, {}, false};
    ReplicaParameters p;
    p.kind = PulseKind::PressurePlus;
    p.alpha = 0.02;
    p.omega = omega;
    p.tau = job.tau;
    p.k = step_divisor(omega, dt);
    task.replicas.push_back(p);
    return task;
  };
  const Task first = one_train(s, 5.0), other = one_train(s - 150, 5.0), again = one_train(s, 6.0);
  REQUIRE(again.replicas[0].k == first.replicas[0].k);
  TaskCache cache;
  run_task(job, first, cache);
  REQUIRE(cache.references.runs() == 1);
  REQUIRE(cache.forks.size() == 1);
  // room for one fork only, by either bound
  SECTION("by their count") { cache.max_forks = 1; }
  SECTION("by their bytes") { cache.max_fork_bytes = array_bytes(cache.forks.at(s).state) * 3 / 2; }
  run_task(job, other, cache);  // no room for its fork: the forks go, the references stay
  CHECK(cache.forks.count(s) == 0);
  CHECK(cache.forks.size() == 1);
  REQUIRE(cache.references.runs() == 2);
  const TaskResult got = run_task(job, again, cache);
  CHECK(cache.references.runs() == 2);
  TaskCache fresh;
  const TaskResult alone = run_task(job, again, fresh);
  check_same_rows(got, alone, false);
  // Alone it ran the reference too (tau / dt steps at k); both replayed the
  // fork from its snapshot (the cache, with room for one fork, dropped
  // `other`'s to take it).
  CHECK(got.replica_steps == alone.replica_steps - job.tau / dt * static_cast<double>(again.replicas[0].k));
}
