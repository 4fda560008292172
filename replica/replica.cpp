#include "replica/replica.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "analysis/correlation.hpp"
#include "engine/batched_engine.hpp"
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

Engine::PlateForcing pulse_forcing(const ForkPoint& fork, const Perturbation& perturbation, std::int64_t first,
                                   double dt) {
  const Perturbation p = perturbation;
  const double p0 = fork.config.load.p0, sigma = fork.sigma, area = fork.config.box.lx * fork.config.box.ly;
  return [=](std::int64_t step, double& fx, double& fz) {
    pulse_force(p, static_cast<double>(step - first) * dt, p0, sigma, area, fx, fz);
  };
}

void install_pulse(Engine& engine, const ForkPoint& fork, const Perturbation& perturbation) {
  engine.set_plate_forcing(pulse_forcing(fork, perturbation, engine.step_count(), engine.dt()),
                           perturbation.plates == PulsePlates::Both);
}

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

std::map<int, LayerMean> layer_profile(const Engine& engine) {
  std::vector<double> heights, x_unwrapped;
  grain_columns(engine, heights, x_unwrapped);
  return layer_means(heights, x_unwrapped);
}

ReplicaEnd run_replica(const ForkPoint& fork, std::int64_t k, double tau, const Perturbation* perturbation) {
  Engine engine = replica_engine(fork, k);
  const std::int64_t steps = whole_steps(tau, engine.dt(), "the replica's tau");
  if (perturbation && perturbation->alpha != 0.0) install_pulse(engine, fork, *perturbation);
  engine.run_steps(steps);
  ReplicaEnd end{{}, engine.plate().X, engine.plate().Z, steps, {}, {}};
  grain_columns(engine, end.heights, end.x_unwrapped);
  end.layers = layer_means(end.heights, end.x_unwrapped);
  return end;
}

const ReplicaEnd* ReferenceCache::find(const ForkPoint& fork, std::int64_t k, double tau) const {
  const auto it = cache_.find(std::make_tuple(fork.step, k, tau));
  return it == cache_.end() ? nullptr : &it->second;
}

void ReferenceCache::put(const ForkPoint& fork, std::int64_t k, double tau, ReplicaEnd end) {
  if (cache_.emplace(std::make_tuple(fork.step, k, tau), std::move(end)).second) ++runs_;
}

const ReplicaEnd& ReferenceCache::get(const ForkPoint& fork, std::int64_t k, double tau) {
  if (!find(fork, k, tau)) put(fork, k, tau, run_replica(fork, k, tau, nullptr));
  return *find(fork, k, tau);
}

int batch_size(std::size_t pending) {
  // Per lane, a batch of 8 costs about what one of 16 does, and pads fewer
  // lanes; from 4 lanes on a padded batch of 8 costs less than its lanes
  // alone (1.4 to 1.55 times their rate; 3 lanes: 1.1 to 1.2). Measured on
  // the AMD EPYC with bench/run_bench_replicas.sh, its batch_width lines.
  return pending >= 4 ? static_cast<int>(std::min(pending, kBatchLanes)) : 0;
}

std::vector<LaneGroup> lane_groups(const std::vector<ReplicaParameters>& replicas) {
  std::map<std::pair<std::int64_t, double>, std::size_t> lanes;  // by (k, tau): the reference, then the perturbed
  for (const ReplicaParameters& p : replicas) {
    auto it = lanes.emplace(std::make_pair(p.k, p.tau), 1).first;
    if (p.alpha != 0.0) ++it->second;
  }
  std::vector<LaneGroup> groups;
  for (const auto& [key, n] : lanes) groups.push_back({key.first, n});
  return groups;
}

double batch_steps_per_fork(const std::vector<LaneGroup>& per_fork, std::size_t forks) {
  // A replica run alone costs about a third of a batch's step (batched_vs_solo
  // is near 3 at 8 lanes); a batch's step costs the same whatever its lanes.
  constexpr double kAloneInBatchSteps = 1.0 / 3.0;
  double steps = 0;
  for (const LaneGroup& g : per_fork) {
    std::size_t pending = g.lanes * forks;
    if (adds_reference(pending)) ++pending;
    double batches = 0;
    while (const int take = batch_size(pending)) {
      pending -= static_cast<std::size_t>(take);
      ++batches;
    }
    steps += static_cast<double>(g.k) * (batches + kAloneInBatchSteps * static_cast<double>(pending));
  }
  return steps / static_cast<double>(forks);
}

