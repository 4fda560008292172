// Triggering frequency omega_tr from replica responses over a frequency grid (SPEC, "What the
// paper reports": Delta t_a(omega) and Pi(omega) peak at omega_tr).
#pragma once
#include <limits>
#include <optional>
#include <string>
#include <vector>

namespace slipfork {

// Inputs of both functions: omegas ascending and positive (the frequency grid), responses[f][w]
// the response of fork f at omegas[w], NaN where missing. Every row must have omegas.size()
// entries; otherwise, or for a grid that is not strictly ascending and positive, they throw
// std::invalid_argument.

struct ResonanceCurve {
  std::vector<double> omega, mean, sem;  // mean NaN where no fork has a value, sem NaN below 2 forks
  std::vector<int> forks;                // forks with a finite value at each omega
};

// Mean over the forks with a finite value at each omega, and its standard error
// s / sqrt(n) (s the sample standard deviation, n - 1 in its denominator).
ResonanceCurve average_over_forks(const std::vector<double>& omegas, const std::vector<std::vector<double>>& responses);

struct Resonance {
  std::optional<double> omega_tr, omega_tr_err;  // empty when the peak cannot be placed (see note)
  // NaN when there are no responses.
  double peak_omega_grid = std::numeric_limits<double>::quiet_NaN();     // grid omega of the mean's maximum
  double peak_response = std::numeric_limits<double>::quiet_NaN();       // the mean curve there
  double peak_to_background = std::numeric_limits<double>::quiet_NaN();  // peak_response / background
  std::string note;  // why omega_tr is empty, empty otherwise
};

// The mean curve is taken over the grid points where it is finite (an omega that no fork
// answered is skipped, so its neighbours become each other's). Its grid maximum p (the first
// one on ties) gives peak_omega_grid and peak_response. omega_tr = exp(u*), u* the vertex of
// the parabola in u = ln(omega) through p and its two neighbours, clamped to the neighbours'
// interval. background = median of |mean| over the points other than p and its neighbours
// (the mean of the middle two for an even count; NaN if there are none).
// omega_tr_err: with 3 or more forks (forks with at least one finite response), the sample standard
// deviation (n - 1) over 400 bootstrap resamples of those forks (with replacement, a fixed-seed
// splitmix64, so the draws are the same on every platform) of the estimate redone on each
// resample; a resample whose peak has no estimate (edge, too few points) counts with its grid
// peak. With fewer than 3 forks, half the width of the neighbours' interval instead.
// Notes (omega_tr and its error empty): "no responses" (no finite value; the doubles are NaN),
// "too few frequencies" (fewer than 3 finite grid points), "peak at the edge of the grid".
// Pure and deterministic.
Resonance estimate_resonance(const std::vector<double>& omegas, const std::vector<std::vector<double>>& responses);

// One step of pulses.refine's bisection in ln omega: the frequencies to add next at every fork,
// none when done. From estimate_resonance's omega_tr (of the mean curve over the forks) and the
// two neighbouring frequencies a <= omega_tr <= b (of those with a mean): none when the peak has
// no estimate (edge of the grid, too few frequencies, no responses) or b - a is already
// narrower than tol omega_tr; otherwise the geometric middle m = sqrt(a b), so a step halves
// the interval at one replica per fork (a sweep's unit of three forks runs a step's three
// replicas as one batch). m is correctly rounded on every platform; none when it is not
// strictly inside (a bracket a few ulps wide). Pure: a sweep that adds them, stores their responses and asks again closes in on
// omega_tr, and asks for the same frequencies from any stored prefix.
std::vector<double> refinement_frequencies(const std::vector<double>& omegas,
                                           const std::vector<std::vector<double>>& responses, double tol);

}  // namespace slipfork
