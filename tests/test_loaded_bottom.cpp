// The loaded bottom plate (plates.bottom = "loaded"): its z motion against
// an analytic case, its state through snapshots and resumes bit for bit,
// exact replicas (alpha = 0, batched against solo, pulses on both plates or
// the top only), and files written before the key existed reading as fixed.
#include <catch2/catch.hpp>

#include <cmath>
#include <numbers>

#include "engine/batched_engine.hpp"
#include "storage/snapshot.hpp"
#include "storage/trajectory_file.hpp"
#include "jobs/commands.hpp"
#include "replica_helpers.hpp"
#include "scenes.hpp"
#include "trajectory_helpers.hpp"

using namespace slipfork;
using namespace slipfork::testing;
namespace fs = std::filesystem;

namespace {

// nc x nc columns, each a bottom sphere, one grain and a top sphere stacked
// on one vertical line (lateral spacing 1.05 > 1: columns never touch), under
// P0, at static equilibrium (overlap delta = f / k_n per contact, f = P0 L^2 /
// nc^2), then both plates moved by eps towards the grains. By symmetry the
// grains feel equal and opposite forces and stay; each plate of mass nc^2
// m_s is held by nc^2 springs k_n: omega^2 = k_n / m_s, and the plates move
// in opposition (no net force on the system).
struct ColumnRun {
  std::vector<double> bottom, top;  // Z_bottom and Z_top, every step from 0
  double dt, omega, rate, eps, bottom_eq, top_eq;
};

ColumnRun run_columns(double gamma_n, double dt, int steps) {
  const int nc = 4;
  const double a = 1.05, L = nc * a, eps = 1e-4;
  Config c;
  c.box.lx = c.box.ly = L;
  c.drive.vd = 0.0;
  c.contact.gamma_n = gamma_n;
  c.contact.gamma_t = 0.0;
  c.plates.bottom = BottomPlateMode::Loaded;
  c.plates.sphere_mass = 1.0;
  c.run.dt = dt;
  validate(c);
  const double delta = c.load.p0 * L * L / (nc * nc) / c.contact.kn;
  SceneGeometry g;
  for (int j = 0; j < nc; ++j)
    for (int i = 0; i < nc; ++i) {
      g.grain_radius.push_back(0.5);
      g.grain_mass.push_back(1.0);
      g.bottom_x.push_back((i + 0.5) * a);
      g.bottom_y.push_back((j + 0.5) * a);
      g.bottom_z.push_back(0.0);
      g.top_offset_x.push_back((i + 0.5) * a);
      g.top_offset_y.push_back((j + 0.5) * a);
    }
  g.top_mass = nc * nc * c.plates.sphere_mass;
  Engine engine(c, g);
  Particles& p = engine.mutable_particles();
  for (int n = 0; n < nc * nc; ++n) {
    p.x[n] = g.bottom_x[n];
    p.y[n] = g.bottom_y[n];
    p.z[n] = 1.0 - delta;
  }
  engine.mutable_bottom_plate().Z = eps;
  engine.mutable_plate().Z = 2 * (1.0 - delta) - eps;
  engine.start_drive();
  engine.reset_forces();
  REQUIRE(engine.bottom_plate().loaded);
  REQUIRE(engine.bottom_plate().mass == nc * nc * c.plates.sphere_mass);
  ColumnRun run{{}, {}, dt, std::sqrt(c.contact.kn / c.plates.sphere_mass), 0, eps, 0.0, 2 * (1.0 - delta)};
  // a grain against the whole plate: m_eff = m M / (m + M); the damping
  // force per contact -m_eff gamma_n v on a plate of nc^2 m_s decays its
  // motion at rate m_eff gamma_n / (2 m_s)
  const double M = nc * nc * c.plates.sphere_mass, m_eff = M / (1.0 + M);
  run.rate = m_eff * gamma_n / (2 * c.plates.sphere_mass);
  for (int n = 0; n <= steps; ++n) {
    run.bottom.push_back(engine.bottom_height());
    run.top.push_back(engine.plate().Z);
    if (n < steps) engine.step();
  }
  return run;
}

}  // namespace

