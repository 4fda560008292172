// Advance time Delta t_a of a slip (SPEC, Replicas), linearly interpolated
// between fork times: rule stay (the default), the earliest fork time from
// which the response stays above the threshold up to t_s; rule first, the
// earliest at which it reaches the threshold. Every expected value is derived by hand
// from the curve the test builds, never by re-running the interpolation.
#include <catch2/catch.hpp>

#include <cmath>
#include <limits>
#include <stdexcept>
#include <vector>

#include "analysis/advance_time.hpp"
#include "engine/config.hpp"

using namespace slipfork;

namespace {

constexpr double rel = 1e-12;

// r(t) = a (t - t0) sampled at the given times.
std::vector<double> ramp(const std::vector<double>& t, double a, double t0) {
  std::vector<double> r;
  for (double x : t) r.push_back(a * (x - t0));
  return r;
}

std::vector<double> grid(int n, double step) {
  std::vector<double> t;
  for (int k = 0; k < n; ++k) t.push_back(k * step);
  return t;
}

}  // namespace

TEST_CASE("advance time of a linear ramp is t_s - (t0 + threshold / a)", "[advance]") {
  SECTION("uniform grid, crossing between samples") {
    const double a = 0.7, t0 = 0.3, thr = 1.1, t_s = 10.0;
    const auto t = grid(101, 0.1);  // 0 .. 10
    const auto res = advance_time(t, ramp(t, a, t0), t_s, thr);
    REQUIRE(res.dt_a.has_value());
    CHECK(res.note.empty());
    CHECK(*res.dt_a == Approx(t_s - (t0 + thr / a)).epsilon(rel));
  }
  SECTION("uniform grid, crossing exactly on a sample") {
    // a = 2, t0 = 1, threshold 4: crossing at t = 3 = sample 6 of step 0.5;
    // every value is exact in binary, so r_6 == threshold exactly.
    const double a = 2.0, t0 = 1.0, thr = 4.0, t_s = 10.0;
    const auto t = grid(21, 0.5);
    const auto r = ramp(t, a, t0);
    REQUIRE(r[6] == thr);
    const auto res = advance_time(t, r, t_s, thr);
    REQUIRE(res.dt_a.has_value());
    CHECK(*res.dt_a == Approx(7.0).epsilon(rel));
    CHECK(*res.dt_a == Approx(t_s - (t0 + thr / a)).epsilon(rel));
  }
  SECTION("non-uniform grid, t_s after the latest fork") {
    // Fork times crowd towards the slip: t_k = 10 (1 - (1 - k/40)^2).
    std::vector<double> t;
    for (int k = 0; k <= 40; ++k) {
      const double u = 1.0 - k / 40.0;
      t.push_back(10.0 * (1.0 - u * u));
    }
    const double a = 1.3, t0 = -0.4, thr = 5.2, t_s = 10.25;
    const auto res = advance_time(t, ramp(t, a, t0), t_s, thr);
    REQUIRE(res.dt_a.has_value());
    CHECK(*res.dt_a == Approx(t_s - (t0 + thr / a)).epsilon(rel));  // crossing at t = 3.6
  }
  SECTION("two samples only") {
    // Line through (0, 0) and (1, 1), threshold 0.25: crossing at t = 0.25.
    const auto res = advance_time({0.0, 1.0}, {0.0, 1.0}, 1.0, 0.25);
    REQUIRE(res.dt_a.has_value());
    CHECK(*res.dt_a == Approx(0.75).epsilon(rel));
  }
}

TEST_CASE("a window that does not bracket the crossing gives no advance time", "[advance]") {
  const auto t = grid(11, 1.0);  // 0 .. 10
  const double t_s = 10.0;
  SECTION("all above: the crossing lies before the window") {
    const auto res = advance_time(t, ramp(t, 1.0, -5.0), t_s, 2.0);  // r >= 5 > 2
    CHECK_FALSE(res.dt_a.has_value());
    CHECK(res.note == "above threshold over the whole window");
  }
  SECTION("all below") {
    const auto res = advance_time(t, ramp(t, 0.1, 0.0), t_s, 2.0);  // r <= 1 < 2
    CHECK_FALSE(res.dt_a.has_value());
    CHECK(res.note == "not above threshold at the latest fork");
  }
  SECTION("only the last sample below") {
    std::vector<double> r(t.size(), 3.0);
    r.back() = 1.0;
    const auto res = advance_time(t, r, t_s, 2.0);
    CHECK_FALSE(res.dt_a.has_value());
    CHECK(res.note == "not above threshold at the latest fork");
  }
  SECTION("the last sample equal to the threshold is not above") {
    std::vector<double> r(t.size(), 3.0);
    r.back() = 2.0;
    const auto res = advance_time(t, r, t_s, 2.0);
    CHECK_FALSE(res.dt_a.has_value());
    CHECK(res.note == "not above threshold at the latest fork");
  }
}

