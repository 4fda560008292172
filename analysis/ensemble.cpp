#include "analysis/ensemble.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <map>

#include "analysis/splitmix.hpp"

namespace slipfork {
namespace {

constexpr int kResamples = 10000;
constexpr std::uint64_t kSeed = 0x656e73656d626c65ULL;  // "ensemble"

struct Sum {
  double total = 0;
  std::size_t count = 0;
};

double quantile(const std::vector<double>& sorted, double q) {
  const double at = q * static_cast<double>(sorted.size() - 1);
  const auto below = static_cast<std::size_t>(std::floor(at));
  const std::size_t above = std::min(below + 1, sorted.size() - 1);
  return sorted[below] + (at - static_cast<double>(below)) * (sorted[above] - sorted[below]);
}

}  // namespace

OverSeeds over_seeds(const std::vector<std::vector<double>>& per_seed) {
  std::vector<Sum> groups;
  for (const auto& values : per_seed) {
    Sum s;
    for (const double v : values)
      if (std::isfinite(v)) {
        s.total += v;
        ++s.count;
      }
    if (s.count > 0) groups.push_back(s);
  }
  OverSeeds out;
  out.seeds = groups.size();
  Sum all;
  for (const auto& g : groups) {
    all.total += g.total;
    all.count += g.count;
  }
  out.values = all.count;
  if (groups.empty()) return out;
  out.mean = all.total / static_cast<double>(all.count);
  if (groups.size() < 2) return out;
  const double n = static_cast<double>(groups.size());
  double mean_of_means = 0;
  for (const auto& g : groups) mean_of_means += g.total / static_cast<double>(g.count) / n;
  double m2 = 0;
  for (const auto& g : groups) m2 += std::pow(g.total / static_cast<double>(g.count) - mean_of_means, 2);
  out.sem = std::sqrt(m2 / (n - 1) / n);
  SplitMix64 rng(kSeed);
  std::vector<double> means(kResamples);
  for (auto& m : means) {
    Sum drawn;
    for (std::size_t k = 0; k < groups.size(); ++k) {
      const Sum& g = groups[rng.below(groups.size())];
      drawn.total += g.total;
      drawn.count += g.count;
    }
    m = drawn.total / static_cast<double>(drawn.count);
  }
  std::sort(means.begin(), means.end());
  out.ci95_low = quantile(means, 0.025);
  out.ci95_high = quantile(means, 0.975);
  return out;
}

namespace {

// Least-squares slope of ln y on ln x; NaN without two distinct x.
double log_slope(const std::vector<const ScalingPoint*>& points) {
  double sx = 0, sy = 0;
  for (const auto* p : points) {
    sx += std::log(p->x);
    sy += std::log(p->y);
  }
  const double n = static_cast<double>(points.size());
  const double mx = sx / n, my = sy / n;
  double sxx = 0, sxy = 0;
  for (const auto* p : points) {
    const double dx = std::log(p->x) - mx;
    sxx += dx * dx;
    sxy += dx * (std::log(p->y) - my);
  }
  return points.size() >= 2 && sxx > 0 ? sxy / sxx : std::numeric_limits<double>::quiet_NaN();
}

}  // namespace

PowerLaw power_law_over_seeds(const std::vector<ScalingPoint>& points) {
  std::map<std::int64_t, std::vector<const ScalingPoint*>> by_seed;
  for (const auto& p : points)
    if (std::isfinite(p.x) && std::isfinite(p.y) && p.x > 0 && p.y > 0) by_seed[p.seed].push_back(&p);
  PowerLaw out;
  std::vector<const ScalingPoint*> all;
  std::vector<const std::vector<const ScalingPoint*>*> seeds;
  for (const auto& [seed, members] : by_seed) {
    all.insert(all.end(), members.begin(), members.end());
    seeds.push_back(&members);
  }
  out.points = all.size();
  out.seeds = seeds.size();
  out.exponent = log_slope(all);
  if (seeds.size() < 2 || !std::isfinite(out.exponent)) return out;
  SplitMix64 rng(kSeed);
  std::vector<double> slopes;
  for (int b = 0; b < kResamples; ++b) {
    std::vector<const ScalingPoint*> drawn;
    for (std::size_t k = 0; k < seeds.size(); ++k) {
      const auto& members = *seeds[rng.below(seeds.size())];
      drawn.insert(drawn.end(), members.begin(), members.end());
    }
    const double slope = log_slope(drawn);
    if (std::isfinite(slope)) slopes.push_back(slope);
  }
  if (slopes.empty()) return out;
  std::sort(slopes.begin(), slopes.end());
  out.ci95_low = quantile(slopes, 0.025);
  out.ci95_high = quantile(slopes, 0.975);
  return out;
}

}  // namespace slipfork
