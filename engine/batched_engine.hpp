// A batch of replicas of one fork that share a time step, advanced together
// as lanes of one engine. Arrays hold the lane index innermost, so one pair
// reads its lanes contiguously and the contact law runs as vertical SIMD
// over lanes, with no gathers across them. A particle's fields lie side by
// side (one block of lines per particle), and so do a near pair's springs
// and constants: a row streams two blocks, a partner is one block, which
// costs less than one array per field (docs/benchmarks.md). One neighbour
// list serves every lane; positions, plate, forcing and contact history are
// per lane.
//
// The lanes may start from different states of one scene (the forks of one
// trajectory at several times, each with its own step and stopped anchor):
// the shared list is then the union of theirs from the first step on.
//
// Each lane equals the same replica run alone (Engine) bit for bit:
//  - every lane keeps the solo engine's own rebuild schedule (its own build
//    positions and skin test), because a rebuild wraps coordinates into the
//    box and so changes the bits of what follows;
//  - the shared list is rebuilt whenever any lane rebuilds, as a superset of
//    every lane's solo list (skin widened by twice the largest distance
//    between the lanes' build positions);
//  - rows sorted by partner make each particle's force sum run over its
//    touching pairs in the solo order, whatever else the list holds;
//  - a pair that does not touch in a lane adds nothing there: its terms are
//    selected away, never added as +0.0 (which would turn a -0.0 into +0.0).
#pragma once
#include <array>
#include <cstdint>
#include <vector>

#include "engine/cache_line.hpp"
#include "engine/engine.hpp"
#include "engine/neighbours.hpp"

namespace slipfork {

// A near pair's block in the batched engine: its springs' x, y and z lines
// of lanes, then one line of what the force kernel needs of the pair that
// the lanes share, each the portable kernel's or the law's own expression of
// r_i, r_j, the masses and the law's parameters (so the same bits):
enum NearPairConstant {
  kRadsum,       // r_i + r_j
  kReachSq,      // radsum^2: touching below it
  kGuardSq,      // guard_sq radsum^2
  kMeff,         // 1 / (1/m_i + 1/m_j)
  kMeffGn,       // m_eff gamma_n
  kDampT,        // m_eff gamma_t
  kSpringRatio,  // m_eff gamma_t / k_t
  kPairConstantLine = 8
};
// doubles per near pair block at a lane width
constexpr std::size_t pair_block(int width) { return 3 * static_cast<std::size_t>(width) + kPairConstantLine; }

// The batched engine's near pairs' margin per unit of the skin: a near pair
// costs every lane's work, while a refresh costs per listed pair as in the
// solo engine, so its fastest margin is narrower than kNearMarginPerSkin
// (docs/benchmarks.md, "Batched against solo replicas").
inline constexpr double kBatchedNearMarginPerSkin = 0.035;

// Lanes innermost: element i * width + l of a per-particle or per-pair array
// (the blocks below hold several such lines per particle or pair).
using LaneArray = std::vector<double, CacheLineAllocator<double>>;

// The fields of a particle's block in the batched engine's lane arrays,
// each one line of lanes: positions and velocities first (what a partner
// reads), then forces and torques, then the build positions (grains only).
enum LaneField { kX, kY, kZ, kVx, kVy, kVz, kWx, kWy, kWz, kFx, kFy, kFz, kTx, kTy, kTz, kBuildX, kBuildY, kBuildZ,
                 kLaneFields };
// doubles per particle block at a lane width
constexpr std::size_t particle_block(int width) { return kLaneFields * static_cast<std::size_t>(width); }

class BatchedEngine {
 public:
  // Lanes are padded to a width of 8 or 16 (the kernels are compiled for
  // these two, so that every lane loop vectorises whole) with lanes that copy
  // the prototype and are never forced; their results are never read.
  static constexpr int kMaxLanes = 16;
  static int width_for(int lanes) { return lanes <= 8 ? 8 : 16; }

