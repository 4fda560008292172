// Replicas (SPEC, "Replicas"): exact forks, alpha = 0 replicas equal to
// their reference bit for bit, the signs of the response in a stick phase,
// the dt / k rule with its shared reference, and the fork / relax command
// lines.
#include <catch2/catch.hpp>

#include <cmath>
#include <filesystem>
#include <numbers>
#include <sstream>
#include <string>
#include <vector>

#include "storage/snapshot.hpp"
#include "replica_helpers.hpp"

using namespace slipfork;
using namespace slipfork::testing;
namespace fs = std::filesystem;

namespace {

const PulseKind kKinds[] = {PulseKind::PressurePlus, PulseKind::PressureMinus, PulseKind::ShearPlus,
                            PulseKind::ShearMinus};
const PulseShape kShapes[] = {PulseShape::Train, PulseShape::Single, PulseShape::Sine};

std::vector<std::string> split(const std::string& text, char sep) {
  std::vector<std::string> out;
  std::string item;
  std::istringstream in(text);
  while (std::getline(in, item, sep)) out.push_back(item);
  return out;
}

// "%.17g": the CLI gets the very double the library is given.
std::string exact(double v) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}

// |a - b| within the relative precision of a "%.10g" print: half a unit in
// the 10th significant digit is at most 5e-10 relative; 1e-9 leaves room
// for the library's own rounding of b.
bool printed_equal(double printed, double value) {
  return std::fabs(printed - value) <= 1e-9 * std::fabs(value) || printed == value;
}

}  // namespace

TEST_CASE("a replica engine is the fork state bit for bit, with the drive stopped at X_a(t)", "[replica]") {
  const ForkPoint& fork = stick_fork().fork;
  Engine engine = replica_engine(fork, 1);
  // The restored state is the fork's, bit for bit, and the stopped anchor is
  // the one of the master's time grid.
  CHECK(divergence(engine.capture(), [&] {
          DynamicState s = fork.state;
          s.anchor0 = fork.anchor;  // stop_drive re-anchors at X_a(t)
          return s;
        }()).empty());
  CHECK(same_bits(engine.anchor(), fork.anchor));
  CHECK(same_bits(engine.shear_stress(), fork.sigma));
  engine.run_steps(200);
  CHECK(same_bits(engine.anchor(), fork.anchor));  // v_d = 0: the anchor does not move

  // At dt / k the step count is scaled by k, so time stays step x dt; k = 2
  // halves dt exactly, so the time is bitwise the fork's; k = 3 only to
  // rounding (dt / 3 is inexact: one rounding of dt / 3 and one of the
  // product, 2 ulps, well inside 1e-15 relative).
  const Engine halved = replica_engine(fork, 2);
  CHECK(halved.dt() == fork.config.run.dt / 2);
  CHECK(halved.step_count() == 2 * fork.step);
  CHECK(same_bits(halved.time(), fork.time));
  const Engine third = replica_engine(fork, 3);
  CHECK(third.step_count() == 3 * fork.step);
  CHECK(third.time() == Approx(fork.time).epsilon(1e-15));
}

TEST_CASE("a perturbed replica with alpha = 0 equals its reference bit for bit, every kind and shape", "[replica]") {
  const ForkPoint& fork = stick_fork().fork;
  const double dt = fork.config.run.dt;
  const double tau = 1.0;
  // k = 1 (2 pulses over tau) and k = 2 (omega = 30 pi: period 1/15 < 20 dt)
  for (const double omega : {omega_of_pulses(2, tau), 30 * std::numbers::pi}) {
    const std::int64_t k = step_divisor(omega, dt);
    const ReplicaEnd reference = run_replica(fork, k, tau, nullptr);
    REQUIRE(reference.steps == std::llround(static_cast<double>(k) * tau / dt));
    ReferenceCache cache;
    for (const PulseKind kind : kKinds)
      for (const PulseShape shape : kShapes) {
        const Perturbation p{kind, shape, omega, 0.0, tau};
        INFO(kind_name(kind) << " " << shape_name(shape) << " omega " << omega << " k " << k);
        const ReplicaEnd perturbed = run_replica(fork, k, tau, &p);
        const std::string report = end_divergence(perturbed, reference);
        INFO(report);
        CHECK(report.empty());
        const Response r = respond(fork, p, cache);
        CHECK(r.k == k);
        CHECK(same_bits(r.dX, 0.0));
        CHECK(same_bits(r.dZ, 0.0));
        CHECK(r.layers.size() == reference.layers.size());
        for (const auto& layer : r.layers) CHECK(same_bits(layer.dx, 0.0));
      }
  }
}

