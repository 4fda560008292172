// Spectrum of a relaxation replica's correlation C(s) (SPEC, Replicas):
// psd_k = ds |sum_j w_j C_j exp(-i omega_k s_j)| with a half-Hann window,
// checked on synthetic correlations whose transforms are known by hand.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>
#include <vector>

#include "analysis/spectrum.hpp"
#include "engine/config.hpp"

using namespace slipfork;

namespace {

constexpr double pi = std::numbers::pi;

double half_hann(int j, int n) { return n == 1 ? 1.0 : 0.5 * (1.0 + std::cos(pi * j / (n - 1))); }

// C(s_j) = sum_m a_m exp(-g s_j) cos(w_m s_j).
std::vector<double> cosines(int n, double ds, const std::vector<double>& a, const std::vector<double>& w,
                            double g = 0) {
  std::vector<double> c(n, 0.0);
  for (int j = 0; j < n; ++j)
    for (std::size_t m = 0; m < a.size(); ++m) c[j] += a[m] * std::exp(-g * j * ds) * std::cos(w[m] * j * ds);
  return c;
}

std::size_t argmax(const std::vector<double>& v) {
  return static_cast<std::size_t>(std::max_element(v.begin(), v.end()) - v.begin());
}

}  // namespace

TEST_CASE("spectrum grid: M/2 + 1 frequencies 2 pi k / (M ds)", "[spectrum]") {
  const double ds = 0.05;
  SECTION("even M") {
    const auto s = correlation_spectrum(std::vector<double>(100, 1.0), ds, 4);  // M = 400
    REQUIRE(s.omega.size() == 201);
    REQUIRE(s.psd.size() == 201);
    CHECK(s.omega[0] == 0.0);
    CHECK(s.omega[1] == Approx(2 * pi / (400 * ds)).epsilon(1e-14));
    CHECK(s.omega.back() == Approx(pi / ds).epsilon(1e-14));  // Nyquist
  }
  SECTION("odd M") {
    const auto s = correlation_spectrum(std::vector<double>(101, 1.0), ds, 3);  // M = 303
    REQUIRE(s.omega.size() == 152);
    CHECK(s.omega.back() == Approx(151 * 2 * pi / (303 * ds)).epsilon(1e-14));
  }
}

TEST_CASE("a damped cosine peaks at its frequency", "[spectrum]") {
  // One-sided transform of exp(-g s) cos(w0 s): (1/2) [1/(g + i(omega - w0)) + 1/(g + i(omega + w0))].
  // The second (mirror) term moves the maximum of the modulus by about g^2 / (2 w0) = 0.004; the
  // window is, on the even extension of C, a symmetric full Hann, so it widens the peak without
  // moving it; the grid point nearest the maximum is within half a step. So |peak - w0| stays
  // below one grid step 2 pi / (M ds) = 0.0785.
  const double w0 = 4.7, g = 0.2, ds = 0.05;
  const int n = 400, padding = 4;
  const auto s = correlation_spectrum(cosines(n, ds, {1.0}, {w0}, g), ds, padding);
  const double step = 2 * pi / (padding * n * ds);
  const std::size_t k = argmax(s.psd);
  CHECK(std::abs(s.omega[k] - w0) < step);
  // A real peak, not a flat spectrum: far from w0 the Lorentzian is down by g / |omega - w0|.
  CHECK(psd_at(s, 1.0) < 0.1 * s.psd[k]);
  CHECK(psd_at(s, 10.0) < 0.1 * s.psd[k]);
}

TEST_CASE("a constant correlation gives psd_0 = ds sum w_j = ds N / 2", "[spectrum]") {
  // sum_j cos(pi j / (N - 1)) = 0 (terms j and N-1-j cancel), so sum_j w_j = N / 2 exactly;
  // the sum of N rounded terms leaves a relative error of order N * 1e-16.
  const double ds = 0.05;
  for (int n : {2, 3, 400, 401}) {
    const auto s = correlation_spectrum(std::vector<double>(n, 1.0), ds, 4);
    CHECK(s.psd[0] == Approx(ds * n / 2.0).epsilon(1e-12));
  }
  SECTION("one lag: w = 1, a delta whose transform is flat") {
    const auto s = correlation_spectrum({1.0}, ds, 6);
    REQUIRE(s.psd.size() == 4);
    for (double p : s.psd) CHECK(p == Approx(ds).epsilon(1e-15));
  }
}

TEST_CASE("Parseval holds on the one-sided output", "[spectrum]") {
  // sum over all M bins |X_k|^2 = M sum_j x_j^2 for x_j = w_j C_j; for real x, |X_k| = |X_{M-k}|, so
  // the one-sided sum counts each bin but 0 (and M/2 for even M) twice. Only rounding separates the
  // two sides: a few ulps per term over ~1000 terms, far below 1e-10.
  const double ds = 0.05;
  auto check = [&](int n, int padding) {
    const auto c = cosines(n, ds, {0.6, 0.4}, {2.3, 7.1}, 0.15);
    const auto s = correlation_spectrum(c, ds, padding);
    const std::size_t m = static_cast<std::size_t>(n) * padding;
    double lhs = 0;
    for (std::size_t k = 0; k < s.psd.size(); ++k) {
      const bool single = k == 0 || (m % 2 == 0 && k == m / 2);
      lhs += (single ? 1.0 : 2.0) * s.psd[k] * s.psd[k];
    }
    double energy = 0;
    for (int j = 0; j < n; ++j) energy += std::pow(half_hann(j, n) * c[j], 2);
    CHECK(lhs == Approx(ds * ds * static_cast<double>(m) * energy).epsilon(1e-10));
  };
  SECTION("even M") { check(400, 4); }
  SECTION("odd M") { check(101, 3); }
  SECTION("no padding") { check(64, 1); }
}