  // `lanes` copies of `prototype`, a replica engine (drive stopped, no
  // viscous damping, no forcing of its own), from its current state.
  BatchedEngine(const Engine& prototype, int lanes);
  // Lane l a copy of *prototypes[l]: replica engines of one scene (the same
  // configuration and particles), each from its own state.
  explicit BatchedEngine(const std::vector<const Engine*>& prototypes);
  // The field pointers point into body_: moving keeps them, a copy would not.
  BatchedEngine(BatchedEngine&&) = default;
  BatchedEngine& operator=(BatchedEngine&&) = default;
  BatchedEngine(const BatchedEngine&) = delete;
  BatchedEngine& operator=(const BatchedEngine&) = delete;

  int lanes() const { return lanes_; }
  // The extra plate force of one lane (a perturbation); lanes without one
  // evaluate none, like an Engine without forcing. bottom_too as
  // Engine::set_plate_forcing's.
  void set_plate_forcing(int lane, Engine::PlateForcing forcing, bool bottom_too);

  // Advances every lane by one step; SimulationError when any lane's guard
  // fires (the caller reruns the lanes alone to learn which and why).
  void step() { advance(false); }
  // n steps; all but the last also do the next step's first half kick and
  // drift of the grains in the force kernel's pass (the same operations), so
  // the state is a whole step's only between calls. After a SimulationError
  // the batch is only good for its message.
  void run_steps(std::int64_t n) {
    for (std::int64_t k = 0; k < n; ++k) advance(k + 1 < n);
  }

  std::int64_t step_count(int lane) const { return start_step_[lane] + step_; }
  double dt() const { return dt_; }
  double plate_X(int lane) const { return X_[lane]; }
  double plate_Z(int lane) const { return Z_[lane]; }
  double bottom_Z(int lane) const { return bottom_loaded_ ? Zb_[lane] : bottom_height_; }
  // Heights above the bottom plate and x unwrapped, per grain, as the solo
  // engine's particles give them.
  void grain_columns(int lane, std::vector<double>& heights, std::vector<double>& x_unwrapped) const;
  // The lane's state as Engine::capture would give it.
  DynamicState capture(int lane) const;
  std::int64_t list_builds() const { return builds_; }
  std::size_t listed_pairs() const { return partner_.size(); }
  std::int64_t near_refreshes() const { return near_refreshes_; }
  std::size_t near_pairs() const { return static_cast<std::size_t>(near_row_start_.back()); }

 private:
  void mark_rebuilds();  // sets rebuilding_ per lane
  void rebuild_lane(int lane);
  void rebuild_shared_list();
  // builder_'s list over every lane's build positions (each lane's solo list
  // is a subset of it)
  void build_union();
  // Copies the springs of another list (sorted by partner in each row, as
  // this one) to the slots of the same pairs here: every lane's
  // (all_lanes, from a list of width_ lanes) or one lane's (from a solo list).
  void carry_springs(const std::vector<std::int32_t>& from_row_start, const std::vector<std::int32_t>& from_partner,
                     const double* sx, const double* sy, const double* sz, bool all_lanes, int lane);
  void refresh_near();
  void store_near_springs();
  void place_top_plates();
  void place_bottom_plates();  // a loaded bottom plate's spheres, per lane
  // One step; `another`: one follows in this call, so the grains' next first
  // half kick and drift may be done ahead (grains_drifted_ says it was).
  void advance(bool another);
  // Whether it did the grains' second half kick too (and then the next
  // step's first with its drift, when drift_next).
  bool compute_forces(bool drift_next);
  void check_guard();
  // Element (particle, lane) of a field of body_, and of a per-particle
  // array of width_ lanes.
  std::size_t at(int particle, int lane) const { return static_cast<std::size_t>(particle) * stride_ + lane; }
  std::size_t lane_at(int particle, int lane) const { return static_cast<std::size_t>(particle) * width_ + lane; }

