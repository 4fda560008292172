// Forks: the exact state of a driven trajectory at any whole step, from its
// snapshot or by replaying the driven dynamics from the snapshot before it.
#pragma once
#include <cstdint>
#include <string>

#include "engine/config.hpp"
#include "engine/state.hpp"
#include "storage/trajectory_file.hpp"

namespace slipfork {

struct ForkPoint {
  Config config;  // the trajectory's
  SceneGeometry geometry;
  DynamicState state;  // at the fork, bitwise the master's
  std::int64_t step = 0;
  double time = 0;     // step x dt
  double anchor = 0;   // X_a(t): where a replica's stopped drive stays
  double sigma = 0;    // sigma(t)
  std::int64_t replayed_steps = 0;  // 0 when a snapshot stood at the step
};

// Fork at time t, which must be a whole number of steps between 0 and the
// trajectory's last snapshot; InputError naming `what` (the caller's flag or
// key) otherwise.
ForkPoint fork_at(const TrajectoryFile& file, double t, const std::string& what = "the fork time");
ForkPoint fork_at_step(const TrajectoryFile& file, std::int64_t step);
// The fork at `step` (at or after `earlier`'s) replayed from an earlier fork
// of the same trajectory: the same bits as fork_at_step, in fewer steps when
// no snapshot lies between them.
ForkPoint fork_after(const ForkPoint& earlier, std::int64_t step);

}  // namespace slipfork