TEST_CASE("a loaded bottom plate on stiff columns oscillates against the top at omega^2 = k_n / m_s", "[loaded]") {
  // Velocity Verlet on a harmonic oscillator moves on the circle of its
  // discrete frequency cos(Omega dt) = 1 - (omega dt)^2 / 2, exactly: the
  // prediction has no step-size error left. What remains is rounding (the
  // grains' balance holds to ~1e-16 of the forces), so 1e-6 of the amplitude
  // over ten periods is far above it and far below a wrong mass (a plate of
  // one sphere's mass: omega 4x higher) or a fixed bottom (no bottom motion).
  const double dt = 5e-4;
  const double omega = std::sqrt(1350.0);
  const int steps = static_cast<int>(10 * 2 * std::numbers::pi / omega / dt);
  const ColumnRun run = run_columns(0.0, dt, steps);
  const double Omega = std::acos(1.0 - 0.5 * (run.omega * dt) * (run.omega * dt)) / dt;
  double worst = 0, worst_sum = 0;
  for (int n = 0; n <= steps; ++n) {
    const double predicted = run.eps * std::cos(Omega * n * dt);
    worst = std::max(worst, std::fabs(run.bottom[n] - predicted));
    worst = std::max(worst, std::fabs(run.top[n] - (run.top_eq - predicted)));
    // the plates move in opposition: Z_bottom + Z_top stays the sum at rest
    worst_sum = std::max(worst_sum, std::fabs(run.bottom[n] + run.top[n] - run.top_eq));
  }
  INFO("largest deviation " << worst << " of amplitude " << run.eps);
  CHECK(worst < 1e-6 * run.eps);
  CHECK(worst_sum < 1e-6 * run.eps);
  // and it did oscillate: the bottom went through -eps half a period in
  const int half = static_cast<int>(std::llround(std::numbers::pi / Omega / dt));
  CHECK(run.bottom[half] < -0.99 * run.eps);
}

TEST_CASE("a loaded bottom plate's damped oscillation decays at m_eff gamma_n / 2 m_s, m_eff with the plate's mass", "[loaded]") {
  // Damped: z = eps e^{-r t} (cos w t + r / w sin w t), w^2 = omega^2 - r^2.
  // Verlet evaluates the damping from half-step velocities, an O(dt) error
  // in r: at r dt ~ 2e-4 it stays below 1e-3 of the amplitude, where a plate
  // sphere's mass in m_eff (r 6% higher) would be ~1e-2 off after ~3 periods.
  const double dt = 1e-4;
  const int steps = 5000;  // t = 0.5: the amplitude decays by e^{-1.7}
  const ColumnRun run = run_columns(7.4, dt, steps);
  const double w = std::sqrt(run.omega * run.omega - run.rate * run.rate);
  double worst = 0;
  for (int n = 0; n <= steps; ++n) {
    const double t = n * dt;
    const double predicted = run.eps * std::exp(-run.rate * t) * (std::cos(w * t) + run.rate / w * std::sin(w * t));
    worst = std::max(worst, std::fabs(run.bottom[n] - predicted));
  }
  INFO("largest deviation " << worst << " of amplitude " << run.eps << ", rate " << run.rate);
  CHECK(worst < 1e-3 * run.eps);
  CHECK(std::fabs(run.bottom.back()) < 0.25 * run.eps);  // it did decay
}

