#include "analysis/profile.hpp"

#include <cmath>
#include <stdexcept>

namespace slipfork {

namespace {

// The k with k bin <= h < (k + 1) bin, the products rounded as doubles: the
// division alone can land one bin off at an edge (0.15 / 0.05 < 3).
long long bin_index(double h, double bin) {
  auto k = static_cast<long long>(std::floor(h / bin));
  while (static_cast<double>(k) * bin > h) --k;
  while (static_cast<double>(k + 1) * bin <= h) ++k;
  return k;
}

}  // namespace

DensityProfile density_profile(const std::vector<double>& heights, double width, double area, double bin,
                               std::size_t max_bins) {
  if (!(bin > 0) || !std::isfinite(bin)) throw std::invalid_argument("bin width must be > 0");
  if (!(width > 0) || !std::isfinite(width)) throw std::invalid_argument("width must be > 0");
  if (!(area > 0) || !std::isfinite(area)) throw std::invalid_argument("area must be > 0");
  if (width / bin > static_cast<double>(max_bins)) throw std::invalid_argument("too many bins");
  // n: the first edge at or past the top plate
  auto n = static_cast<long long>(std::ceil(width / bin));
  while (n > 1 && static_cast<double>(n - 1) * bin >= width) --n;
  while (static_cast<double>(n) * bin < width) ++n;
  if (static_cast<std::size_t>(n) > max_bins) throw std::invalid_argument("too many bins");

  DensityProfile p;
  p.bin = bin;
  p.count.assign(static_cast<std::size_t>(n), 0);
  for (const double h : heights) {
    if (!(h >= 0) || !(h / bin < static_cast<double>(n) + 1)) {  // below the plate, far above, or NaN
      ++p.outside;
      continue;
    }
    const long long k = bin_index(h, bin);
    if (k >= n) {
      ++p.outside;
      continue;
    }
    ++p.count[static_cast<std::size_t>(k)];
  }
  const double volume = area * bin;
  p.z.resize(p.count.size());
  p.density.resize(p.count.size());
  for (std::size_t k = 0; k < p.count.size(); ++k) {
    p.z[k] = (static_cast<double>(k) + 0.5) * bin;
    p.density[k] = static_cast<double>(p.count[k]) / volume;
  }
  return p;
}

}  // namespace slipfork
