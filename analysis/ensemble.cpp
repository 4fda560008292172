#include "analysis/ensemble.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>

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

}  // namespace slipfork