std::size_t forks_to_fill(const std::vector<LaneGroup>& per_fork, std::size_t most) {
  most = std::clamp<std::size_t>(most, 1, kMostForksTogether);
  const std::size_t fewest = std::min(kFewestForksTogether, most);
  std::vector<double> cost(most + 1);
  for (std::size_t n = fewest; n <= most; ++n) cost[n] = batch_steps_per_fork(per_fork, n);
  const double least = *std::min_element(cost.begin() + static_cast<std::ptrdiff_t>(fewest), cost.end());
  std::size_t n = fewest;
  while (cost[n] > 1.01 * least) ++n;
  return n;
}

std::size_t forks_for_unit(const std::vector<LaneGroup>& per_fork, std::size_t balanced, std::size_t of_slip) {
  balanced = std::clamp<std::size_t>(balanced, 1, std::max<std::size_t>(of_slip, 1));
  const std::size_t most = std::min(of_slip, kMostForksTogether);
  if (most <= balanced || of_slip - balanced >= kFewestForksTogether) return balanced;
  // unit[n]: the batch steps of a unit of n forks; rest[m]: of m forks split into the cheapest units
  std::vector<double> unit(kMostForksTogether + 1, 0.0), rest(of_slip + 1, 0.0);
  for (std::size_t n = 1; n <= kMostForksTogether; ++n) unit[n] = static_cast<double>(n) * batch_steps_per_fork(per_fork, n);
  for (std::size_t m = 1; m <= of_slip; ++m) {
    rest[m] = INFINITY;
    for (std::size_t n = 1; n <= std::min(m, kMostForksTogether); ++n) rest[m] = std::min(rest[m], unit[n] + rest[m - n]);
  }
  std::size_t best = balanced;
  for (std::size_t n = balanced + 1; n <= most; ++n)
    if (unit[n] + rest[of_slip - n] < unit[best] + rest[of_slip - best]) best = n;
  return best;
}

bool may_share_batches(const ForkPoint& a, const ForkPoint& b) {
  const DynamicState &p = a.state, &q = b.state;
  const double lx = a.config.box.lx, ly = a.config.box.ly, bound = a.config.neighbour.skin;
  auto within = [bound](double dx, double dy, double dz) { return dx * dx + dy * dy + dz * dz <= bound * bound; };
  if (p.build_x.size() != q.build_x.size() || p.bottom_plate.has_value() != q.bottom_plate.has_value()) return false;
  for (std::size_t i = 0; i < p.build_x.size(); ++i)
    if (!within(minimum_image(p.build_x[i] - q.build_x[i], lx, 0.5 * lx),
                minimum_image(p.build_y[i] - q.build_y[i], ly, 0.5 * ly), p.build_z[i] - q.build_z[i]))
      return false;
  if (!within(p.build_X - q.build_X, 0.0, p.build_Z - q.build_Z)) return false;
  return !p.bottom_plate || within(0.0, 0.0, p.bottom_plate->build_Z - q.bottom_plate->build_Z);
}

