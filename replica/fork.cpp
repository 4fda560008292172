#include "replica/fork.hpp"

#include <cmath>
#include <sstream>
#include <stdexcept>

#include "engine/engine.hpp"
#include "engine/steps.hpp"

namespace slipfork {

namespace {

// The driven dynamics from `from` on to `step`, exactly as the master ran them
// (a restored state continues as the uninterrupted run).
ForkPoint replayed(const Config& config, const SceneGeometry& geometry, const DynamicState& from, std::int64_t step) {
  ForkPoint fork;
  fork.config = config;
  fork.geometry = geometry;
  Engine engine(config, geometry);
  engine.restore(from);
  fork.replayed_steps = step - engine.step_count();
  engine.run_steps(fork.replayed_steps);
  fork.state = engine.capture();
  fork.step = step;
  fork.time = engine.time();
  fork.anchor = engine.anchor();
  fork.sigma = engine.shear_stress();
  return fork;
}

ForkPoint fork_named(const TrajectoryFile& file, std::int64_t step, const std::string& what) {
  const Config& config = file.header().config;
  const auto steps = file.snapshot_steps();
  if (steps.empty() || step < steps.front() || step > steps.back()) {
    std::ostringstream msg;
    msg << what << " " << static_cast<double>(step) * config.run.dt << " is outside the trajectory (t = "
        << (steps.empty() ? 0.0 : static_cast<double>(steps.front()) * config.run.dt) << " .. "
        << (steps.empty() ? 0.0 : static_cast<double>(steps.back()) * config.run.dt) << ")";
    throw InputError(msg.str());
  }
  return replayed(config, file.intact_geometry(), file.latest_intact_snapshot(step), step);
}

}  // namespace

ForkPoint fork_at(const TrajectoryFile& file, double t, const std::string& what) {
  return fork_named(file, whole_steps(t, file.header().config.run.dt, what), what);
}

ForkPoint fork_at_step(const TrajectoryFile& file, std::int64_t step) { return fork_named(file, step, "the fork time"); }

ForkPoint fork_after(const ForkPoint& earlier, std::int64_t step) {
  if (step < earlier.step) throw std::invalid_argument("fork_after: a step before the earlier fork");
  return replayed(earlier.config, earlier.geometry, earlier.state, step);
}

}  // namespace slipfork
