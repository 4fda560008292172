// Triggering frequency from replica responses over a frequency grid: the mean
// over forks, its grid peak refined by a parabola in ln(omega), a bootstrap
// error over forks, and peak-to-background. Synthetic curves with known peaks.
#include <catch2/catch.hpp>

#include <cmath>
#include <limits>
#include <stdexcept>
#include <tuple>
#include <vector>

#include "analysis/resonance.hpp"

using namespace slipfork;

namespace {

constexpr double missing = std::numeric_limits<double>::quiet_NaN();

// 15 points, uniform in u = ln(omega) from 1 to 14: step h = ln(14) / 14 = 0.1885.
const double h = std::log(14.0) / 14.0;
const double u_c = std::log(4.2);  // true centre; the grid peak is u_8, d = u_8 - u_c = 0.0729 above it

std::vector<double> log_grid() {
  std::vector<double> omegas;
  for (int k = 0; k < 15; ++k) omegas.push_back(std::exp(k * h));
  return omegas;
}

// responses[f][w] = curve(u_w) + eps * (deterministic noise in [-1, 1], different for every fork).
template <class Curve>
std::vector<std::vector<double>> forks_of(const Curve& curve, int n_forks, double eps) {
  std::vector<std::vector<double>> r(n_forks);
  for (int f = 0; f < n_forks; ++f)
    for (int w = 0; w < 15; ++w) r[f].push_back(curve(w * h) + eps * std::sin(12.9898 * (15 * f + w) + 1.0));
  return r;
}

// Gaussian in u of width s = 0.6 (about 3 grid steps) and height 1.
constexpr double width = 0.6;
double gaussian(double u) { return std::exp(-(u - u_c) * (u - u_c) / (2 * width * width)); }

}  // namespace

TEST_CASE("average over forks: mean and standard error over the finite values", "[resonance]") {
  const std::vector<double> omegas{1.0, 2.0, 3.0, 4.0};
  const std::vector<std::vector<double>> r{
      {1.0, missing, 4.0, missing}, {2.0, 5.0, missing, missing}, {3.0, missing, missing, missing}};
  const auto c = average_over_forks(omegas, r);
  CHECK(c.omega == omegas);
  CHECK(c.forks == std::vector<int>{3, 1, 1, 0});
  CHECK(c.mean[0] == 2.0);
  CHECK(c.sem[0] == Approx(1.0 / std::sqrt(3.0)).epsilon(1e-15));  // s = 1 over 1, 2, 3
  CHECK(c.mean[1] == 5.0);
  CHECK(std::isnan(c.sem[1]));  // one value: no spread to measure
  CHECK(c.mean[2] == 4.0);
  CHECK(std::isnan(c.mean[3]));
  CHECK(std::isnan(c.sem[3]));
}

TEST_CASE("a parabola in ln(omega) puts omega_tr at its vertex exactly", "[resonance]") {
  // The 3-point fit is exact for a parabola: only rounding (a few ulps of u ~ 1.4 through the
  // differences in the vertex formula) separates omega_tr from 4.2.
  const auto omegas = log_grid();
  const auto r = forks_of([](double u) { return 1.0 - (u - u_c) * (u - u_c); }, 8, 0.0);
  const Resonance res = estimate_resonance(omegas, r);
  CHECK(res.note.empty());
  REQUIRE(res.omega_tr.has_value());
  CHECK(*res.omega_tr == Approx(4.2).epsilon(1e-12));
  CHECK(res.peak_omega_grid == omegas[8]);
  // The mean of 8 equal values: a few ulps of rounding in the running sum.
  CHECK(res.peak_response == Approx(1.0 - (8 * h - u_c) * (8 * h - u_c)).epsilon(1e-14));
  REQUIRE(res.omega_tr_err.has_value());
  CHECK(*res.omega_tr_err == 0.0);  // identical forks: every resample is the same curve
}

