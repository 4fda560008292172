#include "replica/fork.hpp"

#include <cmath>
#include <sstream>

#include "engine/engine.hpp"
#include "engine/steps.hpp"

namespace slipfork {

namespace {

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
  ForkPoint fork;
  fork.config = config;
  fork.geometry = file.intact_geometry();
  Engine engine(config, fork.geometry);
  engine.restore(file.latest_intact_snapshot(step));
  fork.replayed_steps = step - engine.step_count();
  engine.run_steps(fork.replayed_steps);  // the driven dynamics, exactly as the master ran them
  fork.state = engine.capture();
  fork.step = step;
  fork.time = engine.time();
  fork.anchor = engine.anchor();
  fork.sigma = engine.shear_stress();
  return fork;
}

}  // namespace

ForkPoint fork_at(const TrajectoryFile& file, double t, const std::string& what) {
  return fork_named(file, whole_steps(t, file.header().config.run.dt, what), what);
}

ForkPoint fork_at_step(const TrajectoryFile& file, std::int64_t step) { return fork_named(file, step, "the fork time"); }

}  // namespace slipfork