namespace {

std::vector<std::string> loaded_overrides() {
  auto o = replica_scene_overrides();
  o.push_back("plates.bottom=loaded");
  return o;
}

// The small scene with a loaded bottom, driven to t = 12, snapshots every 2.5.
struct LoadedTrajectory {
  fs::path dir = scratch_dir("loaded_traj");
  std::string path = (dir / "t.h5").string();
  LoadedTrajectory() {
    if (run_command(RunOptions{"", loaded_overrides(), 12.0, path, 2.5, 1}) != 0)
      throw std::runtime_error("slipfork run of the loaded-bottom trajectory failed");
  }
  ~LoadedTrajectory() {
    std::error_code ignored;
    fs::remove_all(dir, ignored);
  }
};
const LoadedTrajectory& loaded_trajectory() {
  static const LoadedTrajectory t;
  return t;
}

}  // namespace

TEST_CASE("a loaded-bottom trajectory's series carries Z_bottom and its snapshots the plate's state", "[loaded]") {
  // (resumes: tests/test_exactness.cpp, for both bottom plates)
  const TrajectoryFile file(loaded_trajectory().path);
  CHECK(file.header().config.plates.bottom == BottomPlateMode::Loaded);
  const Series s = file.series();
  REQUIRE(s.Z_bottom.size() == s.size());
  double lowest = s.Z_bottom.front(), highest = lowest;
  for (std::size_t k = 0; k < s.size(); ++k) {
    CHECK(same_bits(s.W[k], s.Z[k] - s.Z_bottom[k]));  // W = Z_top - Z_bottom
    lowest = std::min(lowest, s.Z_bottom[k]);
    highest = std::max(highest, s.Z_bottom[k]);
  }
  CHECK(highest > lowest);  // the bottom plate moved
  // the snapshots hold its state, and the checksum covers it
  DynamicState snap = file.snapshot(file.snapshot_steps().back());
  REQUIRE(snap.bottom_plate.has_value());
  const auto sum = checksum(snap);
  snap.bottom_plate->VZ = std::nextafter(snap.bottom_plate->VZ, 1.0);
  CHECK(checksum(snap) != sum);
}

TEST_CASE("a loaded-bottom snapshot and a fixed-bottom configuration refuse each other", "[loaded]") {
  const TrajectoryFile file(loaded_trajectory().path);
  const DynamicState loaded_state = file.snapshot(file.snapshot_steps().back());
  Config fixed = file.header().config;
  fixed.plates.bottom = BottomPlateMode::Fixed;
  Engine engine(fixed, file.geometry());
  CHECK_THROWS_WITH(engine.restore(loaded_state), Catch::Contains("loaded bottom plate"));
  DynamicState no_bottom = loaded_state;
  no_bottom.bottom_plate.reset();
  Engine loaded(file.header().config, file.geometry());
  CHECK_THROWS_WITH(loaded.restore(no_bottom), Catch::Contains("fixed-bottom"));
}

TEST_CASE("stored configuration text without plates.bottom reads as fixed, a job scene takes the default", "[loaded]") {
  const std::string text = "[grains]\nn = 200\n";
  CHECK(parse_config_text(text, "stored", true).plates.bottom == BottomPlateMode::Fixed);
  CHECK(parse_config_text(text, "job").plates.bottom == Config{}.plates.bottom);
  CHECK(parse_config_text("[plates]\nbottom = \"loaded\"\n", "job").plates.bottom == BottomPlateMode::Loaded);
  CHECK(load_config("", {"plates.bottom=loaded"}).plates.bottom == BottomPlateMode::Loaded);
  CHECK_THROWS_WITH(load_config("", {"plates.bottom=free"}), Catch::Contains("plates.bottom") && Catch::Contains("\"loaded\""));
  // written back in full, so a later default cannot change what a file says
  CHECK(to_toml(load_config("", {})).find("bottom = \"loaded\"") != std::string::npos);  // the default
  CHECK(to_toml(load_config("", {"plates.bottom=fixed"})).find("bottom = \"fixed\"") != std::string::npos);
}

namespace {

Perturbation pulse(PulseKind kind, PulseShape shape, double alpha, double omega, PulsePlates plates) {
  Perturbation p;
  p.kind = kind;
  p.shape = shape;
  p.alpha = alpha;
  p.omega = omega;
  p.tau = 1.0;
  p.plates = plates;
  return p;
}

}  // namespace