TEST_CASE("run_replica applies the load f(t_p - t) at each step's own time, at dt / k", "[replica]") {
  // The SPEC's forcing written out: at the force evaluation of step m of
  // the replica (time t + m dt / k) the plate gets pulse_force at
  // s = m dt / k, with X = P0 or sigma(t) and the area Lx Ly. A replica run
  // by hand with it must end bitwise where run_replica ends (a forcing one
  // step late, at the master's dt, or with another X or area would not).
  const ForkPoint& fork = stick_fork().fork;
  const double tau = 0.5, p0 = fork.config.load.p0, area = fork.config.box.lx * fork.config.box.ly;
  const double lx = fork.config.box.lx;
  for (const double omega : {omega_of_pulses(1.5, tau), 30 * std::numbers::pi})
    for (const PulseKind kind : kKinds)
      for (const PulseShape shape : kShapes) {
        const Perturbation p{kind, shape, omega, 0.05, tau};
        const std::int64_t k = step_divisor(omega, fork.config.run.dt);
        INFO(kind_name(kind) << " " << shape_name(shape) << " omega " << omega << " k " << k);
        Engine engine = replica_engine(fork, k);
        const double dt = fork.config.run.dt / static_cast<double>(k), sigma = fork.sigma;
        const std::int64_t first = engine.step_count(), steps = std::llround(tau / dt);
        engine.set_plate_forcing([=](std::int64_t step, double& fx, double& fz) {
          pulse_force(p, static_cast<double>(step - first) * dt, p0, sigma, area, fx, fz);
        }, p.plates == PulsePlates::Both);
        engine.run_steps(steps);
        const Particles& g = engine.particles();
        std::vector<double> heights(g.n_grains), x(g.n_grains);
        for (int i = 0; i < g.n_grains; ++i) {
          heights[i] = g.z[i] - engine.bottom_height();
          x[i] = g.x[i] + lx * g.image_x[i];
        }
        const ReplicaEnd by_hand{layer_means(heights, x), engine.plate().X, engine.plate().Z, steps, heights, x};
        const ReplicaEnd run = run_replica(fork, k, tau, &p);
        const std::string report = end_divergence(run, by_hand);
        CHECK(run.heights == heights);  // the grains' own columns, for the layer displacements
        CHECK(run.x_unwrapped == x);
        INFO(report);
        CHECK(report.empty());
      }
}

TEST_CASE("an engine whose plate forcing adds alpha = 0 pulses ends bitwise equal to one without forcing",
          "[replica]") {
  // run_replica installs no forcing at alpha = 0, so the test above cannot
  // see the forcing path; here the forcing is installed as run_replica does
  // for alpha != 0 and evaluated every step with alpha = 0: the extra force
  // is +0 and must change no bit (a -0 plate force turned into +0 would show
  // here).
  const ForkPoint& fork = stick_fork().fork;
  const double p0 = fork.config.load.p0, area = fork.config.box.lx * fork.config.box.ly;
  const std::int64_t steps = 200;
  Engine reference = replica_engine(fork, 1);
  reference.run_steps(steps);
  const DynamicState expected = reference.capture();
  for (const PulseKind kind : kKinds)
    for (const PulseShape shape : kShapes)
      for (const double alpha : {0.0, 0.05}) {
        INFO(kind_name(kind) << " " << shape_name(shape) << " alpha " << alpha);
        const Perturbation p{kind, shape, omega_of_pulses(2, 1.0), alpha, 1.0};
        Engine engine = replica_engine(fork, 1);
        const std::int64_t first = engine.step_count();
        const double dt = engine.dt(), sigma = fork.sigma;
        std::int64_t calls = 0;
        engine.set_plate_forcing([&, first, dt, sigma](std::int64_t step, double& fx, double& fz) {
          ++calls;
          pulse_force(p, static_cast<double>(step - first) * dt, p0, sigma, area, fx, fz);
        }, true);
        engine.run_steps(steps);
        CHECK(calls == steps);  // the forcing really was evaluated every step
        const std::string report = divergence(engine.capture(), expected);
        INFO(report);
        if (alpha == 0.0) CHECK(report.empty());
        else CHECK_FALSE(report.empty());  // and it does act when alpha != 0
      }
}