TEST_CASE("a Gaussian in ln(omega) gives omega_tr = 4.2 within the derived bias and noise",
          "[resonance]") {
  // Bias: the parabola fits the Gaussian, not its logarithm (for which it would be exact).
  // Expanding y = exp(-x^2 / 2s^2) to x^4 around the centre, the vertex through samples at
  // d - h, d, d + h lies at u_c + b4 with b4 = d (h^2 - 4 d^2) / (4 s^2 - 6 d^2 - h^2): between
  // the true centre and the grid peak, 7.6e-4 here against d = 0.073. The x^6 term changes it
  // by a relative (h / s)^2 / 2 ~ 5 % (it lowers it: 7.3e-4 exactly); allow 25 %.
  const auto omegas = log_grid();
  const double d = 8 * h - u_c;
  const double b4 = d * (h * h - 4 * d * d) / (4 * width * width - 6 * d * d - h * h);
  REQUIRE(b4 < 0.02 * d);  // the bound is far tighter than the grid peak itself would be

  SECTION("noise-free: between the centre and 1.25 b4 above it") {
    const Resonance res = estimate_resonance(omegas, forks_of(gaussian, 8, 0.0));
    REQUIRE(res.omega_tr.has_value());
    const double err_u = std::log(*res.omega_tr) - u_c;
    CHECK(err_u > 0);
    CHECK(err_u < 1.25 * b4);
    CHECK(*res.omega_tr_err == 0.0);
  }
  SECTION("with noise eps on every fork: the noise bound adds on") {
    // The mean over forks moves each sample by at most eps. With N = y_9 - y_7 and
    // D = y_9 - 2 y_8 + y_7, u* = u_8 - (h / 2) N / D, |N / D| <= 1 (the vertex is within h / 2 of
    // u_8), |dN| <= 2 eps and |dD| <= 4 eps, so to first order |du*| <= (h / 2) 6 eps / |D|.
    const double eps = 1e-4;
    const double big_d = std::abs(gaussian(9 * h) - 2 * gaussian(8 * h) + gaussian(7 * h));
    const double noise_u = 3 * h * eps / big_d;  // 6.0e-4
    const Resonance res = estimate_resonance(omegas, forks_of(gaussian, 8, eps));
    REQUIRE(res.omega_tr.has_value());
    CHECK(std::abs(std::log(*res.omega_tr) - u_c) < 1.25 * b4 + noise_u);
    // Every resample's mean curve is also within eps of the Gaussian, so every resampled
    // omega_tr lies in an interval of half-width noise_u (in u) and their spread cannot exceed it.
    REQUIRE(res.omega_tr_err.has_value());
    CHECK(*res.omega_tr_err > 0);
    CHECK(*res.omega_tr_err < *res.omega_tr * (std::exp(noise_u) - 1));
  }
}

TEST_CASE("the bootstrap error shrinks with the noise and vanishes for identical forks",
          "[resonance]") {
  const auto omegas = log_grid();
  const Resonance loud = estimate_resonance(omegas, forks_of(gaussian, 8, 1e-3));
  const Resonance quiet = estimate_resonance(omegas, forks_of(gaussian, 8, 1e-4));
  const Resonance silent = estimate_resonance(omegas, forks_of(gaussian, 8, 0.0));
  REQUIRE(loud.omega_tr_err.has_value());
  REQUIRE(quiet.omega_tr_err.has_value());
  REQUIRE(silent.omega_tr_err.has_value());
  // To first order u* is linear in the noise (the second order is eps / |D| ~ 1 % of it), and the
  // same resamples are drawn for both, so the spread scales with eps: a factor 10 expected, 5 asked.
  CHECK(*quiet.omega_tr_err > 0);
  CHECK(*quiet.omega_tr_err < 0.2 * *loud.omega_tr_err);
  CHECK(*silent.omega_tr_err == 0.0);
  SECTION("the same inputs give the same bits (fixed seed)") {
    const Resonance again = estimate_resonance(omegas, forks_of(gaussian, 8, 1e-3));
    CHECK(*again.omega_tr == *loud.omega_tr);
    CHECK(*again.omega_tr_err == *loud.omega_tr_err);
  }
  SECTION("fewer than 3 forks: half the neighbours' interval instead") {
    const Resonance two = estimate_resonance(omegas, forks_of(gaussian, 2, 1e-3));
    REQUIRE(two.omega_tr_err.has_value());
    CHECK(*two.omega_tr_err == 0.5 * (omegas[9] - omegas[7]));
  }
}

