// The discrete-element engine: grains between a bottom plate (fixed, or a
// rigid body free in z under the normal load) and a rigid top plate under
// constant normal load, pulled by a drive spring.
// One step is velocity Verlet as LAMMPS fix nve/sphere.
#pragma once
#include <cstdint>
#include <functional>
#include <stdexcept>
#include <string>

#include "engine/config.hpp"
#include "engine/contact_batch.hpp"
#include "engine/contact_law.hpp"
#include "engine/neighbours.hpp"
#include "engine/state.hpp"

namespace slipfork {

struct PhaseTimes {
  double integration = 0, neighbours = 0, contacts = 0;
};

// The near pairs' margin (ContactBatch) per unit of the neighbour skin.
inline constexpr double kNearMarginPerSkin = 0.05;

class Engine {
 public:
  Engine(const Config& config, SceneGeometry geometry);

  void step();
  void run_steps(std::int64_t n) {
    for (std::int64_t k = 0; k < n; ++k) step();
  }

  // The drive spring pulls only once the driven trajectory starts (t = 0).
  void set_drive_spring(bool on) { spring_on_ = on; }
  // Viscous damping -rate m v (and -rate I omega) on every body; the
  // preparation uses it to bring the packing to rest, the dynamics do not.
  void set_viscous_damping(double rate) { viscous_damping_ = rate; }
  // Re-anchors the spring at the plate (unstretched) and resets time to 0.
  void start_drive();
  // Stops the drive: the anchor stays at `anchor` (a replica passes X_a of
  // its fork, computed on the master's time grid) whatever the time.
  void stop_drive(double anchor) {
    anchor0_ = anchor;
    vd_ = 0.0;
  }
  // An extra force on the top plate as a function of the step (a replica's
  // perturbation); none by default, and then nothing is evaluated. With
  // bottom_too, a loaded bottom plate takes the opposite of its z component,
  // so the pair of forces adds no net force to the system.
  using PlateForcing = std::function<void(std::int64_t step, double& fx, double& fz)>;
  void set_plate_forcing(PlateForcing forcing, bool bottom_too) {
    forcing_ = std::move(forcing);
    forcing_bottom_ = bottom_too && bottom_.loaded;
  }
  bool forcing_bottom_too() const { return forcing_bottom_; }
  bool has_plate_forcing() const { return static_cast<bool>(forcing_); }
  double drive_velocity() const { return vd_; }
  double viscous_damping() const { return viscous_damping_; }

  std::int64_t step_count() const { return step_; }
  double time() const { return static_cast<double>(step_) * dt_; }
  double dt() const { return dt_; }
  double anchor() const;  // X_a(t)
  // Fault width W: top plate minus bottom plate (sphere centres).
  double width() const { return plate_.Z - bottom_.Z; }
  // Z_bottom: the bottom plate's height now (constant when it is fixed).
  double bottom_height() const { return bottom_.Z; }
  double shear_stress() const { return kd_ * (anchor() - plate_.X) / (box_.lx * box_.ly); }
  double kinetic_energy() const;  // grains, translation + rotation
  // Total mechanical energy (grains, plate, contact springs, the normal
  // load's potential, the drive spring); for conservation tests.
  double total_energy() const;

  const Particles& particles() const { return p_; }
  const TopPlate& plate() const { return plate_; }
  const BottomPlate& bottom_plate() const { return bottom_; }
  const SceneGeometry& geometry() const { return geometry_; }
  const NeighbourList& neighbours() const {
    store_springs();
    return list_;
  }
  const Config& config() const { return config_; }
  // The contact law's parameters, as every step passes them (read-only).
  const ContactParams& contact_params() const { return law_; }
  Rng& rng() { return rng_; }
  // The seconds spent in each phase of step(), summed while time_phases is on
  // (off by default: four clock reads a step that only a benchmark reads).
  const PhaseTimes& times() const { return times_; }
  void time_phases(bool on) { time_phases_ = on; }
  // The near pairs (ContactBatch): how often they were taken from the list,
  // and how many there are now. set_near_margin replaces the default margin
  // (0.05 skin); an infinite one makes every listed pair near, refreshed only
  // at list builds, which is the plain selection over the whole list (tests).
  std::int64_t near_refreshes() const { return near_refreshes_; }
  std::size_t near_pairs() const { return batch_.near_n; }
  void set_near_margin(double margin);

  DynamicState capture() const;
  // Snapshots are of driven trajectories, so the drive spring is attached.
  void restore(const DynamicState& s);

  // After positions/velocities were set directly (preparation, tests):
  // rebuilds the list with fresh history and evaluates forces. Unlike LAMMPS's
  // setup pass this evaluation also advances the springs by v_t dt, which is
  // nothing when the velocities are zero, as in the preparation.
  void reset_forces();
  Particles& mutable_particles() { return p_; }
  TopPlate& mutable_plate() { return plate_; }
  BottomPlate& mutable_bottom_plate() { return bottom_; }

 private:
  void place_top_plate();
  void place_bottom_plate();  // a loaded plate's spheres at its Z, with its VZ
  double build_limit() const;
  // grains_moved: some grain further than the limit from its place at the build (the refresh)
  bool needs_rebuild(bool grains_moved) const;
  void rebuild();
  void compute_forces(bool grains_moved_from_near);
  void sum_plate_forces();
  void damp_plates();
  // grains_bounded: every grain's position, velocity and spin at most 1e300 in magnitude
  void check_guard(bool grains_bounded) const;
  void kick_plates(double hdt);
  bool near_moved(bool grains_moved) const;
  void refresh_near();
  // Brings the list's springs up to date from the near pairs, which own them
  // between refreshes (see ContactBatch); const because it changes no state
  // a caller can see, only where the springs are kept.
  void store_springs() const;

  Config config_;
  SceneGeometry geometry_;
  ContactParams law_;
  PeriodicBox box_;
  double dt_, skin_, kd_, vd_, load_force_, overlap_guard_sq_;
  Particles p_;
  TopPlate plate_;
  mutable NeighbourList list_;  // mutable for store_springs
  Rng rng_;
  std::int64_t step_ = 0;
  double anchor0_ = 0;
  BottomPlate bottom_;
  double build_Zb_ = 0, near_Zb_ = 0;  // a loaded bottom plate's Z at the build and at the near refresh
  bool forcing_bottom_ = false;
  bool spring_on_ = false;
  double viscous_damping_ = 0;
  PlateForcing forcing_;
  bool overlap_flag_ = false;
  std::vector<double> build_x_, build_y_, build_z_;
  double build_X_ = 0, build_Z_ = 0;
  PhaseTimes times_;
  bool time_phases_ = false;
  ContactBatch batch_;
  // The near pairs' refresh: body positions then; valid until the next list
  // build or restore. near_margin_ is the gap below which a listed pair is
  // near, near_limit_ the squared displacement (half the margin) that makes
  // them stale.
  double near_margin_ = 0, near_limit_ = 0;
  bool near_valid_ = false;
  mutable bool springs_stored_ = true;
  std::vector<double> near_x_, near_y_, near_z_;
  double near_X_ = 0, near_Z_ = 0;
  // false where no grain can pass the build's bound before the refresh's (refresh_near)
  bool build_test_needed_ = true;
  std::int64_t near_refreshes_ = 0;
};

// Contact time of two grains and the explicit stability limit of dt.
struct StabilityReport {
  double contact_time, dt_limit;
};
StabilityReport stability(const Config& config);

}  // namespace slipfork