TEST_CASE("a fork by replay equals the master's own state at that step, bit for bit", "[replica]") {
  // Two runs of one configuration that differ only in their snapshot
  // interval: snapshots are outputs, so both are the same dynamics, and the
  // 0.25-interval run holds the master's state at steps where the
  // 1.0-interval run has none; a fork of the latter there is a replay.
  const fs::path dir = scratch_dir("replica_replay");
  const std::string coarse = (dir / "coarse.h5").string(), fine = (dir / "fine.h5").string();
  REQUIRE(run_command(RunOptions{"", replica_scene_overrides(), 2.0, coarse, 1.0, 1}) == 0);
  REQUIRE(run_command(RunOptions{"", replica_scene_overrides(), 2.0, fine, 0.25, 1}) == 0);
  const TrajectoryFile a(coarse), b(fine);
  const double dt = a.header().config.run.dt;
  REQUIRE(a.snapshot_steps() == std::vector<std::int64_t>{0, 200, 400});
  REQUIRE(b.snapshot_steps().size() == 9);
  const Series series = b.series();  // one row per step: row q is step q

  bool replayed = false;
  for (const std::int64_t step : b.snapshot_steps()) {
    INFO("step " << step);
    const DynamicState master = b.snapshot(step);
    const ForkPoint fork = fork_at_step(a, step);
    const std::string report = divergence(fork.state, master);
    INFO(report);
    CHECK(report.empty());
    CHECK(fork.step == step);
    CHECK(fork.replayed_steps == step % 200);  // from the latest snapshot <= step
    if (step % 200 == 0) CHECK(fork.replayed_steps == 0);
    else CHECK(fork.replayed_steps > 0);
    replayed = replayed || fork.replayed_steps > 0;
    CHECK(same_bits(fork.time, static_cast<double>(step) * dt));
    CHECK(same_bits(fork.anchor, series.X_a[step]));
    CHECK(same_bits(fork.sigma, series.sigma[step]));
    CHECK(fork_at_step(b, step).replayed_steps == 0);
  }
  CHECK(replayed);

  // A step on neither grid: the two files replay from different snapshots
  // (0 and 100) and must agree with each other and with the master's series.
  const ForkPoint from_a = fork_at(a, 123 * dt), from_b = fork_at_step(b, 123);
  CHECK(from_a.step == 123);
  CHECK(from_a.replayed_steps == 123);
  CHECK(from_b.replayed_steps == 23);
  const std::string report = divergence(from_a.state, from_b.state);
  INFO(report);
  CHECK(report.empty());
  CHECK(same_bits(from_a.state.X, series.X[123]));
  CHECK(same_bits(from_a.state.Z, series.Z[123]));
  CHECK(same_bits(from_a.state.VX, series.V_x[123]));
  CHECK(same_bits(from_a.anchor, series.X_a[123]));
  CHECK(same_bits(from_a.sigma, series.sigma[123]));

  // Replayed from an earlier fork (a rank's cached one) instead of from a
  // snapshot: the master's state again, in the steps between the two forks.
  const ForkPoint later = fork_after(from_a, 150);
  CHECK(later.step == 150);
  CHECK(later.replayed_steps == 27);
  const std::string later_report = divergence(later.state, b.snapshot(150));
  INFO(later_report);
  CHECK(later_report.empty());
  CHECK(same_bits(later.anchor, series.X_a[150]));
  CHECK(same_bits(later.sigma, series.sigma[150]));
  CHECK_THROWS_AS(fork_after(later, 149), std::invalid_argument);
  fs::remove_all(dir);
}