namespace {

void check_perturbation(const Perturbation& p) {
  if (!(p.omega > 0)) throw InputError("a replica's omega must be > 0");
  if (!(p.alpha >= 0)) throw InputError("a replica's alpha must be >= 0");
}

Response response_of(const ForkPoint& fork, const Perturbation& p, std::int64_t k, const ReplicaEnd& perturbed,
                     const ReplicaEnd& reference) {
  Response r;
  r.k = k;
  r.layers = layer_displacements(perturbed.heights, perturbed.x_unwrapped, reference.x_unwrapped);
  r.dX = perturbed.plate_X - reference.plate_X;
  r.dZ = perturbed.plate_Z - reference.plate_Z;
  r.normalisation = p.alpha * (is_pressure(p.kind) ? fork.config.load.p0 : fork.sigma);
  return r;
}

// One lane of a batch: a replica of `fork`, perturbed by *pulse (none: the reference).
struct Lane {
  std::size_t fork;  // its index in the forks of respond_all
  const Perturbation* pulse;
};

// One batch of replicas of step divisor k over tau. Their ends, in lane order.
std::vector<ReplicaEnd> run_batch(const std::vector<ForkReplicas>& forks, std::int64_t k, double tau,
                                  const std::vector<Lane>& lanes) {
  std::map<std::size_t, Engine> prototype_of;  // one per fork in the batch
  std::vector<const Engine*> prototypes;
  for (const Lane& lane : lanes) {
    auto it = prototype_of.find(lane.fork);
    if (it == prototype_of.end()) it = prototype_of.emplace(lane.fork, replica_engine(*forks[lane.fork].fork, k)).first;
    prototypes.push_back(&it->second);
  }
  const std::int64_t steps = whole_steps(tau, prototypes[0]->dt(), "the replica's tau");
  BatchedEngine batch(prototypes);
  for (std::size_t l = 0; l < lanes.size(); ++l) {
    const int lane = static_cast<int>(l);
    if (const Perturbation* pulse = lanes[l].pulse)
      batch.set_plate_forcing(lane, pulse_forcing(*forks[lanes[l].fork].fork, *pulse, batch.step_count(lane), batch.dt()),
                              pulse->plates == PulsePlates::Both);
  }
  batch.run_steps(steps);
  std::vector<ReplicaEnd> ends(lanes.size());
  for (std::size_t l = 0; l < lanes.size(); ++l) {
    ReplicaEnd& end = ends[l];
    end.plate_X = batch.plate_X(static_cast<int>(l));
    end.plate_Z = batch.plate_Z(static_cast<int>(l));
    end.steps = steps;
    batch.grain_columns(static_cast<int>(l), end.heights, end.x_unwrapped);
    end.layers = layer_means(end.heights, end.x_unwrapped);
  }
  return ends;
}

std::vector<std::vector<Response>> respond_batched(const std::vector<ForkReplicas>& forks, ReferenceCache& cache) {
  // which forks' replicas may share batches: each fork's family is the
  // first fork it may share them with
  std::vector<std::size_t> family(forks.size());
  for (std::size_t f = 0; f < forks.size(); ++f) {
    family[f] = f;
    for (std::size_t g = 0; g < f; ++g)
      if (family[g] == g && may_share_batches(*forks[g].fork, *forks[f].fork)) {
        family[f] = g;
        break;
      }
  }
  // every replica by (fork, index), its k
  std::vector<std::vector<std::int64_t>> k(forks.size());
  std::vector<std::vector<ReplicaEnd>> perturbed(forks.size());
  std::vector<std::vector<char>> done(forks.size());
  for (std::size_t f = 0; f < forks.size(); ++f) {
    const auto& ps = forks[f].perturbations;
    for (const auto& p : ps) k[f].push_back(step_divisor(p.omega, forks[f].fork->config.run.dt));
    perturbed[f].resize(ps.size());
    done[f].assign(ps.size(), 0);
  }
  // Groups in order of first appearance: one (k, tau) each, over every fork
  // of a family; a group's lanes fork by fork, each fork's reference first
  // when it is not cached, so a batch spans as few forks as it can.
  for (std::size_t f0 = 0; f0 < forks.size(); ++f0)
    for (std::size_t first = 0; first < forks[f0].perturbations.size(); ++first) {
      if (done[f0][first]) continue;
      const std::int64_t kk = k[f0][first];
      const double tau = forks[f0].perturbations[first].tau;
      std::vector<Lane> lanes;
      for (std::size_t f = f0; f < forks.size(); ++f) {
        if (family[f] != family[f0]) continue;
        const auto& ps = forks[f].perturbations;
        bool any = false;
        for (std::size_t n = f == f0 ? first : 0; n < ps.size(); ++n)
          if (!done[f][n] && k[f][n] == kk && ps[n].tau == tau) {
            if (!any && !cache.find(*forks[f].fork, kk, tau)) lanes.push_back({f, nullptr});
            any = true;
            done[f][n] = 1;
            if (ps[n].alpha != 0.0) lanes.push_back({f, &ps[n]});
          }
      }
      // their last fork's reference run again (the same bits) where it makes a batch of four
      if (adds_reference(lanes.size()) && lanes.back().pulse) lanes.push_back({lanes.back().fork, nullptr});
      // where a perturbed lane's end goes
      auto end_of = [&](const Lane& lane) -> ReplicaEnd& {
        return perturbed[lane.fork][static_cast<std::size_t>(lane.pulse - forks[lane.fork].perturbations.data())];
      };
      std::size_t next = 0;
      while (const int take = batch_size(lanes.size() - next)) {
        const std::vector<Lane> batch(lanes.begin() + static_cast<std::ptrdiff_t>(next),
                                      lanes.begin() + static_cast<std::ptrdiff_t>(next) + take);
        next += static_cast<std::size_t>(take);
        std::vector<ReplicaEnd> ends = run_batch(forks, kk, tau, batch);
        for (std::size_t l = 0; l < batch.size(); ++l) {
          if (batch[l].pulse) end_of(batch[l]) = std::move(ends[l]);
          else cache.put(*forks[batch[l].fork].fork, kk, tau, std::move(ends[l]));
        }
      }
      for (; next < lanes.size(); ++next)  // alone
        if (const Perturbation* pulse = lanes[next].pulse)
          end_of(lanes[next]) = run_replica(*forks[lanes[next].fork].fork, kk, tau, pulse);
      // every fork's reference, alone when no batch took it
      for (std::size_t f = f0; f < forks.size(); ++f) {
        if (family[f] != family[f0]) continue;
        for (std::size_t n = 0; n < forks[f].perturbations.size(); ++n)
          if (k[f][n] == kk && forks[f].perturbations[n].tau == tau) {
            cache.get(*forks[f].fork, kk, tau);
            break;
          }
      }
    }
  std::vector<std::vector<Response>> out(forks.size());
  for (std::size_t f = 0; f < forks.size(); ++f) {
    const ForkPoint& fork = *forks[f].fork;
    const auto& ps = forks[f].perturbations;
    for (std::size_t n = 0; n < ps.size(); ++n) {
      const ReplicaEnd& reference = *cache.find(fork, k[f][n], ps[n].tau);
      out[f].push_back(response_of(fork, ps[n], k[f][n], ps[n].alpha != 0.0 ? perturbed[f][n] : reference, reference));
    }
  }
  return out;
}

}  // namespace