TEST_CASE("a curve crossing upward twice uses the last upward crossing", "[advance]") {
  SECTION("hand-made flicker") {
    // Above at t = 2, below at t = 3, above from t = 4 on. Last sample not
    // above: (3, 0.9); next (4, 1.3): t_c = 3 + (1 - 0.9) / 0.4 = 3.25.
    const std::vector<double> t{0, 1, 2, 3, 4, 5, 6};
    const std::vector<double> r{0.0, 0.5, 1.2, 0.9, 1.3, 1.5, 2.0};
    const auto res = advance_time(t, r, 6.0, 1.0);
    REQUIRE(res.dt_a.has_value());
    CHECK(*res.dt_a == Approx(2.75).epsilon(rel));
  }
  SECTION("noisy curve") {
    // base(t) = thr - 0.5 cos(pi t / 3) on [0, 6]: up through thr at t = 1.5,
    // down at t = 4.5; then base(t) = thr - 0.5 + a (t - 6), up at
    // t = 6 + 0.5 / a. Noise of amplitude 0.02 is added only where
    // |base - thr| > 0.1, so it flips no sample and leaves the two samples
    // bracketing the last crossing on the straight line.
    const double thr = 1.0, a = 0.3, step = 0.125, t_s = 12.0;
    const double pi = std::acos(-1.0);
    std::vector<double> t, r;
    for (int k = 0; k <= 96; ++k) {  // 0 .. 12
      const double x = k * step;
      const double base = x <= 6.0 ? thr - 0.5 * std::cos(pi * x / 3.0) : thr - 0.5 + a * (x - 6.0);
      const double noise = std::abs(base - thr) > 0.1 ? 0.02 * std::sin(12.9898 * k) : 0.0;
      t.push_back(x);
      r.push_back(base + noise);
    }
    // The curve really is above the threshold around t = 3 and below around 6.
    REQUIRE(r[24] > thr);
    REQUIRE(r[48] < thr);
    const auto res = advance_time(t, r, t_s, thr);
    REQUIRE(res.dt_a.has_value());
    CHECK(*res.dt_a == Approx(t_s - (6.0 + 0.5 / a)).epsilon(rel));  // crossing at 7.666...
  }
}

TEST_CASE("a curve that dips below again before t_s gives no advance from its early part",
          "[advance]") {
  const auto t = grid(11, 1.0);  // 0 .. 10, t_s = 10, threshold 1
  SECTION("dips below and stays below up to the latest fork") {
    // Up through 1 at t = 2.5, down again after t = 7.
    const std::vector<double> r{0, 0.4, 0.8, 1.2, 1.6, 2.0, 1.5, 1.1, 0.7, 0.3, 0.1};
    const auto res = advance_time(t, r, 10.0, 1.0);
    CHECK_FALSE(res.dt_a.has_value());
    CHECK(res.note == "not above threshold at the latest fork");
  }
  SECTION("dips below at one fork and recovers") {
    // Early crossing at t = 2.5 is discarded: r(8) = 0.8 is not above; the
    // line from (8, 0.8) to (9, 1.6) reaches 1 at t = 8.25, dt_a = 1.75.
    const std::vector<double> r{0, 0.4, 0.8, 1.2, 1.6, 2.0, 1.5, 1.1, 0.8, 1.6, 2.4};
    const auto res = advance_time(t, r, 10.0, 1.0);
    REQUIRE(res.dt_a.has_value());
    CHECK(*res.dt_a == Approx(1.75).epsilon(rel));
  }
}

