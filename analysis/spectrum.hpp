// Power spectrum of a relaxation replica's velocity correlation C(s) (SPEC,
// Replicas: C^(t, omega), the Fourier transform of C(t, t + s) over s).
#pragma once
#include <vector>

namespace slipfork {

struct Spectrum {
  std::vector<double> omega, psd;  // omega_k = 2 pi k / (M ds), k = 0 .. M/2; psd_k as below
};

// C_j = C(s_j), s_j = j ds, j = 0 .. N-1 (C_0 = 1). Returns, for k = 0 .. M/2 (integer division),
//   psd_k = ds * | sum_j w_j C_j exp(-i omega_k s_j) |,   omega_k = 2 pi k / (M ds),
// with M = padding * N (zero padding refines the frequency grid, not the resolution, which
// stays ~ 2 pi / (N ds)). Window: half-Hann w_j = 0.5 (1 + cos(pi j / (N - 1))), 1 at lag 0 and 0 at
// the last lag (w = 1 when N == 1): C is one side of an even function, so the taper acts only at
// the truncation end. Normalisation: ds * sum approximates the one-sided integral
// int_0^T w(s) C(s) exp(-i omega s) ds, so psd_0 = ds |sum_j w_j C_j|; no 1/(2 pi), no squaring.
// Parseval on this one-sided output (even M):
//   psd_0^2 + 2 sum_{0<k<M/2} psd_k^2 + psd_{M/2}^2 = ds^2 M sum_j (w_j C_j)^2.
// Throws std::invalid_argument for ds <= 0 (or not finite), padding < 1 or an empty C.
// Pure; uses FFTW (FFTW_ESTIMATE). FFTW's planner is not thread-safe: do not call this from
// several threads at once (separate MPI processes are fine).
Spectrum correlation_spectrum(const std::vector<double>& C, double ds, int padding = 4);

// psd at omega by linear interpolation between grid points. omega outside [0, omega.back()]
// throws InputError naming --omega and the range; an empty or inconsistent spectrum
// throws std::invalid_argument.
double psd_at(const Spectrum& spectrum, double omega);

}  // namespace slipfork