Response respond(const ForkPoint& fork, const Perturbation& p, ReferenceCache& cache) {
  check_perturbation(p);
  const std::int64_t k = step_divisor(p.omega, fork.config.run.dt);
  const ReplicaEnd perturbed = run_replica(fork, k, p.tau, &p);
  return response_of(fork, p, k, perturbed, cache.get(fork, k, p.tau));
}

std::vector<std::vector<Response>> respond_all(const std::vector<ForkReplicas>& forks, ReferenceCache& cache,
                                               ReplicaMode mode) {
  for (const auto& fork : forks)
    for (const auto& p : fork.perturbations) check_perturbation(p);
  if (mode == ReplicaMode::Batched) {
    try {
      return respond_batched(forks, cache);
    } catch (const SimulationError&) {
      // a lane's guard fired: rerun alone, so the error is the solo engine's
    }
  }
  std::vector<std::vector<Response>> out(forks.size());
  for (std::size_t f = 0; f < forks.size(); ++f)
    for (const auto& p : forks[f].perturbations) out[f].push_back(respond(*forks[f].fork, p, cache));
  return out;
}

std::vector<Response> respond_all(const ForkPoint& fork, const std::vector<Perturbation>& ps, ReferenceCache& cache,
                                  ReplicaMode mode) {
  return respond_all(std::vector<ForkReplicas>{{&fork, ps}}, cache, mode).front();
}

Relaxation relax(const ForkPoint& fork, double window, std::int64_t every) {
  if (every < 1) throw InputError("a relaxation's sampling interval must be >= 1 step");
  Engine engine = replica_engine(fork, 1);
  const std::int64_t steps = whole_steps(window, engine.dt(), "the relaxation window");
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
