// Velocity Verlet is second order: on an undamped crystal (tests/verlet_lattice.hpp)
// the largest energy error over a fixed time, max |E(t) - E(0)|, falls as dt^2.
// Four steps h = 5e-3 / 2^k over the same 5 time units; the fitted log-log
// slope must be 2 +- 0.2 (a first-order scheme would give 1). The error is
// the modified-energy term S ~ (omega h)^2 E_th / 4, 1e-5 .. 1e-3 of E_th
// here, far above the rounding of E (~1e-13 for E ~ 70), so the fit is not
// limited by rounding.
#include <catch2/catch.hpp>

#include <vector>

#include "verlet_lattice.hpp"

namespace {

double fitted_slope(double mu, std::vector<double>& errors) {
  std::vector<double> hs;
  for (double h = 5e-3; h > 5e-3 / 15; h /= 2) {
    hs.push_back(h);
    errors.push_back(slipfork::verlet::lattice_energy_error(h, 5.0, mu).max_energy_error);
  }
  return slipfork::verlet::log_log_slope(hs, errors);
}

}  // namespace

TEST_CASE("velocity Verlet: the energy error of an undamped crystal falls as dt^2", "[physics][verlet]") {
  for (const double mu : {0.0, 1e6}) {
    std::vector<double> errors;
    const double slope = fitted_slope(mu, errors);
    INFO("mu " << mu << ": max |E - E0| at h = 5e-3 / 2^k: " << errors[0] << " " << errors[1] << " " << errors[2]
               << " " << errors[3] << "; slope " << slope);
    CHECK(slope == Approx(2.0).margin(0.2));
    // each halving divides the error by about 4
    for (std::size_t k = 1; k < errors.size(); ++k) CHECK(errors[k - 1] / errors[k] == Approx(4.0).epsilon(0.15));
  }
}