  int lanes_, width_;  // requested, and padded to 8 or 16
  std::size_t stride_;       // particle_block(width_)
  std::size_t pair_stride_;  // pair_block(width_)
  int ng_, nb_, nt_, n_;
  PeriodicBox box_;
  ContactParams law_;
  double dt_, skin_, kd_, load_force_, overlap_guard_sq_, bottom_height_, plate_mass_;
  std::int64_t step_ = 0;  // steps taken since the lanes' start
  // per lane: its step at the start, its stopped drive's anchor, and what
  // capture() takes from its prototype unchanged
  std::vector<std::int64_t> start_step_;
  std::vector<double> anchor_, anchor0_;
  std::vector<std::array<std::uint64_t, 4>> rng_;

  // per particle, shared by the lanes
  std::vector<double> radius_, inv_mass_, inv_inertia_, contact_inv_mass_, offset_x_, offset_y_;
  // per particle and lane: the blocks, and each field's first line in them
  // (element at(i, l)); the build positions are the grains' only
  LaneArray body_;
  double *x_, *y_, *z_, *vx_, *vy_, *vz_, *wx_, *wy_, *wz_, *fx_, *fy_, *fz_, *tx_, *ty_, *tz_;
  double *build_x_, *build_y_, *build_z_;
  std::vector<std::int32_t> image_x_, image_y_;  // element lane_at(i, l)
  // per lane
  std::vector<double> X_, Z_, VX_, VZ_, FX_, FZ_, build_X_, build_Z_;
  std::vector<Engine::PlateForcing> forcing_;
  std::vector<char> forcing_bottom_;  // per lane: the forcing's opposite z on a loaded bottom plate
  // a loaded bottom plate (bottom_height_ is the fixed one's Z): its spheres'
  // offsets, its mass, and per lane its Z, VZ, FZ and Z at the lane's build
  bool bottom_loaded_ = false;
  double bottom_mass_ = 0;
  std::vector<double> bottom_offset_z_, Zb_, VZb_, FZb_, build_Zb_;
  std::vector<char> rebuilding_;
  std::vector<double> overlap_flag_;  // per lane, 1 when the guard's overlap was crossed
  std::vector<double> worst_;      // per lane: the grains' largest squared displacement since the build
  std::vector<double> guard_sum_;  // per lane: the finiteness sum of the second kick
  bool grains_drifted_ = false;

  // the shared list and its per-lane springs (slot k, lane l at k * width + l)
  std::vector<std::int32_t> row_start_, partner_, old_row_start_, old_partner_;
  LaneArray shear_x_, shear_y_, shear_z_, old_sx_, old_sy_, old_sz_;
  NeighbourList builder_;     // builds the union from reference positions
  Particles reference_;       // lane 0's build positions, for the builder
  std::vector<double> scratch_;  // the force kernel's per-lane values of one pair
  std::int64_t builds_ = 0;

  // The near pairs, as the solo engine's (ContactBatch): the listed pairs
  // closer than r_i + r_j + margin in some lane at their refresh, row by row
  // in list order, with their lanes' springs, which are theirs while they are
  // current (every other listed pair is open in every lane, its springs
  // zero). They are refreshed when the distance a body may have travelled
  // since, bounded per lane by the sum over steps of the largest speed times
  // dt, exceeds half the margin, and after every list build.
  std::vector<std::int32_t> near_row_start_, near_partner_, near_slot_;
  std::vector<std::uint8_t> near_flag_;  // per listed pair: near in some lane (refresh_near's scratch)
  // their blocks (NearPairConstant), pair e's from e * pair_stride_
  LaneArray near_blocks_;
  LaneArray row_scratch_;             // the AVX-512 force kernel's per-row scratch
  std::vector<std::uint8_t> row_touch_;
  std::vector<double> fastest_, travel_;  // per lane: squared speed of the last kick; the bound
  double near_margin_ = 0;
  std::int64_t near_refreshes_ = 0;
};

}  // namespace slipfork