TEST_CASE("in a stick phase P+ lowers the top plate, sigma+ moves it forward and sigma- back", "[replica]") {
  const StickFork& stick = stick_fork();
  const ForkPoint& fork = stick.fork;
  const double threshold = fork.config.slips.threshold;
  INFO("fork at t = " << fork.time << " (replayed " << fork.replayed_steps << " steps), sigma(t) = " << fork.sigma
                      << ", max |V_x| before " << stick.max_master_vx << ", in the reference "
                      << stick.max_reference_vx);
  // The fork is a stick phase: the plate was and stays below the slip
  // threshold (the reference replica runs with the drive stopped).
  REQUIRE(stick.max_master_vx < threshold);
  REQUIRE(stick.max_reference_vx < threshold);
  REQUIRE(std::fabs(fork.state.VX) < threshold);
  REQUIRE(fork.sigma > 0);  // the spring is loaded: sigma+ pulls along +x

  ReferenceCache cache;
  auto response = [&](PulseKind kind, double pulses, double alpha) {
    return respond(fork, Perturbation{kind, PulseShape::Train, omega_of_pulses(pulses, stick_tau), alpha, stick_tau},
                   cache);
  };
  // Linear regime (SPEC: alpha < 0.05): halving alpha halves the response.
  // The packing is not an exact linear spring (contacts open and close,
  // friction), so the ratio is asked to be 2 within 20%; a response made of
  // noise (chaotic divergence) would show no such ratio.
  auto linear = [](double full, double half) { return full / half > 1.6 && full / half < 2.4; };

  SECTION("two whole pulses over tau (the load is back to 0 at t + tau)") {
    const Response p_plus = response(PulseKind::PressurePlus, 2, 0.05);
    const Response s_plus = response(PulseKind::ShearPlus, 2, 0.05);
    const Response s_minus = response(PulseKind::ShearMinus, 2, 0.05);
    INFO("P+ dZ " << p_plus.dZ << ", sigma+ dX " << s_plus.dX << ", sigma- dX " << s_minus.dX);
    CHECK(p_plus.dZ < 0);
    CHECK(s_plus.dX > 0);
    CHECK(s_minus.dX < 0);
    CHECK(linear(p_plus.dZ, response(PulseKind::PressurePlus, 2, 0.025).dZ));
    CHECK(linear(s_plus.dX, response(PulseKind::ShearPlus, 2, 0.025).dX));
    CHECK(linear(s_minus.dX, response(PulseKind::ShearMinus, 2, 0.025).dX));
    // normalisation: alpha P0 for P kinds, alpha sigma(t) for sigma kinds
    CHECK(p_plus.normalisation == 0.05 * fork.config.load.p0);
    CHECK(s_plus.normalisation == 0.05 * fork.sigma);
  }
  SECTION("1.5 pulses over tau (the load is at its peak at t + tau: the quasi-static response)") {
    const Response p_plus = response(PulseKind::PressurePlus, 1.5, 0.05);
    const Response p_minus = response(PulseKind::PressureMinus, 1.5, 0.05);
    const Response s_plus = response(PulseKind::ShearPlus, 1.5, 0.05);
    const Response s_minus = response(PulseKind::ShearMinus, 1.5, 0.05);
    INFO("P+ dZ " << p_plus.dZ << ", P- dZ " << p_minus.dZ << ", sigma+ dX " << s_plus.dX << ", sigma- dX "
                  << s_minus.dX);
    CHECK(p_plus.dZ < 0);
    CHECK(p_minus.dZ > 0);  // a lighter load lets the plate rise
    CHECK(s_plus.dX > 0);
    CHECK(s_minus.dX < 0);
    CHECK(linear(p_plus.dZ, response(PulseKind::PressurePlus, 1.5, 0.025).dZ));
    CHECK(linear(s_plus.dX, response(PulseKind::ShearPlus, 1.5, 0.025).dX));
  }
  // One reference serves every kind and alpha at this fork (all k = 1).
  CHECK(cache.runs() == 1);
}

