// Replicas: copies of the fork state evolved for tau with the drive stopped,
// perturbed or not, and what is measured on them.
#pragma once
#include <cstdint>
#include <map>
#include <string>
#include <tuple>
#include <vector>

#include "analysis/layers.hpp"
#include "engine/engine.hpp"
#include "replica/fork.hpp"
#include "replica/perturbation.hpp"

namespace slipfork {

// The fork state in an engine running at dt / k with the drive stopped at
// X_a(t). Time stays step x dt: the step count is scaled by k.
Engine replica_engine(const ForkPoint& fork, std::int64_t k);

// The perturbation's plate forcing for a replica whose pulse starts at
// `first_step` of time step dt.
Engine::PlateForcing pulse_forcing(const ForkPoint& fork, const Perturbation& perturbation, std::int64_t first_step,
                                   double dt);
// Installs the perturbation's forcing on a replica engine, from its current step.
void install_pulse(Engine& engine, const ForkPoint& fork, const Perturbation& perturbation);
// Heights above the bottom plate and x unwrapped across the periodic boundary, per grain.
void grain_columns(const Engine& engine, std::vector<double>& heights, std::vector<double>& x_unwrapped);
// The layer profile of an engine's grains: heights above the bottom plate,
// x unwrapped across the periodic boundary.
std::map<int, LayerMean> layer_profile(const Engine& engine);

// What the response of a perturbed or reference replica needs at t + tau,
// and nothing more: layer profiles, the top plate, and each grain's height
// and unwrapped x (the layer response follows the same grains in both).
struct ReplicaEnd {
  std::map<int, LayerMean> layers;
  double plate_X = 0, plate_Z = 0;
  std::int64_t steps = 0;
  std::vector<double> heights, x_unwrapped;
};
// Perturbed when `perturbation` is given with alpha != 0; otherwise the
// reference (an alpha = 0 replica evaluates no forcing at all, so it is the
// reference bit for bit).
ReplicaEnd run_replica(const ForkPoint& fork, std::int64_t k, double tau, const Perturbation* perturbation);

// The reference replica of each (fork step, k, tau), run once and shared by
// every perturbed replica of that fork. One cache serves one trajectory: the
// key does not name the trajectory.
class ReferenceCache {
 public:
  const ReplicaEnd& get(const ForkPoint& fork, std::int64_t k, double tau);
  const ReplicaEnd* find(const ForkPoint& fork, std::int64_t k, double tau) const;
  void put(const ForkPoint& fork, std::int64_t k, double tau, ReplicaEnd end);
  std::size_t runs() const { return runs_; }  // references actually computed
  std::size_t size() const { return cache_.size(); }

 private:
  std::map<std::tuple<std::int64_t, std::int64_t, double>, ReplicaEnd> cache_;
  std::size_t runs_ = 0;
};

struct Response {
  std::vector<LayerDifference> layers;  // Delta x per layer z (layer_displacements)
  double dX = 0, dZ = 0;                // top plate
  double normalisation = 0;             // alpha P0 (P kinds) or alpha sigma(t) (sigma kinds)
  std::int64_t k = 1;                   // step divisor used
};
Response respond(const ForkPoint& fork, const Perturbation& perturbation, ReferenceCache& cache);

// How the replicas of one fork are run: each alone (Engine), or those that
// share a step divisor k as lanes of one BatchedEngine. Both give the same
// bits; solo stays for comparison.
enum class ReplicaMode { Batched, Solo };
// The response to each perturbation, in order, as respond() gives it one by
// one. Batched: the reference (unless cached) and the perturbed replicas of
// one k run as lanes of batches of batch_size(), the rest alone; when a
// lane's guard fires, every replica is rerun alone, so errors are the solo
// engine's.
std::vector<Response> respond_all(const ForkPoint& fork, const std::vector<Perturbation>& perturbations,
                                  ReferenceCache& cache, ReplicaMode mode = ReplicaMode::Batched);
// The replicas of several forks of one trajectory, the responses of each
// fork's in its order: as respond_all of each fork, and the same bits, but
// a batch's lanes may come from several forks, so that groups of one k
// smaller than a batch fill its lanes together.
struct ForkReplicas {
  const ForkPoint* fork;
  std::vector<Perturbation> perturbations;
};
std::vector<std::vector<Response>> respond_all(const std::vector<ForkReplicas>& forks, ReferenceCache& cache,
                                               ReplicaMode mode = ReplicaMode::Batched);
// Whether respond_all may run replicas of forks a and b in one batch: their
// lists' build positions lie within one skin of each other, so the batch's
// shared list (BatchedEngine::build_union widens the skin by their spread)
// reaches at most twice a lane's own skin. Forks between the same two list
// builds of the trajectory share their build positions exactly, and
// consecutive builds lie a little over half a skin apart (a grain's move past
// half the skin starts the next); forks of two slips lie far apart, and a
// batch of both would step up to twice as slowly.
bool may_share_batches(const ForkPoint& a, const ForkPoint& b);
// How many of `pending` replicas of one k the next batch takes:
// kBatchLanes at most, none (run them alone) below 4.
inline constexpr std::size_t kBatchLanes = 8;
int batch_size(std::size_t pending);
// Whether respond_all runs a group's last fork's reference once more beside
// its `lanes`: three lanes left over make a batch of four with it, cheaper
// than the three alone.
inline bool adds_reference(std::size_t lanes) { return lanes % kBatchLanes == 3; }

// One group of a fork's replicas as respond_all batches them: their step
// divisor, and their lanes at the fork (the perturbed ones and the reference).
struct LaneGroup {
  std::int64_t k;
  std::size_t lanes;
};
// The replica groups of one fork's perturbations (those of one k and tau).
std::vector<LaneGroup> lane_groups(const std::vector<ReplicaParameters>& replicas);
// How many forks of one trajectory, with the groups `per_fork` each, a
// sweep's worker runs together (respond_all over them, one unit of fork
// tasks): from kFewestForksTogether to `most` (at most kMostForksTogether),
// the fewest whose batch steps per fork come within 1% of the least (their
// batches' lanes filled best). Groups of 5 replicas per fork fill 40 of 40
// lanes over eight forks, 15 of 16 over three.
inline constexpr std::size_t kFewestForksTogether = 3, kMostForksTogether = 8;
std::size_t forks_to_fill(const std::vector<LaneGroup>& per_fork, std::size_t most = kMostForksTogether);
// The batch steps per fork of `forks` forks run together (respond_all's
// batches, a replica run alone counted as a third of one, times k), the cost
// forks_to_fill minimises.
double batch_steps_per_fork(const std::vector<LaneGroup>& per_fork, std::size_t forks);
// How many of a slip's `of_slip` fork tasks (the groups `per_fork` each) the
// next unit takes, given the count `balanced` that the rank's share of the
// queue and forks_to_fill allow. Where fewer than kFewestForksTogether would
// be left, it takes up to all of them (at most kMostForksTogether) if that
// lowers the batch steps of the slip's tasks in all, the rest split as
// cheaply as it can be: a slip's last forks, run one or two to a unit, fill
// their lanes worst.
std::size_t forks_for_unit(const std::vector<LaneGroup>& per_fork, std::size_t balanced, std::size_t of_slip);

// A relaxation replica: alpha = 0, drive stopped; C(t, t + s) every `every`
// steps over `window`. No layer profiles.
struct Relaxation {
  std::vector<double> lag, C;
};
Relaxation relax(const ForkPoint& fork, double window, std::int64_t every);

}  // namespace slipfork