TEST_CASE("a peak that cannot be placed gives a note and no omega_tr", "[resonance]") {
  const auto omegas = log_grid();
  SECTION("rising to the last grid point") {
    const Resonance res = estimate_resonance(omegas, forks_of([](double u) { return u; }, 4, 0.0));
    CHECK(res.note == "peak at the edge of the grid");
    CHECK_FALSE(res.omega_tr.has_value());
    CHECK_FALSE(res.omega_tr_err.has_value());
    CHECK(res.peak_omega_grid == omegas.back());
    CHECK(res.peak_response == 14 * h);
  }
  SECTION("falling from the first grid point") {
    const Resonance res = estimate_resonance(omegas, forks_of([](double u) { return -u; }, 4, 0.0));
    CHECK(res.note == "peak at the edge of the grid");
    CHECK_FALSE(res.omega_tr.has_value());
    CHECK(res.peak_omega_grid == 1.0);
  }
  SECTION("too few frequencies") {
    const Resonance res = estimate_resonance({1.0, 2.0}, {{0.0, 1.0}, {0.0, 1.0}});
    CHECK(res.note == "too few frequencies");
    CHECK_FALSE(res.omega_tr.has_value());
  }
  SECTION("no responses") {
    using Table = std::vector<std::vector<double>>;
    for (const Table& r : {Table{}, Table{{missing, missing, missing}}}) {
      const Resonance res = estimate_resonance({1.0, 2.0, 3.0}, r);
      CHECK(res.note == "no responses");
      CHECK_FALSE(res.omega_tr.has_value());
      CHECK(std::isnan(res.peak_omega_grid));
      CHECK(std::isnan(res.peak_to_background));
    }
  }
}

TEST_CASE("peak to background: the peak over the median |mean| away from the peak", "[resonance]") {
  const std::vector<double> omegas{1, 2, 3, 4, 5, 6, 7, 8};
  SECTION("even count: the mean of the middle two") {
    // Peak 10 at omega 4; without it and its neighbours (2, 4): |1|, |3|, |5|, |-6| -> median 4.
    const Resonance res = estimate_resonance({1, 2, 3, 4, 5, 6, 7}, {{1, 3, 2, 10, 4, 5, -6}});
    CHECK(res.peak_omega_grid == 4.0);
    CHECK(res.peak_response == 10.0);
    CHECK(res.peak_to_background == 2.5);
  }
  SECTION("odd count") {
    // |1|, |3|, |5|, |-6|, |7| -> median 5.
    const Resonance res = estimate_resonance(omegas, {{1, 3, 2, 10, 4, 5, -6, 7}});
    CHECK(res.peak_to_background == 2.0);
  }
  SECTION("no point away from the peak: NaN") {
    const Resonance res = estimate_resonance({1, 2, 3}, {{1, 3, 2}});
    CHECK(res.omega_tr.has_value());
    CHECK(std::isnan(res.peak_to_background));
  }
}