TEST_CASE("step_divisor is the smallest whole k with 2 pi / omega >= 20 dt / k", "[replica]") {
  const double pi = std::numbers::pi;
  for (const double dt : {5e-3, 1e-3}) {
    INFO("dt " << dt);
    // A sweep over the SPEC's range omega in [0.2 pi, 200 pi] (and beyond
    // for the smaller dt): k passes, k - 1 fails. The library allows a
    // relative 1e-12 on the period so that a period of exactly 20 dt / k is
    // not rounded up to k + 1; the comparisons here allow the same.
    for (int n = 0; n <= 400; ++n) {
      const double omega = 0.2 * pi * std::pow(1000.0, n / 400.0);
      const double period = 2 * pi / omega;
      const std::int64_t k = step_divisor(omega, dt);
      INFO("omega " << omega << " k " << k);
      REQUIRE(k >= 1);
      CHECK(period >= 20 * dt / static_cast<double>(k) * (1 - 1e-12));
      if (k > 1) CHECK(period < 20 * dt / static_cast<double>(k - 1) * (1 - 1e-12));
    }
    // Exact boundaries: a period of exactly 20 dt / k needs k, no more; a
    // hair shorter (1e-9 relative, far above the 1e-12 slack) needs k + 1.
    for (std::int64_t k = 1; k <= 10; ++k) {
      const double omega = 2 * pi * static_cast<double>(k) / (20 * dt);
      INFO("k " << k);
      CHECK(step_divisor(omega, dt) == k);
      CHECK(step_divisor(omega * (1 + 1e-9), dt) == k + 1);
      CHECK(step_divisor(omega * (1 - 1e-9), dt) == k);
    }
  }
  // Slow pulses, periods of 20 dt and longer, run at dt itself.
  for (const double omega : {0.2 * pi, 1.4 * pi, 1.5 * pi, 1.7 * pi, 2 * pi, 10 * pi, 20 * pi})
    CHECK(step_divisor(omega, 5e-3) == 1);
  CHECK(step_divisor(20.0001 * pi, 5e-3) == 2);
  CHECK(step_divisor(200 * pi, 5e-3) == 10);  // the SPEC's fastest pulse: period 0.01 = 2 dt
}

TEST_CASE("respond reports its k and shares one reference per fork, k and tau", "[replica]") {
  const ForkPoint& fork = stick_fork().fork;
  const double dt = fork.config.run.dt, pi = std::numbers::pi;
  const double tau = 0.5;
  ReferenceCache cache;
  // k = 1: 8 pi (period 0.25 = 50 dt) and 12 pi
  const Response a = respond(fork, {PulseKind::PressurePlus, PulseShape::Train, 8 * pi, 0.05, tau}, cache);
  const Response b = respond(fork, {PulseKind::ShearMinus, PulseShape::Sine, 12 * pi, 0.02, tau}, cache);
  CHECK(a.k == 1);
  CHECK(b.k == 1);
  CHECK(cache.runs() == 1);  // the second replica reused the first one's reference
  // k = 2: 30 pi (period 1/15 < 20 dt = 0.1) needs a reference at dt / 2
  const Perturbation fast{PulseKind::PressureMinus, PulseShape::Single, 30 * pi, 0.05, tau};
  const Response c = respond(fork, fast, cache);
  CHECK(c.k == 2);
  CHECK(c.k == step_divisor(fast.omega, dt));
  CHECK(cache.runs() == 2);
  const Response d = respond(fork, {PulseKind::ShearPlus, PulseShape::Train, 35 * pi, 0.03, tau}, cache);
  CHECK(d.k == 2);
  CHECK(cache.runs() == 2);

  // The cached references are those of a fresh run, bit for bit, and
  // asking for them again runs nothing.
  for (const std::int64_t k : {1, 2}) {
    INFO("k " << k);
    const ReplicaEnd fresh = run_replica(fork, k, tau, nullptr);
    CHECK(fresh.steps == static_cast<std::int64_t>(k) * 100);  // tau / (dt / k)
    const std::string report = end_divergence(cache.get(fork, k, tau), fresh);
    INFO(report);
    CHECK(report.empty());
  }
  CHECK(cache.runs() == 2);
  // respond's difference is perturbed minus that reference, exactly, and
  // the perturbed replica ran at dt / k too.
  const ReplicaEnd perturbed = run_replica(fork, 2, tau, &fast);
  CHECK(perturbed.steps == 200);
  CHECK(same_bits(c.dX, perturbed.plate_X - cache.get(fork, 2, tau).plate_X));
  CHECK(same_bits(c.dZ, perturbed.plate_Z - cache.get(fork, 2, tau).plate_Z));
  // Another tau is another reference.
  respond(fork, {PulseKind::PressurePlus, PulseShape::Train, 8 * pi, 0.05, 0.25}, cache);
  CHECK(cache.runs() == 3);
}

