#include "replica/replica.hpp"

#include <cmath>
#include <sstream>

#include "analysis/correlation.hpp"
#include "engine/steps.hpp"

namespace slipfork {
Engine replica_engine(const ForkPoint& fork, std::int64_t k) {
  Config config = fork.config;
  config.run.dt = fork.config.run.dt / static_cast<double>(k);
  Engine engine(config, fork.geometry);
  DynamicState state = fork.state;
  state.step *= k;
  engine.restore(state);
  engine.stop_drive(fork.anchor);
  return engine;
}

void install_pulse(Engine& engine, const ForkPoint& fork, const Perturbation& perturbation) {
  const Perturbation p = perturbation;
  const std::int64_t first = engine.step_count();
  const double dt = engine.dt();
  const double p0 = fork.config.load.p0, sigma = fork.sigma, area = fork.config.box.lx * fork.config.box.ly;
  engine.set_plate_forcing([=](std::int64_t step, double& fx, double& fz) {
    pulse_force(p, static_cast<double>(step - first) * dt, p0, sigma, area, fx, fz);
  });
}

namespace {

// Heights above the bottom plate and x unwrapped across the periodic boundary, per grain.
void grain_columns(const Engine& engine, std::vector<double>& heights, std::vector<double>& x_unwrapped) {
  const Particles& g = engine.particles();
  const double lx = engine.config().box.lx;
  heights.resize(g.n_grains);
  x_unwrapped.resize(g.n_grains);
  for (int i = 0; i < g.n_grains; ++i) {
    heights[i] = g.z[i] - engine.bottom_height();
    x_unwrapped[i] = g.x[i] + lx * g.image_x[i];
  }
}

}  // namespace

std::map<int, LayerMean> layer_profile(const Engine& engine) {
  std::vector<double> heights, x_unwrapped;
  grain_columns(engine, heights, x_unwrapped);
  return layer_means(heights, x_unwrapped);
}

ReplicaEnd run_replica(const ForkPoint& fork, std::int64_t k, double tau, const Perturbation* perturbation) {
  Engine engine = replica_engine(fork, k);
  const std::int64_t steps = whole_steps(tau, engine.dt(), "--tau");
  if (perturbation && perturbation->alpha != 0.0) install_pulse(engine, fork, *perturbation);
  engine.run_steps(steps);
  ReplicaEnd end{{}, engine.plate().X, engine.plate().Z, steps, {}, {}};
  grain_columns(engine, end.heights, end.x_unwrapped);
  end.layers = layer_means(end.heights, end.x_unwrapped);
  return end;
}

const ReplicaEnd& ReferenceCache::get(const ForkPoint& fork, std::int64_t k, double tau) {
  const auto key = std::make_tuple(fork.step, k, tau);
  auto it = cache_.find(key);
  if (it == cache_.end()) {
    it = cache_.emplace(key, run_replica(fork, k, tau, nullptr)).first;
    ++runs_;
  }
  return it->second;
}

Response respond(const ForkPoint& fork, const Perturbation& p, ReferenceCache& cache) {
  if (!(p.omega > 0)) throw InputError("--omega must be > 0");
  if (!(p.alpha >= 0)) throw InputError("--alpha must be >= 0");
  Response r;
  r.k = step_divisor(p.omega, fork.config.run.dt);
  const ReplicaEnd perturbed = run_replica(fork, r.k, p.tau, &p);
  const ReplicaEnd& reference = cache.get(fork, r.k, p.tau);
  r.layers = layer_displacements(perturbed.heights, perturbed.x_unwrapped, reference.x_unwrapped);
  r.dX = perturbed.plate_X - reference.plate_X;
  r.dZ = perturbed.plate_Z - reference.plate_Z;
  r.normalisation = p.alpha * (is_pressure(p.kind) ? fork.config.load.p0 : fork.sigma);
  return r;
}

Relaxation relax(const ForkPoint& fork, double window, std::int64_t every) {
  if (every < 1) throw InputError("--every must be >= 1 step");
  Engine engine = replica_engine(fork, 1);
  const std::int64_t steps = whole_steps(window, engine.dt(), "--window");
  const Particles& g = engine.particles();
  VelocityCorrelation correlation;
  correlation.set_origin(g.vx.data(), g.vy.data(), g.vz.data(), g.n_grains);
  correlation.add(0.0, g.vx.data(), g.vy.data(), g.vz.data());
  for (std::int64_t m = every; m <= steps; m += every) {
    engine.run_steps(every);
    correlation.add(static_cast<double>(m) * engine.dt(), g.vx.data(), g.vy.data(), g.vz.data());
  }
  return {correlation.lags(), correlation.values()};
}

}  // namespace slipfork