TEST_CASE("NaN responses are ignored", "[resonance]") {
  const auto omegas = log_grid();
  const auto r = forks_of(gaussian, 8, 1e-3);
  const Resonance base = estimate_resonance(omegas, r);
  REQUIRE(base.omega_tr.has_value());
  SECTION("a fork with no finite response changes nothing, bootstrap included") {
    auto more = r;
    more.push_back(std::vector<double>(15, missing));
    const Resonance res = estimate_resonance(omegas, more);
    CHECK(*res.omega_tr == *base.omega_tr);
    CHECK(*res.omega_tr_err == *base.omega_tr_err);
    CHECK(res.peak_to_background == base.peak_to_background);
  }
  SECTION("a missing entry leaves the mean of the others") {
    // Fork 1 duplicates fork 0 except for a NaN next to the peak: the mean curve is fork 0's
    // exactly ((a + a) / 2 == a), so is the estimate.
    auto pair = forks_of(gaussian, 1, 0.0);
    pair.push_back(pair[0]);
    pair[1][9] = missing;
    const Resonance one = estimate_resonance(omegas, forks_of(gaussian, 1, 0.0));
    const Resonance res = estimate_resonance(omegas, pair);
    CHECK(*res.omega_tr == *one.omega_tr);
  }
  SECTION("a frequency no fork answered is skipped: its neighbours become adjacent") {
    auto holed = r;
    for (auto& row : holed) row[9] = missing;  // the peak's upper neighbour
    std::vector<double> fewer_omegas = omegas;
    fewer_omegas.erase(fewer_omegas.begin() + 9);
    auto fewer = r;
    for (auto& row : fewer) row.erase(row.begin() + 9);
    const Resonance res = estimate_resonance(omegas, holed);
    const Resonance ref = estimate_resonance(fewer_omegas, fewer);
    REQUIRE(res.omega_tr.has_value());
    CHECK(*res.omega_tr == *ref.omega_tr);
    CHECK(*res.omega_tr_err == *ref.omega_tr_err);
    CHECK(res.peak_to_background == ref.peak_to_background);
    CHECK(*res.omega_tr != *base.omega_tr);  // the hole really moved the fit
  }
}

TEST_CASE("resonance inputs are validated", "[resonance]") {
  CHECK_THROWS_AS(estimate_resonance({1.0, 2.0}, {{1.0}}), std::invalid_argument);
  CHECK_THROWS_AS(average_over_forks({1.0, 2.0}, {{1.0, 2.0, 3.0}}), std::invalid_argument);
  CHECK_THROWS_AS(estimate_resonance({2.0, 1.0, 3.0}, {{1.0, 2.0, 0.0}}), std::invalid_argument);
  CHECK_THROWS_AS(estimate_resonance({0.0, 1.0, 3.0}, {{1.0, 2.0, 0.0}}), std::invalid_argument);
}

TEST_CASE("refinement_frequencies divides the interval omega_tr lies in, in ln omega", "[resonance]") {
  const std::vector<double> omegas{1.0, 2.0, 4.0, 16.0, 32.0};
  // the vertex is above the grid peak (4): the interval [4, 16]; mirrored, below it: [2, 4].
  // Both are wider than tol omega_tr: the geometric middle, correctly rounded.
  for (const auto& [curve, a, b] : {std::tuple{std::vector<double>{0.1, 0.5, 1.0, 0.9, 0.1}, 4.0, 16.0},
                                    std::tuple{std::vector<double>{0.1, 0.9, 1.0, 0.4, 0.1}, 2.0, 4.0}}) {
    const std::vector<std::vector<double>> responses{curve};
    const Resonance r = estimate_resonance(omegas, responses);
    REQUIRE(r.omega_tr);
    REQUIRE(*r.omega_tr >= a);
    REQUIRE(*r.omega_tr <= b);
    const double m = std::sqrt(a * b);
    CHECK(refinement_frequencies(omegas, responses, 0.01) == std::vector<double>{m});
  }
  // an interval narrower than tol omega_tr: done; wider: divided
  const std::vector<double> fine{1.0, 3.99, 4.0, 4.01, 8.0};
  const std::vector<std::vector<double>> peak{{0.1, 0.9, 1.0, 0.9, 0.1}};
  CHECK(refinement_frequencies(fine, peak, 0.01).empty());
  CHECK(refinement_frequencies(fine, peak, 0.001) == std::vector<double>{std::sqrt(3.99 * 4.0)});
  // (symmetric in omega, not in ln omega: the vertex lies just below 4, in [3.99, 4])
  // a peak at the edge of the grid is not bracketed: nothing to divide
  CHECK(refinement_frequencies(omegas, {{1.0, 0.5, 0.3, 0.2, 0.1}}, 0.01).empty());
  CHECK(refinement_frequencies(omegas, {{0.1, 0.2, 0.3, 0.5, 1.0}}, 0.01).empty());
}
