// The records that travel between layers: a selected slip, one replica's
// result, a relaxation, a failed task. Plain numbers; the results file
// (storage/results_file.hpp) stores them and the tables reduce them.
#pragma once
#include <cmath>
#include <compare>
#include <cstdint>
#include <string>
#include <vector>

namespace slipfork {

enum class PulseKind { PressurePlus, PressureMinus, ShearPlus, ShearMinus };
enum class PulseShape { Train, Single, Sine };

// One perturbed replica's parameters, from the job file to the results
// file: the keys below, the results file's columns and the MPI wire format
// all derive from it.
struct ReplicaParameters {
  PulseKind kind = PulseKind::PressurePlus;
  PulseShape shape = PulseShape::Train;
  double omega = 0;  // angular frequency
  double alpha = 0;  // amplitude relative to P0 (P kinds) or sigma(t) (sigma kinds)
  double tau = 10;   // duration of the replica
  std::int64_t k = 1;  // step divisor: the replica runs at dt / k
};

// Every key below starts with the trajectory: the index of a campaign's
// trajectory (variant x seed) in the job's order, 0 for a job of one.

// One response curve over fork times: the rows of one line of a table.
struct CurveKey {
  std::int64_t trajectory, slip;
  PulseKind kind;
  PulseShape shape;
  double alpha, omega;
  auto operator<=>(const CurveKey&) const = default;
};
inline CurveKey curve_of(std::int64_t trajectory, std::int64_t slip, const ReplicaParameters& p) {
  return {trajectory, slip, p.kind, p.shape, p.alpha, p.omega};
}

// The curves of one resonance estimate: a curve without its omega.
struct GroupKey {
  std::int64_t trajectory, slip;
  PulseKind kind;
  PulseShape shape;
  double alpha;
  auto operator<=>(const GroupKey&) const = default;
};
inline GroupKey group_of(const CurveKey& c) { return {c.trajectory, c.slip, c.kind, c.shape, c.alpha}; }

// One replica of a fork: what a resumed job finds done.
struct ReplicaKey {
  std::int64_t trajectory, slip, fork_step;
  PulseKind kind;
  PulseShape shape;
  double alpha, omega, tau;
  auto operator<=>(const ReplicaKey&) const = default;
};
inline ReplicaKey replica_key(std::int64_t trajectory, std::int64_t slip, std::int64_t fork_step, const ReplicaParameters& p) {
  return {trajectory, slip, fork_step, p.kind, p.shape, p.alpha, p.omega, p.tau};
}

// Delta x of one layer of grains z d above the bottom plate.
struct LayerDifference {
  int layer;
  double dx;
};

// One trajectory of a job: a campaign's variant x seed, or a job's only one.
struct TrajectoryRecord {
  std::string variant;    // [[variants]] name; empty without variants
  std::int64_t seed = 0;  // the scene's seed
  std::string file;       // the trajectory file
  double dt = 0;          // its time step
};

struct SlipRecord {
  std::int64_t trajectory = 0;
  std::int64_t index = 0;  // position in the trajectory's slip catalogue
  double t_start = 0, t_end = 0, size = 0;
  double window_start = NAN;  // start of the fork window (forks.from); NaN for explicit offsets
};

struct ReplicaResult {
  std::int64_t trajectory = 0, slip = 0, fork_step = 0;
  double t = 0;  // fork time
  ReplicaParameters pulse;
  double dx_top = 0, dz_top = 0, response = 0;
  double norm = NAN;                     // alpha P0 or alpha sigma(t): response = dx / norm
  std::vector<LayerDifference> layers;   // Delta x per layer z (empty in version-1 files)
  std::string computed_by;               // "slipfork VERSION on HOST" (empty when not recorded)
};

// One relaxation replica: C(t, t + s) at the lags s.
struct RelaxResult {
  std::int64_t trajectory = 0, slip = 0, fork_step = 0;
  double t = 0;  // fork time
  double window = 0;
  std::int64_t every = 0;  // steps between lags
  std::vector<double> lag, C;
  std::string computed_by;  // as ReplicaResult
};

inline CurveKey curve_of(const ReplicaResult& r) { return curve_of(r.trajectory, r.slip, r.pulse); }
inline ReplicaKey replica_key(const ReplicaResult& r) { return replica_key(r.trajectory, r.slip, r.fork_step, r.pulse); }

// The one description of a replica's parameters, in the results file's
// column order. visit(name, field) gets std::int64_t, double, PulseKind and
// PulseShape fields.
template <class Parameters, class Visit>
void for_each_parameter(Parameters& p, Visit&& visit) {
  visit("kind", p.kind);
  visit("shape", p.shape);
  visit("alpha", p.alpha);
  visit("omega", p.omega);
  visit("tau", p.tau);
  visit("k", p.k);
}

// The one description of a result row's scalar columns, in the results
// file's order: its reader and writer and the MPI wire format walk it.
template <class Row, class Visit>
void for_each_column(Row& r, Visit&& visit) {
  visit("trajectory", r.trajectory);
  visit("slip", r.slip);
  visit("fork_step", r.fork_step);
  visit("t", r.t);
  for_each_parameter(r.pulse, visit);
  visit("dx_top", r.dx_top);
  visit("dz_top", r.dz_top);
  visit("response", r.response);
}

// The scalar columns of a relaxation replica, in the same way.
template <class Row, class Visit>
void for_each_relax_column(Row& r, Visit&& visit) {
  visit("trajectory", r.trajectory);
  visit("slip", r.slip);
  visit("fork_step", r.fork_step);
  visit("t", r.t);
  visit("window", r.window);
  visit("every", r.every);
}

// How long one unit of work took on the rank that ran it: a fork task
// (slip, fork step; to_step -1) or a drive task (slip -1, from_step -1 when
// it prepared the trajectory). What a replay of the sweep reads.
struct TaskTiming {
  std::int64_t trajectory = 0, slip = -1, from_step = 0, to_step = -1;
  double seconds = 0;
};

template <class Row, class Visit>
void for_each_timing_column(Row& r, Visit&& visit) {
  visit("trajectory", r.trajectory);
  visit("slip", r.slip);
  visit("from_step", r.from_step);
  visit("to_step", r.to_step);
  visit("seconds", r.seconds);
}

struct FailedTask {
  std::int64_t trajectory = 0, slip = 0, fork_step = 0;
  std::string message;  // any text, newlines included
};

}  // namespace slipfork
