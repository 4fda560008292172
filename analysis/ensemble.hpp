// Statistics over independent trajectories (a campaign's seeds): each seed
// gives a group of values (its omega_tr, or the advance times of its slips),
// and the intervals resample seeds, not values, since the values of one
// trajectory are not independent of each other.
#pragma once
#include <cstddef>
#include <cstdint>
#include <limits>
#include <vector>

namespace slipfork {

struct OverSeeds {
  std::size_t seeds = 0;   // groups with at least one finite value
  std::size_t values = 0;  // finite values in them
  double mean = std::numeric_limits<double>::quiet_NaN();  // over every finite value
  // s / sqrt(n) over the seeds' own means (s with n - 1); NaN below 2 seeds
  double sem = std::numeric_limits<double>::quiet_NaN();
  // The 2.5% and 97.5% points of `mean` over 10000 resamples of the seeds
  // (with replacement; a fixed-seed splitmix64, so the same digits on every
  // platform; quantiles interpolated linearly between order statistics);
  // NaN below 2 seeds.
  double ci95_low = std::numeric_limits<double>::quiet_NaN();
  double ci95_high = std::numeric_limits<double>::quiet_NaN();
};

// NaN values are missing ones (a seed without an estimate); pure.
OverSeeds over_seeds(const std::vector<std::vector<double>>& per_seed);

// y = A x^b over trajectories (x, y > 0 and finite; others left out), b by
// least squares in ln x, ln y over every point; its 95% interval the 2.5% and
// 97.5% points of b over 10000 resamples of the seeds (a seed's points, one
// per variant, drawn together; fixed-seed splitmix64); NaN where fewer than
// 2 distinct x remain (a resample too: it is left out of the percentiles).
struct PowerLaw {
  std::size_t points = 0, seeds = 0;
  double exponent = std::numeric_limits<double>::quiet_NaN();
  double ci95_low = std::numeric_limits<double>::quiet_NaN();
  double ci95_high = std::numeric_limits<double>::quiet_NaN();
};
struct ScalingPoint {
  std::int64_t seed;
  double x, y;
};
PowerLaw power_law_over_seeds(const std::vector<ScalingPoint>& points);

}  // namespace slipfork