TEST_CASE("slipfork fork and relax refuse bad input with exit 2 and a message naming the problem", "[replica]") {
  const std::string file = replica_trajectory().path;
  const std::string good = "fork " + file + " --at 32.5 --kind P+ ", ok = good + "--alpha 0.05 ";
  struct Case {
    std::string what, args, expected;
  };
  const std::vector<Case> cases = {
      {"a fork time after the file", "fork " + file + " --at 1000 --kind P+ --omega 6 --alpha 0.05", "outside the trajectory"},
      {"a negative fork time", "fork " + file + " --at=-1 --kind P+ --omega 6 --alpha 0.05", "outside the trajectory"},
      {"a fork time off the step grid", "fork " + file + " --at 32.5012 --kind P+ --omega 6 --alpha 0.05",
       "not a whole number of steps"},
      {"an unknown kind", "fork " + file + " --at 32.5 --kind Q+ --omega 6 --alpha 0.05", "--kind 'Q+'"},
      {"alpha < 0", good + "--omega 6 --alpha=-0.01", "--alpha must be >= 0"},
      {"omega = 0", ok + "--omega 0", "--omega must be > 0"},
      {"omega < 0", ok + "--omega=-3", "--omega must be > 0"},
      {"both --omega and --pulses", ok + "--omega 6 --pulses 3", "exactly one of --omega and --pulses"},
      {"neither --omega nor --pulses", ok, "exactly one of --omega and --pulses"},
      {"an unknown shape", ok + "--omega 6 --shape square", "--shape 'square'"},
      {"pulses <= 0", ok + "--pulses 0", "--pulses must be > 0"},
      {"tau <= 0", ok + "--omega 6 --tau 0", "--tau must be > 0"},
      {"tau off the step grid", ok + "--omega 6 --tau 0.0012", "--tau"},
      {"a missing file", "fork " + file + ".missing --at 32.5 --kind P+ --omega 6 --alpha 0.05", file + ".missing"},
      {"relax: a time after the file", "relax " + file + " --at 1000", "outside the trajectory"},
      {"relax: a time off the step grid", "relax " + file + " --at 32.5012", "not a whole number of steps"},
      {"relax: window <= 0", "relax " + file + " --at 32.5 --window 0", "--window must be > 0"},
      {"relax: window off the step grid", "relax " + file + " --at 32.5 --window 0.0012", "--window"},
      {"relax: every < 1", "relax " + file + " --at 32.5 --every 0", "--every must be >= 1"},
  };
  for (const Case& c : cases) {
    std::string err, out;
    const int code = run_slipfork(c.args, &err, &out);
    INFO(c.what << ": slipfork " << c.args << "\nstderr: " << err);
    CHECK(code == 2);
    CHECK(err.find(c.expected) != std::string::npos);
    CHECK(out.empty());  // no partial CSV
  }
}