TEST_CASE("advance time edge cases: empty, mismatched sizes, NaN", "[advance]") {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  SECTION("no fork times") {
    const auto res = advance_time({}, {}, 1.0, 0.5);
    CHECK_FALSE(res.dt_a.has_value());
    CHECK(res.note == "no fork times");
  }
  SECTION("mismatched sizes throw") {
    CHECK_THROWS_AS(advance_time({0.0, 1.0}, {1.0}, 1.0, 0.5), std::invalid_argument);
  }
  SECTION("a NaN at the latest fork is not above") {
    const auto res = advance_time({0, 1, 2}, {2.0, 2.0, nan}, 2.0, 1.0);
    CHECK_FALSE(res.dt_a.has_value());
    CHECK(res.note == "not above threshold at the latest fork");
  }
  SECTION("a NaN earlier on is not above, and an earlier finite crossing is not used") {
    // Finite crossing at t = 0.5, then a NaN at t = 2: the last sample not
    // above is the NaN, so the crossing cannot be placed.
    const auto res = advance_time({0, 1, 2, 3, 4}, {0.0, 2.0, nan, 2.0, 2.0}, 4.0, 1.0);
    CHECK_FALSE(res.dt_a.has_value());
    CHECK(res.note == "response at the crossing is not finite");
  }
  SECTION("a NaN before the last crossing does not matter") {
    // Last not above: (2, 0.5); next (3, 2): t_c = 2 + 0.5 / 1.5 = 7/3.
    const auto res = advance_time({0, 1, 2, 3, 4}, {nan, 2.0, 0.5, 2.0, 2.0}, 4.0, 1.0);
    REQUIRE(res.dt_a.has_value());
    CHECK(*res.dt_a == Approx(4.0 - 7.0 / 3.0).epsilon(rel));
  }
}

TEST_CASE("rule names round-trip and a bad --rule is an input error", "[advance]") {
  CHECK(parse_rule("first") == AdvanceRule::First);
  CHECK(parse_rule("stay") == AdvanceRule::Stay);
  CHECK(rule_name(AdvanceRule::First) == "first");
  CHECK(rule_name(AdvanceRule::Stay) == "stay");
  CHECK_THROWS_AS(parse_rule("First"), InputError);  // case matters: the CLI spells them in lower case
  CHECK_THROWS_WITH(parse_rule("last"), Catch::Contains("--rule") && Catch::Contains("first") &&
                                            Catch::Contains("stay"));
}

TEST_CASE("rule stay gives a lower bound when the crossing lies before the window", "[advance]") {
  const auto t = grid(11, 1.0);  // 0 .. 10
  const double t_s = 10.5;
  const auto res = advance_time(t, ramp(t, 1.0, -5.0), t_s, 2.0, AdvanceRule::Stay);  // r >= 5 > 2
  CHECK_FALSE(res.dt_a.has_value());
  CHECK(res.note == "above threshold over the whole window");
  REQUIRE(res.lower_bound.has_value());
  CHECK(*res.lower_bound == t_s - 0.0);  // exact: t_s - t_0 with t_0 = 0
  SECTION("no lower bound where the crossing is inside the window") {
    const auto inside = advance_time(t, ramp(t, 1.0, 0.0), t_s, 2.0, AdvanceRule::Stay);
    CHECK(inside.dt_a.has_value());
    CHECK_FALSE(inside.lower_bound.has_value());
  }
}

