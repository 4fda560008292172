// Times on the step grid: every time a user gives (--until, --at, --tau,
// --window) must be a whole number of steps, since time is step x dt.
#pragma once
#include <cfloat>
#include <cmath>
#include <cstdint>
#include <sstream>
#include <string>

#include "engine/config.hpp"

namespace slipfork {

// The step count of `time`; InputError naming `what` when time is not a
// whole number of steps. The tolerance is absolute in steps (1e-6 of a step,
// or the rounding of t / dt itself), so it does not widen in long runs.
inline std::int64_t whole_steps(double time, double dt, const std::string& what) {
  const double steps = time / dt;
  const auto n = std::llround(steps);
  const double tolerance = std::max(1e-6, 4 * DBL_EPSILON * std::fabs(steps));
  if (!std::isfinite(steps) || std::fabs(steps - static_cast<double>(n)) > tolerance) {
    std::ostringstream msg;
    msg.precision(17);
    msg << what << " = " << time << " is not a whole number of steps of dt = " << dt;
    throw InputError(msg.str());
  }
  return n;
}

}  // namespace slipfork