TEST_CASE("slipfork fork prints z,dx,response ending in top and dz_top rows equal to respond()", "[replica]") {
  const ForkPoint& fork = stick_fork().fork;
  const std::string file = replica_trajectory().path;
  std::string err, out;
  const int code = run_slipfork("fork " + file + " --at " + exact(fork.time) +
                                    " --kind sigma+ --pulses 2 --alpha 0.05 --tau " + exact(stick_tau),
                                &err, &out);
  INFO(err);
  REQUIRE(code == 0);
  ReferenceCache cache;
  const Response r = respond(
      fork, {PulseKind::ShearPlus, PulseShape::Train, omega_of_pulses(2, stick_tau), 0.05, stick_tau}, cache);
  const auto lines = split(out, '\n');
  REQUIRE(lines.size() == r.layers.size() + 3);
  CHECK(lines.front() == "z,dx,response");
  for (std::size_t n = 0; n < r.layers.size(); ++n) {
    const auto cells = split(lines[n + 1], ',');
    REQUIRE(cells.size() == 3);
    CHECK(std::stoi(cells[0]) == r.layers[n].layer);
    CHECK(printed_equal(std::stod(cells[1]), r.layers[n].dx));
    CHECK(printed_equal(std::stod(cells[2]), r.layers[n].dx / r.normalisation));
  }
  const auto top = split(lines[lines.size() - 2], ','), dz = split(lines.back(), ',');
  REQUIRE(top.size() == 3);
  REQUIRE(dz.size() == 3);
  CHECK(top[0] == "top");
  CHECK(dz[0] == "dz_top");
  INFO("CLI top " << top[1] << ", respond dX " << r.dX);
  CHECK(r.dX != 0);
  CHECK(printed_equal(std::stod(top[1]), r.dX));
  CHECK(printed_equal(std::stod(top[2]), r.dX / (0.05 * fork.sigma)));
  CHECK(printed_equal(std::stod(dz[1]), r.dZ));
}

TEST_CASE("slipfork relax prints lag,C from lag 0 with C = 1, lags every * dt apart", "[replica]") {
  const ForkPoint& fork = stick_fork().fork;
  const double dt = fork.config.run.dt;
  std::string err, out;
  const int code =
      run_slipfork("relax " + replica_trajectory().path + " --at " + exact(fork.time) + " --window 0.5 --every 10",
                   &err, &out);
  INFO(err);
  REQUIRE(code == 0);
  const auto lines = split(out, '\n');
  REQUIRE(lines.size() == 12);  // header + lags 0, 10 dt, ..., 100 dt
  CHECK(lines[0] == "lag,C");
  CHECK(lines[1] == "0,1");
  const Relaxation r = relax(fork, 0.5, 10);
  REQUIRE(r.lag.size() == 11);
  for (std::size_t n = 1; n < lines.size(); ++n) {
    const auto cells = split(lines[n], ',');
    REQUIRE(cells.size() == 2);
    CHECK(printed_equal(std::stod(cells[0]), static_cast<double>(10 * (n - 1)) * dt));
    CHECK(printed_equal(std::stod(cells[1]), r.C[n - 1]));
  }
}

TEST_CASE("a fork time off the step grid is refused late in a long trajectory too", "[replica]") {
  // The tolerance is absolute in steps: a relative 1e-6 would allow half a
  // step past n = 5e5 (t = 2500 at dt = 5e-3). A file whose one snapshot
  // stands at step 2,000,000 (t = 10000; the state of step 0 relabelled, it
  // is only restored): t = 10000.001 is 0.2 steps off the grid.
  const TrajectoryFile source(replica_trajectory().path);
  DynamicState state = source.snapshot(0);
  state.step = 2000000;
  const fs::path dir = scratch_dir("replica_long");
  const std::string path = (dir / "long.h5").string();
  TrajectoryFile::create(path, source.header(), source.geometry(), Series{}, state);
  const TrajectoryFile file(path);
  CHECK_NOTHROW(fork_at(file, 10000.0));
  CHECK_THROWS_WITH(fork_at(file, 10000.001), Catch::Contains("not a whole number of steps"));
  CHECK_THROWS_WITH(fork_at(file, 10000.0025), Catch::Contains("not a whole number of steps"));
  fs::remove_all(dir);
}