TEST_CASE("two cosines give two peaks with the ratio of their amplitudes", "[spectrum]") {
  // C = a1 cos(w1 s) + a2 cos(w2 s), both frequencies on grid points. With W(Omega) = sum_j w_j
  // exp(-i Omega s_j) and S = W(0) = N / 2, the transform at w1 is
  //   (a1 / 2) [S + W(2 w1)] + (a2 / 2) [W(w1 - w2) + W(w1 + w2)],
  // and likewise at w2. The window falls monotonically from 1 to 0, so summation by parts bounds
  // |W(Omega)| <= 1 / |sin(Omega ds / 2)|. Hence psd(w_m) = ds (a_m / 2) S (1 + e_m) with |e_m| below
  // the bound computed here, and the ratio of heights within [(1 - e1) / (1 + e2), (1 + e1) / (1 - e2)]
  // of a1 / a2.
  const double ds = 0.05, a1 = 0.6, a2 = 0.4;
  const int n = 2000, padding = 4;
  const double step = 2 * pi / (padding * n * ds);
  const int k1 = 200, k2 = 500;  // w1 = pi, w2 = 2.5 pi
  const double w1 = k1 * step, w2 = k2 * step;
  const auto s = correlation_spectrum(cosines(n, ds, {a1, a2}, {w1, w2}), ds, padding);

  auto leak = [&](double omega) { return 1.0 / std::abs(std::sin(omega * ds / 2)); };
  const double big_s = n / 2.0;
  const double e1 = (leak(2 * w1) + a2 / a1 * (leak(w1 - w2) + leak(w1 + w2))) / big_s;
  const double e2 = (leak(2 * w2) + a1 / a2 * (leak(w1 - w2) + leak(w1 + w2))) / big_s;
  REQUIRE(e1 < 0.02);  // the bound is tight enough to mean something (1.5 % and 2.1 % here)
  REQUIRE(e2 < 0.03);

  CHECK(s.psd[k1] == Approx(ds * a1 / 2 * big_s).epsilon(e1));
  CHECK(s.psd[k2] == Approx(ds * a2 / 2 * big_s).epsilon(e2));
  const double ratio = s.psd[k1] / s.psd[k2];
  CHECK(ratio >= a1 / a2 * (1 - e1) / (1 + e2));
  CHECK(ratio <= a1 / a2 * (1 + e1) / (1 - e2));

  // The two highest local maxima are those two peaks (to within one grid step).
  std::vector<std::size_t> maxima;
  for (std::size_t k = 1; k + 1 < s.psd.size(); ++k)
    if (s.psd[k] > s.psd[k - 1] && s.psd[k] >= s.psd[k + 1]) maxima.push_back(k);
  REQUIRE(maxima.size() >= 2);
  std::partial_sort(maxima.begin(), maxima.begin() + 2, maxima.end(),
                    [&](std::size_t x, std::size_t y) { return s.psd[x] > s.psd[y]; });
  CHECK(std::abs(static_cast<int>(maxima[0]) - k1) <= 1);
  CHECK(std::abs(static_cast<int>(maxima[1]) - k2) <= 1);
}

TEST_CASE("psd_at interpolates linearly and refuses frequencies off the grid", "[spectrum]") {
  const Spectrum s{{0.0, 1.0, 2.0}, {1.0, 3.0, 2.0}};
  CHECK(psd_at(s, 0.0) == 1.0);
  CHECK(psd_at(s, 0.25) == Approx(1.5).epsilon(1e-15));
  CHECK(psd_at(s, 1.0) == 3.0);
  CHECK(psd_at(s, 1.5) == Approx(2.5).epsilon(1e-15));
  CHECK(psd_at(s, 2.0) == 2.0);
  CHECK_THROWS_AS(psd_at(s, -0.1), InputError);
  CHECK_THROWS_AS(psd_at(s, std::numeric_limits<double>::quiet_NaN()), InputError);
  CHECK_THROWS_WITH(psd_at(s, 2.5), Catch::Contains("omega = 2.5") && Catch::Contains("[0, 2]"));
  CHECK_THROWS_AS(psd_at(Spectrum{}, 0.0), std::invalid_argument);
  SECTION("on a computed spectrum it returns the grid values at grid points") {
    const auto c = correlation_spectrum(cosines(50, 0.1, {1.0}, {3.0}, 0.3), 0.1, 4);
    for (std::size_t k = 0; k < c.omega.size(); k += 7) CHECK(psd_at(c, c.omega[k]) == c.psd[k]);
  }
}

TEST_CASE("correlation_spectrum validates its inputs", "[spectrum]") {
  CHECK_THROWS_AS(correlation_spectrum({}, 0.1), std::invalid_argument);
  CHECK_THROWS_AS(correlation_spectrum({1.0, 0.5}, 0.0), std::invalid_argument);
  CHECK_THROWS_AS(correlation_spectrum({1.0, 0.5}, -0.1), std::invalid_argument);
  CHECK_THROWS_AS(correlation_spectrum({1.0, 0.5}, 0.1, 0), std::invalid_argument);
}