TEST_CASE("rule first: the earliest fork time at which the response reaches the threshold",
          "[advance]") {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  SECTION("linear ramp: t_s - (t0 + threshold / a), the same as stay") {
    const double a = 0.7, t0 = 0.3, thr = 1.1, t_s = 10.0;
    const auto t = grid(101, 0.1);
    const auto first = advance_time(t, ramp(t, a, t0), t_s, thr, AdvanceRule::First);
    REQUIRE(first.dt_a.has_value());
    CHECK(first.note.empty());
    CHECK_FALSE(first.lower_bound.has_value());
    CHECK(*first.dt_a == Approx(t_s - (t0 + thr / a)).epsilon(rel));
  }
  SECTION("a curve that rises then falls below before t_s") {
    // Up through 1 between (2, 0.8) and (3, 1.2): t_c = 2 + 0.2 / 0.4 = 2.5,
    // dt_a = 7.5; it is below again from t = 8 on, so stay finds nothing.
    const auto t = grid(11, 1.0);
    const std::vector<double> r{0, 0.4, 0.8, 1.2, 1.6, 2.0, 1.5, 1.1, 0.7, 0.3, 0.1};
    const auto first = advance_time(t, r, 10.0, 1.0, AdvanceRule::First);
    REQUIRE(first.dt_a.has_value());
    CHECK(*first.dt_a == Approx(7.5).epsilon(rel));
    const auto stay = advance_time(t, r, 10.0, 1.0, AdvanceRule::Stay);
    CHECK_FALSE(stay.dt_a.has_value());
    CHECK(stay.note == "not above threshold at the latest fork");
  }
  SECTION("a flicker: first takes the early crossing, stay the late one") {
    // Same curve as the stay flicker test: first crossing between (1, 0.5)
    // and (2, 1.2): t_c = 1 + 0.5 / 0.7 = 12/7; stay gives t_c = 3.25.
    const std::vector<double> t{0, 1, 2, 3, 4, 5, 6};
    const std::vector<double> r{0.0, 0.5, 1.2, 0.9, 1.3, 1.5, 2.0};
    const auto first = advance_time(t, r, 6.0, 1.0, AdvanceRule::First);
    REQUIRE(first.dt_a.has_value());
    CHECK(*first.dt_a == Approx(6.0 - 12.0 / 7.0).epsilon(rel));
    const auto stay = advance_time(t, r, 6.0, 1.0, AdvanceRule::Stay);
    REQUIRE(stay.dt_a.has_value());
    CHECK(*stay.dt_a == Approx(2.75).epsilon(rel));
  }
  SECTION("reached at the first fork: only a lower bound") {
    const std::vector<double> t{2.0, 3.0, 4.0};
    const auto res = advance_time(t, {1.5, 0.2, 3.0}, 4.5, 1.0, AdvanceRule::First);
    CHECK_FALSE(res.dt_a.has_value());
    CHECK(res.note == "reached at the first fork");
    REQUIRE(res.lower_bound.has_value());
    CHECK(*res.lower_bound == 2.5);  // t_s - t_0 = 4.5 - 2, exact in binary
  }
  SECTION("never reached") {
    const auto t = grid(11, 1.0);
    const auto res = advance_time(t, ramp(t, 0.1, 0.0), 10.0, 2.0, AdvanceRule::First);  // r <= 1
    CHECK_FALSE(res.dt_a.has_value());
    CHECK_FALSE(res.lower_bound.has_value());
    CHECK(res.note == "not above threshold in the window");
  }
  SECTION("equality at the threshold reaches it, and lands exactly on that fork") {
    // r_2 == threshold: t_c must be t_2 = 2 exactly (no rounding from the
    // interpolation), so dt_a = 5 - 2 = 3 exactly. Stay, which needs "above",
    // starts after the equal sample instead: (2, 1) to (3, 3): t_c = 2, too.
    const std::vector<double> t{0, 1, 2, 3};
    const auto first = advance_time(t, {0.1, 0.3, 1.0, 3.0}, 5.0, 1.0, AdvanceRule::First);
    REQUIRE(first.dt_a.has_value());
    CHECK(*first.dt_a == 3.0);
    const auto stay = advance_time(t, {0.1, 0.3, 1.0, 3.0}, 5.0, 1.0, AdvanceRule::Stay);
    REQUIRE(stay.dt_a.has_value());
    CHECK(*stay.dt_a == 3.0);  // fraction 0 from t_j = 2: exact
    SECTION("equal at the first fork is reached at the first fork") {
      const auto res = advance_time(t, {1.0, 0.3, 0.2, 0.1}, 5.0, 1.0, AdvanceRule::First);
      CHECK(res.note == "reached at the first fork");
      CHECK(res.lower_bound == 5.0);
      // Stay: equal is not above, and every later sample is below.
      CHECK(advance_time(t, {1.0, 0.3, 0.2, 0.1}, 5.0, 1.0).note == "not above threshold at the latest fork");
    }
  }
  SECTION("NaN never reaches") {
    const auto all_nan = advance_time({0, 1, 2}, {nan, nan, nan}, 2.0, 1.0, AdvanceRule::First);
    CHECK(all_nan.note == "not above threshold in the window");
    // A NaN at the first fork is skipped: (1, 0.5) to (2, 1.5) crosses at 1.5.
    const auto leading = advance_time({0, 1, 2}, {nan, 0.5, 1.5}, 2.0, 1.0, AdvanceRule::First);
    REQUIRE(leading.dt_a.has_value());
    CHECK(*leading.dt_a == Approx(0.5).epsilon(rel));
  }
  SECTION("a NaN just before the crossing cannot place it") {
    const auto res = advance_time({0, 1, 2, 3}, {0.0, nan, 2.0, 2.0}, 3.0, 1.0, AdvanceRule::First);
    CHECK_FALSE(res.dt_a.has_value());
    CHECK_FALSE(res.lower_bound.has_value());
    CHECK(res.note == "response at the crossing is not finite");
  }
  SECTION("an infinite response at the crossing cannot place it") {
    const double inf = std::numeric_limits<double>::infinity();
    const auto res = advance_time({0, 1, 2}, {0.0, inf, 2.0}, 2.0, 1.0, AdvanceRule::First);
    CHECK(res.note == "response at the crossing is not finite");
  }
  SECTION("empty input and mismatched sizes behave as in stay") {
    CHECK(advance_time({}, {}, 1.0, 0.5, AdvanceRule::First).note == "no fork times");
    CHECK_THROWS_AS(advance_time({0.0, 1.0}, {1.0}, 1.0, 0.5, AdvanceRule::First), std::invalid_argument);
  }
}