TEST_CASE("loaded-bottom replicas: alpha = 0 forcing on both plates is the reference, lanes equal solo runs", "[loaded]") {
  const TrajectoryFile file(loaded_trajectory().path);
  const ForkPoint fork = fork_at(file, 8.6);  // between snapshots: a replay
  REQUIRE(fork.replayed_steps > 0);
  REQUIRE(fork.state.bottom_plate.has_value());
  const std::int64_t steps = std::llround(1.0 / fork.config.run.dt);

  // alpha = 0 pulses evaluated on both plates leave every bit as no forcing
  Engine reference = replica_engine(fork, 1);
  reference.run_steps(steps);
  for (const PulseKind kind : {PulseKind::PressurePlus, PulseKind::PressureMinus}) {
    Engine zero = replica_engine(fork, 1);
    zero.set_plate_forcing(pulse_forcing(fork, pulse(kind, PulseShape::Train, 0.0, 9.0, PulsePlates::Both), 0, zero.dt()),
                           true);
    REQUIRE(zero.forcing_bottom_too());
    zero.run_steps(steps);
    CHECK(divergence(zero.capture(), reference.capture()).empty());
  }

  // lanes: every kind and shape on both plates, P+ and P- on the top only
  std::vector<Perturbation> pulses;
  for (const PulseKind kind :
       {PulseKind::PressurePlus, PulseKind::PressureMinus, PulseKind::ShearPlus, PulseKind::ShearMinus})
    for (const PulseShape shape : {PulseShape::Train, PulseShape::Single, PulseShape::Sine})
      pulses.push_back(pulse(kind, shape, 0.05, 9.0, PulsePlates::Both));
  pulses.push_back(pulse(PulseKind::PressurePlus, PulseShape::Train, 0.05, 9.0, PulsePlates::Top));
  pulses.push_back(pulse(PulseKind::PressureMinus, PulseShape::Train, 0.05, 9.0, PulsePlates::Top));
  const Engine prototype = replica_engine(fork, 1);
  BatchedEngine batch(prototype, static_cast<int>(pulses.size()) + 1);  // lane 0: the reference
  for (std::size_t n = 0; n < pulses.size(); ++n)
    batch.set_plate_forcing(static_cast<int>(n) + 1, pulse_forcing(fork, pulses[n], batch.step_count(static_cast<int>(n) + 1), batch.dt()),
                            pulses[n].plates == PulsePlates::Both);
  batch.run_steps(steps);
  CHECK(divergence(batch.capture(0), reference.capture()).empty());
  std::vector<DynamicState> solo;
  for (std::size_t n = 0; n < pulses.size(); ++n) {
    Engine engine = replica_engine(fork, 1);
    install_pulse(engine, fork, pulses[n]);
    engine.run_steps(steps);
    solo.push_back(engine.capture());
    INFO("lane " << n + 1 << ": " << kind_name(pulses[n].kind) << " " << shape_name(pulses[n].shape) << " "
                 << plates_name(pulses[n].plates));
    CHECK(divergence(batch.capture(static_cast<int>(n) + 1), solo.back()).empty());
    CHECK(solo.back().bottom_plate->Z != reference.capture().bottom_plate->Z);  // the pulse moved the bottom plate
  }
  // P+ on both plates differs from P+ on the top only (the bottom plate was
  // pushed too); a sigma pulse has no z component, so "both" is the top only
  CHECK(solo[0].bottom_plate->Z != solo[12].bottom_plate->Z);
  Engine sigma_top = replica_engine(fork, 1);
  install_pulse(sigma_top, fork, pulse(PulseKind::ShearPlus, PulseShape::Train, 0.05, 9.0, PulsePlates::Top));
  sigma_top.run_steps(steps);
  CHECK(divergence(sigma_top.capture(), solo[6]).empty());
}
